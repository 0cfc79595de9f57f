"""Python API of the SIL stage: compile a plan's C and run it against the exact sampled plant
(the checks of ``ctrlgen sil``; the design and plan side is :mod:`ctrlgen.api`)."""

from __future__ import annotations

from ctrlgen.design.designs import Design
from ctrlgen.fixed.plan import Plan
from ctrlgen.sil.build import build
from ctrlgen.sil.compiled import SILResult, sil_check
from ctrlgen.sil.scenario import scenario_for
from ctrlgen.sil.scenario_file import resolve_scenario


def sil(d: Design, p: Plan, scenario: str | None = None) -> SILResult:
    """SIL of plan ``p`` on ``scenario`` (the names of ``ctrlgen sil --scenario``; ``d`` gives
    the signal bounds of a random scenario; None: the plan's default, the thesis scenario on the
    two-mass plant, else the thesis's shape on the loop's own settling time): C == bit-true (``max_abs_diff_bittrue`` 0),
    |C - float| against the plan's bounds (``within_bounds``), and the traces (``traces``);
    ``to_json()`` gives what ``ctrlgen sil --json`` prints."""
    import os

    if not isinstance(d, Design):
        raise TypeError(f"d: must be a Design (from ctrlgen.api.design), got {type(d).__name__}")
    if not isinstance(p, Plan):
        raise TypeError(f"p: must be a Plan (from ctrlgen.api.plan), got {type(p).__name__}")
    if scenario is None:
        return sil_check(build(p), scenario_for(p))
    if not isinstance(scenario, (str, os.PathLike)):
        raise TypeError(f"scenario: must be a scenario name or a .toml/.csv path, got {type(scenario).__name__}")
    sc = resolve_scenario(os.fspath(scenario), p.program.h, d.config.signals)
    return sil_check(build(p), sc)
