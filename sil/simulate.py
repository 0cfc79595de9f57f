"""Float closed-loop simulation of the four designs (and the continuous PI/PID loops)."""

from __future__ import annotations

from dataclasses import dataclass

from generator.design import CONTROLLERS, Design
from generator.reference import (
    PFOHLQGReference,
    PIDReference,
    ZOHLQGReference,
    pi_coefficients,
    pid_coefficients_of,
)

from .continuous import run_continuous
from .loop import Trace, run_loop
from .metrics import scenario_metrics
from .scenario import THESIS, Scenario


@dataclass(frozen=True)
class LoopSpec:
    """How a controller meets the plant: what it measures, its hold and its period."""

    measure_both: bool
    hold: str
    h: float


def loop_spec(d: Design, name: str) -> LoopSpec:
    if name == "pi":
        return LoopSpec(False, "zoh", d.pi.h)
    if name == "pid":
        return LoopSpec(False, "zoh", d.pid.h)
    if name == "zoh_lqg":
        return LoopSpec(True, "zoh", d.h)
    if name == "pfoh_lqg":
        return LoopSpec(True, "foh", d.h)
    raise ValueError(f"unknown controller {name!r} (known: {', '.join(CONTROLLERS)})")


def float_controller(d: Design, name: str):
    """The float reference controller ``name`` of design ``d``, reset."""
    s = d.config.signals
    if name == "pi":
        return PIDReference(pi_coefficients(d.pi), s.u_min, s.u_max)
    if name == "pid":
        return PIDReference(pid_coefficients_of(d.pid), s.u_min, s.u_max)
    if name == "zoh_lqg":
        return ZOHLQGReference(d.zoh_lqg, s.u_min, s.u_max)
    if name == "pfoh_lqg":
        return PFOHLQGReference(d.pfoh_lqg, s.u_min, s.u_max)
    raise ValueError(f"unknown controller {name!r} (known: {', '.join(CONTROLLERS)})")


def simulate_float(d: Design, name: str, scenario: Scenario = THESIS, substeps: int = 8) -> Trace:
    spec = loop_spec(d, name)
    return run_loop(
        d.plant, float_controller(d, name), scenario, spec.h, measure_both=spec.measure_both, hold=spec.hold, substeps=substeps
    )


def simulate_continuous(d: Design, name: str, scenario: Scenario = THESIS) -> Trace:
    """The thesis's continuous-time PI or PID loop."""
    if name == "pi":
        return run_continuous(d.plant, scenario, d.pi.Kc, d.pi.Ti, 0.0, float("inf"), d.pi.beta, 0.0)
    if name == "pid":
        p = d.pid
        return run_continuous(d.plant, scenario, p.Kc, p.Ti, p.Td, p.N, p.beta, p.gamma)
    raise ValueError(f"continuous simulation exists for pi and pid, not {name!r}")


def simulate_all(d: Design, scenario: Scenario = THESIS) -> dict[str, tuple[Trace, dict[str, float]]]:
    """Every sampled controller plus the continuous PI and PID, with their metrics."""
    runs: dict[str, Trace] = {name: simulate_float(d, name, scenario) for name in CONTROLLERS}
    runs["pi_continuous"] = simulate_continuous(d, "pi", scenario)
    runs["pid_continuous"] = simulate_continuous(d, "pid", scenario)
    return {name: (tr, scenario_metrics(tr, scenario)) for name, tr in runs.items()}
