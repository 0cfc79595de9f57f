"""Float closed-loop simulation of the four designs (and the continuous PI/PID loops)."""

from __future__ import annotations

from ctrlgen.design.designs import CONTROLLERS, Design
from ctrlgen.kinds import controller_spec, kind_of
from ctrlgen.realization.spec import ControllerSpec
from ctrlgen.sil.continuous import run_continuous
from ctrlgen.sil.loop import Trace, run_loop
from ctrlgen.sil.metrics import scenario_metrics
from ctrlgen.sil.scenario import THESIS, Scenario


def loop_spec(d: Design, name: str) -> ControllerSpec:
    """How controller ``name`` meets the plant: its spec (:func:`ctrlgen.kinds.controller_spec`)."""
    return controller_spec(d, name)


def float_controller(d: Design, name: str):
    """The float reference controller ``name`` of design ``d``, reset."""
    return kind_of(d, name).reference(d, d.entry(name))


def simulate_spec(
    spec: ControllerSpec, controller, scenario: Scenario = THESIS, substeps: int = 8, resync=None, plant=None
) -> Trace:
    """``controller`` in the closed loop of ``spec`` (its plant or ``plant``, measurements,
    hold, period); ``resync``: plant states to restart from at each sample
    (ctrlgen.sil.loop.run_loop)."""
    return run_loop(
        plant or spec.plant,
        controller,
        scenario,
        spec.h,
        measure_both=spec.measure_all,
        hold=spec.hold,
        substeps=substeps,
        resync=resync,
    )


def simulate_with(d: Design, name: str, controller, scenario: Scenario = THESIS, substeps: int = 8, resync=None) -> Trace:
    """``controller`` in the closed loop of controller ``name`` of ``d`` (see :func:`simulate_spec`)."""
    return simulate_spec(loop_spec(d, name), controller, scenario, substeps, resync)


def simulate_float(d: Design, name: str, scenario: Scenario = THESIS, substeps: int = 8) -> Trace:
    return simulate_with(d, name, float_controller(d, name), scenario, substeps)


def simulate_program(d: Design, name: str, program, scenario: Scenario = THESIS, substeps: int = 1) -> Trace:
    """A realization's program, run in float64, in the closed loop."""
    from ctrlgen.realization.program import FloatProgram

    return simulate_with(d, name, FloatProgram(program), scenario, substeps)


def simulate_continuous(d: Design, name: str, scenario: Scenario = THESIS) -> Trace:
    """The thesis's continuous-time PI or PID loop."""
    if name == "pi":
        return run_continuous(d.plant, scenario, d.pi.Kc, d.pi.Ti, 0.0, float("inf"), d.pi.beta, 0.0)
    if name == "pid":
        p = d.pid
        return run_continuous(d.plant, scenario, p.Kc, p.Ti, p.Td, p.N, p.beta, p.gamma)
    raise ValueError(f"continuous simulation exists for pi and pid, not {name!r}")


def simulate_all(d: Design, scenario: Scenario = THESIS) -> dict[str, tuple[Trace, dict[str, float]]]:
    """Every sampled controller (plus, for the thesis's four, the continuous PI and PID), with their metrics."""
    runs: dict[str, Trace] = {name: simulate_float(d, name, scenario) for name in d.names}
    if d.names == CONTROLLERS:
        runs["pi_continuous"] = simulate_continuous(d, "pi", scenario)
        runs["pid_continuous"] = simulate_continuous(d, "pid", scenario)
    return {name: (tr, scenario_metrics(tr, scenario)) for name, tr in runs.items()}


def simulate_plan(d: Design, plan, scenario: Scenario = THESIS, substeps: int = 1):
    """The bit-true integer controller of ``plan`` in closed loop: (trace, bit-true model)."""
    from ctrlgen.fixed.bittrue import BitTrue

    bt = BitTrue(plan)
    return simulate_with(d, plan.controller, bt, scenario, substeps), bt


def compare_plan(d: Design, plan, scenario: Scenario = THESIS) -> dict:
    """Bit-true controller vs the float program with the same (quantized) coefficients and vs
    the ideal float program, each in its own closed loop on ``scenario``.

    Returns the largest differences on u, y1, y2 at the samples, the bit-true peaks and the
    saturation and limit counts.
    """

    fixed, bt = simulate_plan(d, plan, scenario)
    quant = simulate_program(d, plan.controller, plan.quantized_program(), scenario)
    ideal = simulate_program(d, plan.controller, plan.program, scenario)

    def diff(a: Trace, b: Trace) -> dict[str, float]:
        return {"u": float(abs(a.u - b.u).max())} | {
            f"y{i + 1}": float(abs(a.y[:, i] - b.y[:, i]).max()) for i in range(a.y.shape[1])
        }

    return {
        "scenario": scenario.name,
        "steps": len(fixed.t),
        "fixed_vs_quantized": diff(fixed, quant),
        "fixed_vs_ideal": diff(fixed, ideal),
        "peaks": bt.peaks_real(),
        "saturations": dict(bt.saturations),
        "clamps": dict(bt.clamps),
        "traces": (fixed, quant, ideal),
    }


def plan_evidence(d: Design, plan, steps: int = 1500) -> list[dict]:
    """compare_plan on the thesis scenario, on the worst-case sequences for u and y2 (the
    signals aligned) and on the aligned input quantization for u and y2 (the roundings of r and
    the measurements aligned: how far the rounding bound is reached, ctrlgen.sil.aligned)."""
    from ctrlgen.fixed.linear import loop_model
    from ctrlgen.sil.aligned import aligned_quantization
    from ctrlgen.sil.scenario import evidence_steps, scenario_for, worst_case

    model = loop_model(plan.quantized_program(), d.plant)
    steps = evidence_steps(plan, steps)
    spec = loop_spec(d, plan.controller)
    outs = ((plan.u_var, "u"), (f"plant_{plan.tracked}", plan.tracked))
    scenarios = (
        [scenario_for(plan)]
        + [worst_case(model, out, steps, spec.h, plan.bounds, name=f"worst-{label}") for out, label in outs]
        + [aligned_quantization(d, plan, steps, out, name=f"aligned-q-{label}") for out, label in outs]
    )
    out = []
    for sc in scenarios:
        c = compare_plan(d, plan, sc)
        fixed = c.pop("traces")[0]
        c["peak_u"] = float(abs(fixed.u).max())
        c["peak_y2"] = float(abs(fixed.y[:, d.plant.tracked]).max())
        out.append(c)
    return out
