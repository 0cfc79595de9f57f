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
from ctrlgen.pipeline import design_all  # noqa: E402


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


# Tests that run longest (seconds on 2 cores, one BLAS thread, `--durations=0` of a full run),
# scheduled first, longest first. Anything marked slow and not named here comes right after them.
HEAVY = {
    "tests/test_sil.py::test_other_plant_generates_c_that_passes_sil": 23,
    "tests/test_campaign.py::test_kill_and_rerun_gives_the_uninterrupted_summary": 21,
    "tests/test_sil.py::test_sanitizer_run_is_clean": 18,
    "tests/test_robust.py::test_stability_region_zoh_soft_spring_and_16_bits_agree": 17,
    "tests/test_misra.py::test_generated_code_has_only_justified_findings": 16,
    "tests/test_campaign.py::test_campaign_matrix_and_stability_from_eigenvalues": 16,
    "tests/test_report.py::test_index_records_version_commit_and_digests": 14,
    "tests/test_robust.py::test_ctrlgen_robust_json": 13,
    "tests/test_sil.py::test_pfoh_staircase_approaches_the_ideal_hold": 12,
    "tests/test_sil.py::test_pfoh_anti_windup_state_does_not_saturate_at_the_limits": 12,
    "tests/test_campaign.py::test_ctrl_c_stops_at_once_keeps_the_finished_runs_and_resumes": 12,
    "tests/test_scenario_file.py::test_scenario_effects_run_through_ctrlgen_sil": 11,
    "tests/test_cli.py::test_simulate_json_and_plots": 11,
    "tests/test_cache.py::test_evidence_stored_parallel_and_serial_is_the_same": 10,
    "tests/test_report.py::test_site_in_headless_chromium": 10,
    "tests/test_sil.py::test_ramp_stays_inside_the_limits": 9,
    "tests/test_package.py::test_generate_and_sil_from_an_empty_folder": 9,
    "tests/test_report_analyses.py::test_eva_rows_appear_for_their_controllers": 7,
    "tests/test_eva.py::test_eva_no_alarm_and_every_broken_copy_caught[pfoh_lqg16-x86_16]": 7,
    "tests/test_cache.py::test_evidence_of_another_plan_is_recomputed": 7,
    "tests/test_scenario_file.py::test_saturating_step_anti_windup_matches_the_float_controller": 6,
    "tests/test_plan.py::test_power_of_two_limits_fit_their_format[16.0]": 6,
    "tests/test_hostile.py::test_accepted_signals_give_strict_c_or_a_one_line_refusal": 6,
    "tests/test_simulation.py::test_other_plant_designs_and_simulates_without_code_changes": 5,
    "tests/test_offset.py::test_other_plant_offset_free_and_large_load": 5,
    "tests/test_plan.py::test_power_of_two_limits_fit_their_format[4.0]": 5,
    "tests/test_sil.py::test_sil_metrics_match_the_float_simulation": 5,
    "tests/test_effects.py::test_bumper_stops_the_mass_at_its_limit_at_the_contact_time": 5,
    "tests/test_target.py::test_cli_prints_the_table": 5,
    "tests/test_cache.py::test_plans_in_parallel_are_the_serial_plans": 5,
    "tests/test_package.py::test_wheel_carries_the_templates_and_one_package": 5,
    "tests/test_prefix.py::test_generate_one_controller_one_word": 5,
    "tests/test_plan.py::test_unstable_quantized_loop_is_refused": 4,
    "tests/test_plan.py::test_power_of_two_limits_fit_their_format[8.0]": 4,
    "tests/test_eva.py::test_eva_no_alarm_and_every_broken_copy_caught[pfoh_lqg32-x86_32]": 4,
    "tests/test_eva.py::test_eva_no_alarm_and_every_broken_copy_caught[zoh_lqg16-x86_16]": 4,
    "tests/test_sil.py::test_sil_says_when_a_scenario_exceeds_the_declared_signals": 4,
    "tests/test_cli_hygiene.py::test_closed_and_full_stdout_are_one_line": 4,
    "tests/test_sil.py::test_sil_cli_json": 3,
    "tests/test_cli.py::test_console_script_and_usage_errors": 3,
    "tests/test_cache.py::test_a_stored_plan_is_the_plan": 3,
    "tests/test_codegen.py::test_objects_define_only_prefixed_text_and_no_data": 3,
    "tests/test_handoff.py::test_render_and_sil_from_a_plan_read_back[None-pfoh_lqg-16]": 3,
    "tests/test_hostile.py::test_edge_signals_that_broke_the_strict_build[signals1-pi-Q20.-5]": 3,
    "tests/test_sil_faults.py::test_tampered_c_is_one_line_naming_controller_and_step[loop]": 3,
    "tests/test_firmware.py::test_firmware_prints_the_sil_trajectory[pfoh_lqg32]": 3,
    "tests/test_eva.py::test_eva_no_alarm_and_every_broken_copy_caught[zoh_lqg32-x86_32]": 3,
}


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
    from ctrlgen.pipeline import realize_controller

    return {(n, w): make_plan(realize_controller(nominal, n), w) for w in (32, 16) for n in CONTROLLERS}


@pytest.fixture(scope="session")
def thesis_tree(nominal, plans32_16):
    """The generated tree of the thesis config, (files, plans), as ``ctrlgen generate`` makes it:
    made once; ``generate --check`` in the tests reads the same files."""
    from ctrlgen.pipeline import generate_files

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
    from ctrlgen import cache

    if hasattr(config, "workerinput"):  # a pytest-xdist worker: the controller's folders
        folder = config.workerinput.get("ctrlgen_memo")
        suite_memo.share(Path(folder) if folder else None)
        os.environ[cache.ENV] = config.workerinput["ctrlgen_cache"]
        return
    if suite_memo.MEMOS and getattr(config.option, "numprocesses", None):
        config._memo_folder = Path(tempfile.mkdtemp(prefix="ctrlgen-test-memo-"))
    if cache.ENV not in os.environ:
        # the run's own result cache: a test that patches the planner cannot leave an entry in
        # the user's, and no test passes on what an earlier run stored
        config._cache_folder = Path(tempfile.mkdtemp(prefix="ctrlgen-test-cache-"))
        os.environ[cache.ENV] = str(config._cache_folder)


def pytest_unconfigure(config):
    for name in ("_memo_folder", "_cache_folder"):
        folder = getattr(config, name, None)
        if folder is not None:
            shutil.rmtree(folder, ignore_errors=True)


@pytest.hookimpl(optionalhook=True)
def pytest_configure_node(node):
    from ctrlgen import cache

    folder = getattr(node.config, "_memo_folder", None)
    node.workerinput["ctrlgen_memo"] = str(folder) if folder else ""
    node.workerinput["ctrlgen_cache"] = os.environ[cache.ENV]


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
