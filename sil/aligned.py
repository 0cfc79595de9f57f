"""Declared-signal sequences that align the input quantization: how tight the error bound is.

The plan's rounding bound on an output z is sum_j l1(e_j -> z) |e_j|max over the rounding errors
of the assignments and the quantization errors q of the inputs, each taken with its own worst
sign sequence. The quantization of an input is not free in general, but within the declared
signals it is: a reference r_k = -s_k (1 - eps) LSB/2 rounds to 0 with q = s_k (1 - eps) LSB/2,
and a measurement y_k + n_k placed just inside a rounding boundary next to y_k has the
quantization error of either sign for a noise |n_k| <= 1 LSB (within n_max when n_max >= 1 LSB).
Choosing each sign as the sign of the quantized loop's impulse response from that input to z
(reversed in time) drives z's error towards the input-quantization part of the bound at the last
sample. The noise depends on the plant's output, so it is chosen while the bit-true controller
runs, recorded, and the recorded tables are the scenario (replaying them gives the same run).
"""

from __future__ import annotations

import numpy as np

from ctrlgen.design.designs import Design
from ctrlgen.fixed.bittrue import BitTrue
from ctrlgen.fixed.l1 import impulse_response
from ctrlgen.fixed.linear import loop_model, measured_row
from ctrlgen.sil.scenario import Scenario
from ctrlgen.sil.simulate import loop_spec, simulate_with

INSIDE = 1.0 - 1e-6
"""How far inside the rounding boundary the aligned values lie (a fraction of half an LSB)."""


def aligned_quantization(d: Design, plan, steps: int = 1500, output: str | None = None, name: str = "") -> Scenario:
    """Declared signals (|r| <= min(r_max, LSB/2 of r), d = 0, |n| <= min(n_max, 1 LSB)) whose input
    quantization errors take the worst-case signs for ``output`` (default the tracked plant
    output) at the last of ``steps`` samples. Where n_max is below what a measurement needs, its
    noise is 0 and its quantization falls as it may."""
    out = output or f"plant_{plan.tracked}"
    model = loop_model(plan.quantized_program(), d.plant)
    k = model.out(out)
    ins = plan.program.inputs
    cols = [model.inp(f"q_{i}") for i in ins]
    hr = impulse_response(model.A, model.B[:, cols], model.C[k : k + 1], model.D[k : k + 1, cols], steps)[:, 0, :]
    sign = np.sign(hr[::-1])  # the quantization at sample j multiplies h_{steps-1-j}
    half = [0.5 * plan.formats[i].lsb for i in ins]
    n_max = plan.bounds.n_max
    # (an r_max below half an LSB of r leaves r at 0: its quantization is then 0 too)
    r = -sign[:, 0] * half[0] * INSIDE if half[0] * INSIDE <= plan.bounds.r_max else np.zeros(steps)
    rows = [measured_row(d.plant, i) for i in ins[1:]]
    noise = np.zeros((steps, d.plant.p))
    bt = BitTrue(plan)

    class Aligner:
        """The bit-true controller behind a sensor that places each measurement."""

        k = 0

        def step(self, rr: float, y) -> float:
            y = np.atleast_1d(np.asarray(y, dtype=float))
            j, self.k = self.k, self.k + 1
            meas = []
            for m, (row, yv) in enumerate(zip(rows, y)):
                lsb = 2.0 * half[1 + m]
                # round(v) - v = s LSB/2 (1 - eps) for v = g LSB - s LSB/2 (1 - eps), g next to y
                v = np.round(yv / lsb) * lsb - sign[j, 1 + m] * half[1 + m] * INSIDE
                if abs(v - yv) > n_max:
                    v = yv
                noise[j, row] = v - yv
                meas.append(v)
            return bt.step(rr, meas if len(meas) > 1 else meas[0])

    h = loop_spec(d, plan.controller).h
    base = dict(t_end=(steps - 1) * h, r_steps=(), d_steps=(), r_table=r, d_table=np.zeros(steps), table_h=h)
    simulate_with(
        d, plan.controller, Aligner(), Scenario(noise_table=np.zeros((steps, d.plant.p)), name="aligning", **base), substeps=1
    )
    return Scenario(noise_table=noise, name=name or f"aligned-q-{out.removeprefix('plant_')}", **base)
