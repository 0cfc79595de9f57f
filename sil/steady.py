"""The steady state after the load step, against the float design, and its quantization floor.

Measured on the thesis scenario without noise over 50-60 s, in LSB of the tracked output's
input format: the largest |y2 - y2 of the float loop|, its mean (the DC error, which an
offset-free plan keeps below an LSB) and half its peak-to-peak (the limit cycle around the
rest point). The floor is the same measure for the float design fed the measurements and the
reference quantized to the plan's input formats (halves up, as the generated C's inputs) and
nothing else rounded: what the sensor quantization alone sustains with exact arithmetic. A
loop whose floor is above 1 LSB cannot be brought within 1 LSB by its arithmetic; the floor is
a property of the loop with a quantizer, and a finer input format scales it with its LSB.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ctrlgen.design.designs import Design
from ctrlgen.fixed.arith import Format
from ctrlgen.sil.scenario import Scenario
from ctrlgen.sil.simulate import float_controller, simulate_float, simulate_plan, simulate_with

QUIET = Scenario(noise_amp=0.0, name="thesis-no-noise")
"""The thesis scenario without noise."""

WINDOW = (50.0, 60.0)
"""Where the steady state after the load step (20 s) is measured, s."""


class InputQuantizer:
    """A float controller behind the generated C's input conversion: r and each measurement
    converted into its format and back (:meth:`Format.to_int`: nearest, halves up, saturated)."""

    def __init__(self, controller, formats: list[Format]):
        self.controller, self.formats = controller, formats

    def step(self, r: float, y) -> float:
        meas = np.atleast_1d(np.asarray(y, dtype=float))
        q = [f.to_real(f.to_int(float(x))) for f, x in zip(self.formats, [r, *meas])]
        return self.controller.step(q[0], np.asarray(q[1:]) if len(q) > 2 else q[1])


def _finer(f: Format, bits: int) -> Format:
    """``f`` with ``bits`` more fraction bits and the same range."""
    return dataclasses.replace(f, word=f.word + bits, frac=f.frac + bits, zero=f.zero * 2.0**bits)


def deviation(trace, reference, lsb: float, column: int, window: tuple[float, float] = WINDOW) -> dict[str, float]:
    """max, mean and half peak-to-peak of trace - reference on ``column`` over ``window``, in
    units of ``lsb``."""
    late = (reference.t >= window[0]) & (reference.t <= window[1])
    e = (trace.y[late, column] - reference.y[late, column]) / lsb
    return {"max_lsb": float(np.abs(e).max()), "mean_lsb": float(e.mean()), "cycle_lsb": float(np.ptp(e) / 2.0)}


def steady_state(d: Design, plan, fixed=None, reference=None, finer_bits: int = 0) -> dict[str, object]:
    """The steady state of ``plan``'s integer loop (``fixed``: a trace of the generated C on
    :data:`QUIET`; default the bit-true model's) and its floor, both against the float design
    (``reference``: its trace on QUIET), in LSB of the tracked output's input format.
    ``finer_bits`` gives the floor's input formats that many more fraction bits (for the check
    that the floor follows their LSB)."""
    name = plan.controller
    ref = reference if reference is not None else simulate_float(d, name, QUIET, substeps=1)
    fx = fixed if fixed is not None else simulate_plan(d, plan, QUIET)[0]
    inputs = plan.program.inputs
    formats = [_finer(plan.formats[i], finer_bits) for i in inputs]
    floor = simulate_with(d, name, InputQuantizer(float_controller(d, name), formats), QUIET, substeps=1)
    col = d.plant.tracked
    lsb = plan.formats[plan.program.measures[-1]].lsb
    return {
        "lsb": lsb,
        "measured": deviation(fx, ref, lsb, col),
        "floor": deviation(floor, ref, lsb * 2.0**-finer_bits, col),
    }


def format_steady(plan, s: dict) -> str:
    """One line: measured and floor, in LSB of the tracked output's input."""
    m, f = s["measured"], s["floor"]
    return (
        f"steady state after the load step (no noise, {WINDOW[0]:g}-{WINDOW[1]:g} s), |{plan.tracked} - float| in LSB of its input "
        f"({s['lsb']:.3g}): max {m['max_lsb']:.2f}, mean {m['mean_lsb']:+.2f}, cycle +/-{m['cycle_lsb']:.2f}; floor of the input "
        f"quantization (float design, inputs rounded): max {f['max_lsb']:.2f}, mean {f['mean_lsb']:+.2f}, cycle +/-{f['cycle_lsb']:.2f}\n"
    )
