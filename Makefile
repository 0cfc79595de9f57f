# make run       -- set up (first time) and run the main job
# make test      -- set up (first time) and run every test, over the cores (pytest-xdist), but
#                   the Frama-C WP replays of more than 20 s and the docs tables of make docs-check
# make proofs    -- those WP replays (the larger controllers' contracts, from proofs/wp-cache)
# make docs-check -- the docs tables recomputed by emulators or long runs (cost, 16 vs 32 bits, AVR, robustness)
# make test-fast -- the unit tests of every stage, without the slow system tests (under a minute)
# make lint      -- ruff check and ruff format --check
# make bench     -- throughput and timing benchmarks
# make docs      -- the measured tables of docs/, recomputed from the committed tree
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

# the tests' processes (pytest-xdist workers; `make test JOBS=1` runs in one process)
JOBS   ?= auto
# one BLAS thread: the matrices are a few rows, and a second thread costs CPU and gains nothing
PYTEST := OPENBLAS_NUM_THREADS=1 $(BIN)/python -m pytest -q -n $(JOBS) --dist loadgroup
LINTED := generator sil tests
# pytest keeps its rewritten test modules as bytecode (4 s of every process's start-up otherwise)
unexport PYTHONDONTWRITEBYTECODE

.PHONY: setup run test test-fast proofs docs-check bench bench-campaign lint clean docs

# constraints.txt: the exact versions the tests ran with
$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -c constraints.txt -e '.[test]'
	$(BIN)/python -m pip install -q -c constraints.txt -e '.[browser]' || echo "playwright not installed: tests/test_report.py skips its browser test"
	$(BIN)/python -m pip install -q -c constraints.txt -e '.[cluster]' || echo "dask.distributed not installed: tests/test_campaign_cluster.py skips"
	touch $(STAMP)

setup: $(STAMP)

run: $(STAMP)
	$(BIN)/ctrlgen run

# generated/ against the sources: tests/test_codegen.py and tests/test_report.py run
# `ctrlgen generate --check` on the tree the suite generates once
test: $(STAMP)
	$(PYTEST) -m 'not proof and not docs'

test-fast: $(STAMP)
	$(PYTEST) -m 'not slow'

proofs: $(STAMP)
	$(PYTEST) -m proof

docs-check: $(STAMP)
	$(PYTEST) -m docs

lint: $(STAMP)
	$(BIN)/ruff check $(LINTED)
	$(BIN)/ruff format --check $(LINTED)

# docs -- rewrite the tables between <!-- table:NAME --> markers in docs/*.md (the instruction
#         counts need QEMU and arm-none-eabi-gcc, the ATmega328P's cycles avr-gcc and simavr: a
#         table whose tools are missing is left as it is, and named); most of its time is the
#         ATmega328P example firmware's eight runs of the thesis scenario on simavr (--only picks
#         tables: python -m ctrlgen.sil.docs_tables --only cost,word16); the check is tests/test_docs.py
docs: $(STAMP)
	$(BIN)/python -m ctrlgen.sil.docs_tables

clean:
	rm -rf $(VENV) report build *.egg-info

# bench BASE=rev -- the command timings against rev (default: the previous commit), same run
BASE ?= HEAD~1
bench: $(STAMP)
	$(BIN)/python -m ctrlgen.sil.bench --against $(BASE)

# bench-campaign -- the 1,000-plant Monte Carlo x 4 controllers x {float, 32, 16} (a few minutes)
bench-campaign: $(STAMP)
	rm -rf build/bench-campaign
	$(BIN)/ctrlgen campaign campaigns/monte_carlo.toml --out build/bench-campaign --jobs 2

# report-full -- the review site with the longer analyses this machine can run beside it: Frama-C
#                Eva and WP, the MISRA check (cppcheck) and the Cortex-M cost (QEMU); each one whose tool
#                is absent is skipped, and named
EVIDENCE := build/evidence
.PHONY: report-full
report-full: $(STAMP)
	mkdir -p $(EVIDENCE)
	if command -v frama-c >/dev/null; then $(BIN)/python -m ctrlgen.sil.checks.eva generated --json $(EVIDENCE)/eva.json; else echo "report-full: frama-c not installed: no Eva results"; fi
	if command -v frama-c >/dev/null && command -v why3 >/dev/null; then $(BIN)/python -m ctrlgen.sil.checks.wp generated --cache offline --json $(EVIDENCE)/wp.json || echo "report-full: WP left goals unproven (the report shows them)"; else echo "report-full: frama-c or why3 not installed: no WP results"; fi
	if command -v cppcheck >/dev/null; then $(BIN)/python -m ctrlgen.sil.checks.misra generated --json $(EVIDENCE)/misra.json; else echo "report-full: cppcheck not installed: no MISRA results"; fi
	if command -v qemu-system-arm >/dev/null && command -v arm-none-eabi-gcc >/dev/null; then $(BIN)/python -m ctrlgen.sil.target --cost --json > $(EVIDENCE)/target.json.part && mv $(EVIDENCE)/target.json.part $(EVIDENCE)/target.json; else echo "report-full: qemu-system-arm or arm-none-eabi-gcc missing: no Cortex-M cost"; fi
	args=""; \
	for a in eva:--eva-json wp:--wp-json misra:--misra-json target:--target-json; do f=$(EVIDENCE)/$${a%%:*}.json; [ -f $$f ] && args="$$args $${a#*:} $$f"; done; \
	$(BIN)/ctrlgen report $$args

# target-setup -- cross toolchains and emulators for tests/test_target.py and python -m ctrlgen.sil.target,
#                 Frama-C for tests/test_eva.py and python -m ctrlgen.sil.checks.eva, with why3, z3 and cvc4 for
#                 tests/test_wp.py and python -m ctrlgen.sil.checks.wp, cppcheck for the MISRA check,
#                 clang for the second strict
#                 build, Chromium for the review report's browser test (Debian, as root)
.PHONY: target-setup
target-setup:
	apt-get update && apt-get install -y gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm gcc-avr avr-libc simavr frama-c-base why3 z3 cvc4 clang chromium cppcheck
	why3 config detect
