"""Shared fixtures: the nominal design, its float simulations, the thesis plans, their builds and
the generated tree are computed once per test process.

The planner and the tree generation are memoized for the run (tests/suite_memo.py; a test that
patches the code they read makes them run; ``CTRLGEN_TEST_MEMO=0`` turns the memo off). Tests
marked ``slow`` (system tests: subprocesses, toolchains, emulators, the review site) run first,
heaviest first, so that pytest-xdist spreads them over the workers; ``make test-fast`` leaves
them out.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # the matrices are a few rows: one BLAS thread

import pytest  # noqa: E402
import suite_memo  # noqa: E402

if os.environ.get("CTRLGEN_TEST_MEMO", "1") != "0":
    suite_memo.install()

from ctrlgen.config import Config  # noqa: E402
from ctrlgen.design.designs import design_all  # noqa: E402


@pytest.fixture
def monkeypatch():
    """pytest's monkeypatch, visible to the memo: while it holds a change, the memo is off."""
    mp = suite_memo.TrackingMonkeyPatch()
    yield mp
    mp.close()


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item):
    suite_memo.current_test = item.nodeid
    suite_memo.snapshot()


def _fast_tier(config) -> bool:
    return (config.getoption("markexpr", "") or "").replace(" ", "") == "notslow"


def _builds_beyond_one_per_word(made: list[tuple[str, str]]) -> list[str]:
    """The builds of a controller at a word length another controller was already built at."""
    first: dict[str, str] = {}
    extra = []
    for test, label in made:
        word = label.lstrip("abcdefghijklmnopqrstuvwxyz_")
        if first.setdefault(word, label) != label:
            extra.append(f"{test} built {label} ({first[word]} was built at {word} bits)")
    return extra


# Tests that run longest (seconds of CPU on 2 cores, one BLAS thread), scheduled first.
# Anything marked slow and not named here comes right after them.
HEAVY = {}


def pytest_collection_modifyitems(config, items):
    def rank(item):
        if item.get_closest_marker("slow") is None:
            return (2, 0.0)
        return (0, -HEAVY[item.nodeid]) if item.nodeid in HEAVY else (1, 0.0)

    items.sort(key=rank)  # stable: the collection order within each rank


@pytest.fixture(scope="session")
def nominal():
    return design_all(Config())


@pytest.fixture(scope="session")
def thesis_runs(nominal):
    from ctrlgen.sil.simulate import simulate_all

    return simulate_all(nominal)


@pytest.fixture(scope="session")
def plans32_16(nominal):
    from ctrlgen.design.designs import CONTROLLERS
    from ctrlgen.fixed.plan import make_plan
    from ctrlgen.realization.spec import realize_controller

    return {(n, w): make_plan(realize_controller(nominal, n), w) for w in (32, 16) for n in CONTROLLERS}


@pytest.fixture(scope="session")
def thesis_tree(nominal, plans32_16):
    """The generated tree of the thesis config, (files, plans), as ``ctrlgen generate`` makes it:
    made once; ``generate --check`` in the tests reads the same files."""
    from ctrlgen.codegen.generate import generate_files

    files, plans = generate_files(nominal.config, nominal)
    assert {k: p.word for k, p in plans.items()} == {k: p.word for k, p in plans32_16.items()}
    return files, plans


class _Builds(Mapping):
    """(controller, word) -> the compiled controller, each compiled the first time it is asked
    for (the C keeps no global state, so sharing one module is safe; no test may write to it)."""

    def __init__(self, plans):
        self._plans = plans
        self._modules = {}

    def __getitem__(self, key):
        if key not in self._modules:
            from ctrlgen.sil.build import build

            self._modules[key] = build(self._plans[key])
        return self._modules[key]

    def __iter__(self):
        return iter(self._plans)

    def __len__(self):
        return len(self._plans)


@pytest.fixture(scope="session")
def built(plans32_16):
    """Every thesis controller at 32 and 16 bits, compiled on first use."""
    return _Builds(plans32_16)


def pytest_configure(config):
    if hasattr(config, "workerinput"):  # a pytest-xdist worker: the controller's folder
        folder = config.workerinput.get("ctrlgen_memo")
        suite_memo.share(Path(folder) if folder else None)
    elif suite_memo.MEMOS and getattr(config.option, "numprocesses", None):
        config._memo_folder = Path(tempfile.mkdtemp(prefix="ctrlgen-test-memo-"))


def pytest_unconfigure(config):
    folder = getattr(config, "_memo_folder", None)
    if folder is not None:
        shutil.rmtree(folder, ignore_errors=True)


@pytest.hookimpl(optionalhook=True)
def pytest_configure_node(node):
    folder = getattr(node.config, "_memo_folder", None)
    node.workerinput["ctrlgen_memo"] = str(folder) if folder else ""


def pytest_sessionfinish(session):
    config = session.config
    stats = {name: (m.misses, m.hits, m.bypassed) for name, m in suite_memo.MEMOS.items()}
    builds = suite_memo.MEMOS["build"].made if "build" in suite_memo.MEMOS else []
    if hasattr(config, "workeroutput"):  # a pytest-xdist worker: to the controller
        config.workeroutput["memo"] = stats
        config.workeroutput["builds"] = builds
        return
    if not hasattr(config, "_memo_stats"):  # one process
        config._memo_stats, config._memo_builds = [stats], builds
    if _fast_tier(config) and _builds_beyond_one_per_word(config._memo_builds):
        session.exitstatus = pytest.ExitCode.TESTS_FAILED  # the fast tier compiles one controller per word


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node, error):
    out = getattr(node, "workeroutput", {})
    if "memo" in out:
        node.config._memo_stats = getattr(node.config, "_memo_stats", []) + [out["memo"]]
        node.config._memo_builds = getattr(node.config, "_memo_builds", []) + [tuple(b) for b in out["builds"]]


def pytest_terminal_summary(terminalreporter, config):
    per = getattr(config, "_memo_stats", [])
    if per:
        total = {name: [sum(s[name][i] for s in per if name in s) for i in range(3)] for name in suite_memo.MEMOS or per[0]}
        line = "; ".join(
            f"{name} {made} made, {reused} reused, {run} run past the memo" for name, (made, reused, run) in total.items()
        )
        terminalreporter.write_line(f"memo ({len(per)} process{'es' if len(per) > 1 else ''}): {line}")
    if _fast_tier(config):
        extra = _builds_beyond_one_per_word(getattr(config, "_memo_builds", []))
        for e in extra:
            terminalreporter.write_line(f"fast tier: {e}: mark the test slow", red=True)
