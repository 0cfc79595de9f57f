"""How tight the rounding bounds are: declared-signal sequences that align the quantization of
r and of the measurements reach them, and a wrong integer leaves them."""

from __future__ import annotations

import dataclasses

import pytest

from ctrlgen.sil.aligned import aligned_quantization
from ctrlgen.sil.scenario import THESIS
from ctrlgen.sil.simulate import compare_plan, simulate_plan, simulate_program


def _plan(nominal, plans32_16, name, word, realization):
    from ctrlgen.fixed.plan import make_plan
    from ctrlgen.pipeline import realize_controller

    if realization is None:
        return plans32_16[(name, word)]
    return make_plan(realize_controller(nominal, name), word, realization=realization)


@pytest.mark.parametrize(
    "name, word, realization, reach",
    [("pi", 16, None, 0.89), ("pi", 32, None, 0.98), ("pid", 16, None, 0.6), ("pid", 32, "difference+feedback", 0.6)],
)
def test_aligned_quantization_reaches_the_y2_bound(nominal, plans32_16, name, word, realization, reach):
    """Within the declared signals (|r| <= LSB/2, |n| <= 1 LSB <= n_max, d = 0) the error on
    y2 of the bit-true loop against the float loop with the same integers comes within a few
    percent of the PI's rounding bound (98.4 % at 32 bits) and to 64 % of the PID's with
    rounding-error feedback, without exceeding either: the bound cannot be lowered much for the
    declared signals, whatever the thesis scenario reaches (1.17e-4 on the 16-bit PI, 1/19 of
    it). The 16-bit PI reaches 89.7 %: a tenth of its bound is the rounding of its integrator's
    fine sum (two-part coefficients), which aligning the inputs does not steer."""
    plan = _plan(nominal, plans32_16, name, word, realization)
    sc = aligned_quantization(nominal, plan)
    assert abs(sc.r_table).max() <= 0.5 * plan.formats["r"].lsb <= plan.bounds.r_max
    assert abs(sc.noise_table).max() <= min(plan.bounds.n_max, plan.formats["y"].lsb)
    c = compare_plan(nominal, plan, sc)
    observed, bound = c["fixed_vs_quantized"]["y2"], plan.error_bound["y2"]
    assert reach * bound <= observed <= bound
    assert not any(c["saturations"].values())


@pytest.mark.parametrize("name, word", [("pi", 16), ("pi", 32), ("pid", 16), ("pid", 32)])
def test_aligned_quantization_reaches_the_input_quantization_part_of_the_bound(nominal, plans32_16, name, word):
    """The shipped programs: the aligned inputs reach the part of the rounding bound on y2 that
    comes from the quantization of r and the measurements (sum of l1(q_i -> y2) LSB_i/2,
    computed here from the quantized loop) to 0.1 %. Without rounding-error feedback the rest of
    the bound is the assignments' own roundings, which no declared input steers: the 32-bit
    PID (direct) reaches 9 % of its whole bound this way."""
    from ctrlgen.fixed.l1 import l1_gains
    from ctrlgen.fixed.linear import loop_model

    plan = plans32_16[(name, word)]
    m = loop_model(plan.quantized_program(), nominal.plant)
    G = l1_gains(m.A, m.B, m.C, m.D)
    k = m.out("plant_y2")
    share = sum(G[k, m.inp(f"q_{i}")] * 0.5 * plan.formats[i].lsb for i in plan.program.inputs)
    observed = compare_plan(nominal, plan, aligned_quantization(nominal, plan))["fixed_vs_quantized"]["y2"]
    assert 0.999 * share <= observed <= plan.error_bound["y2"]


def test_aligned_quantization_of_the_measurements_only_where_the_noise_allows(nominal, plans32_16):
    """With n_max below an LSB of the measurement the sensor cannot be steered: only r's
    quantization is aligned and the error stays below the r part of the bound."""
    plan = plans32_16[("pi", 16)]
    quiet = dataclasses.replace(plan, bounds=dataclasses.replace(plan.bounds, n_max=0.0))
    sc = aligned_quantization(nominal, quiet)
    assert not sc.noise_table.any()
    observed = compare_plan(nominal, plan, sc)["fixed_vs_quantized"]["y2"]
    assert 0.3 * plan.error_bound["y2"] < observed < 0.51 * plan.error_bound["y2"]


def test_one_integer_off_leaves_the_bound(nominal, plans32_16):
    """The bit-true PI with the integer of r in I_next one LSB off (its rest point moves) against
    the float loop with the plan's integers: the error on y2 leaves the rounding bound."""
    plan = plans32_16[("pi", 16)]
    bad = dataclasses.replace(
        plan,
        assigns=tuple(
            dataclasses.replace(a, terms=tuple(dataclasses.replace(t, coef=t.coef + 1) if t.var == "r" else t for t in a.terms))
            if a.target == "I_next"
            else a
            for a in plan.assigns
        ),
    )
    quant = simulate_program(nominal, "pi", plan.quantized_program(), THESIS)
    good, _ = simulate_plan(nominal, plan, THESIS)
    wrong, _ = simulate_plan(nominal, bad, THESIS)
    assert abs(good.y[:, 1] - quant.y[:, 1]).max() <= plan.error_bound["y2"]
    # r = 1 at rest: 97 r - 96 y balances at y = 97/96, 1 % off
    assert abs(wrong.y[-1, 1] - quant.y[-1, 1]) > 4.0 * plan.error_bound["y2"]
