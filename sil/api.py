"""Python API of the SIL stage: compile a plan's C and run it against the exact sampled plant
(the checks of ``ctrlgen sil``; the design and plan side is :mod:`ctrlgen.api`)."""

from __future__ import annotations

from ctrlgen.design.designs import Design
from ctrlgen.fixed.plan import Plan
from ctrlgen.sil.build import build
from ctrlgen.sil.scenario_file import resolve_scenario
from ctrlgen.sil.sil import SILResult, sil_check


def sil(d: Design, p: Plan, scenario: str = "thesis") -> SILResult:
    """SIL of plan ``p`` on ``scenario`` (the names of ``ctrlgen sil --scenario``; ``d`` gives
    the signal bounds of a random scenario): C == bit-true (``max_abs_diff_bittrue`` 0),
    |C - float| against the plan's bounds (``within_bounds``), and the traces (``traces``);
    ``to_json()`` gives what ``ctrlgen sil --json`` prints."""
    sc = resolve_scenario(scenario, p.program.h, d.config.signals)
    return sil_check(build(p), sc)
