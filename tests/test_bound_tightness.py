"""How tight the rounding bounds are: declared-signal sequences that align the quantization of
r and of the measurements reach them, and a wrong integer leaves them."""

from __future__ import annotations

import dataclasses

import pytest
from ctrlgen.sil.aligned import aligned_quantization
from ctrlgen.sil.scenario import THESIS
from ctrlgen.sil.simulate import compare_plan, simulate_plan, simulate_program


@pytest.mark.parametrize("name, word, reach", [("pi", 16, 0.89), ("pi", 32, 0.98), ("pid", 16, 0.6), ("pid", 32, 0.6)])
def test_aligned_quantization_reaches_the_y2_bound(nominal, plans32_16, name, word, reach):
    """Within the declared signals (|r| <= LSB/2, |n| <= 1 LSB <= n_max, d = 0) the error on
    y2 of the bit-true loop against the float loop with the same integers comes within a few
    percent of the PI's rounding bound (98.4 %) and to 64 % of the PID's, without exceeding
    either: the bound cannot be lowered much for the declared signals, whatever the thesis
    scenario reaches (1.17e-4 on the 16-bit PI, 1/19 of it). The 16-bit PI reaches 89.7 %: a
    tenth of its bound is the rounding of its integrator's fine sum (two-part coefficients),
    which aligning the inputs does not steer."""
    plan = plans32_16[(name, word)]
    sc = aligned_quantization(nominal, plan)
    assert abs(sc.r_table).max() <= 0.5 * plan.formats["r"].lsb <= plan.bounds.r_max
    assert abs(sc.noise_table).max() <= min(plan.bounds.n_max, plan.formats["y"].lsb)
    c = compare_plan(nominal, plan, sc)
    observed, bound = c["fixed_vs_quantized"]["y2"], plan.error_bound["y2"]
    assert reach * bound <= observed <= bound
    assert not any(c["saturations"].values())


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
