"""Two-part coefficients (a coarse integer in the target, the rest in a fine partial sum on its
own binary point) and rounding-error feedback at a shift of word - 1: what the 16-bit PFOH
needs to stay within 4e-4 of the ideal design with its steady state within 1 LSB."""

from __future__ import annotations

import dataclasses
from fractions import Fraction

import numpy as np
import pytest

from ctrlgen.fixed import plan as planmod
from ctrlgen.fixed.linear import loop_model
from ctrlgen.fixed.plan import _offset_proof, make_plan
from ctrlgen.pipeline import realize, realize_controller
from ctrlgen.sil.scenario import THESIS
from ctrlgen.sil.simulate import simulate_plan, simulate_program


def _real(t) -> Fraction:
    return Fraction(t.coef) / Fraction(2) ** t.frac


def _max_y2_vs_ideal(d, plan) -> float:
    ideal = simulate_program(d, plan.controller, realize(d, plan.controller), THESIS)
    tr, bt = simulate_plan(d, plan, THESIS)
    assert not any(bt.saturations.values())
    return float(np.max(np.abs(tr.y[:, 1] - ideal.y[:, 1])))


def test_pfoh16_xp_1_coefficients_carry_two_integers(nominal, plans32_16):
    """Every coefficient of xp_1 (mass-1 velocity estimate) is its coarse integer plus its fine
    one: together within one LSB of the fine grid of the ideal coefficient (computed here in
    rational arithmetic from the float program), a grid 13 bits finer than xp_1's own."""
    plan = plans32_16[("pfoh_lqg", 16)]
    assert plan.program.fine == (("xp_1_fine", "xp_1"),)
    xp_1 = next(a for a in realize(nominal, "pfoh_lqg", "difference").assigns if a.target == "xp_1")
    ideal = {t.source: Fraction(t.coef) for t in xp_1.terms}
    coarse = {t.var: t for t in plan.assign("xp_1").terms}
    fine = plan.assign("xp_1_fine").terms
    assert len(fine) == 10
    for t in fine:
        c = coarse[t.var]
        assert t.frac - c.frac == 13
        err = (_real(c) + _real(t) - ideal[c.source.removesuffix(" (coarse part)")]) * 2**t.frac
        assert abs(err) <= 1, (t.var, float(err))
    # the fine sum enters exactly: coefficient 1 on the target's accumulator point
    link = next(t for t in plan.assign("xp_1").terms if t.var == "xp_1_fine")
    assert (link.coef, link.frac) == (1, 0) and plan.formats["xp_1_fine"].frac == plan.assign("xp_1").acc_frac


def test_one_lsb_on_a_fine_integer_is_not_offset_free(nominal, plans32_16):
    """The fine sum is exactly 0 at rest (its position integers sum to 0): one LSB more on one
    of them and the plan's rest-point proof fails."""
    plan = plans32_16[("pfoh_lqg", 16)]
    assert plan.offset.offset_free
    assigns = tuple(
        dataclasses.replace(
            pa, terms=tuple(dataclasses.replace(t, coef=t.coef + 1) if t.var == "xhat_2" else t for t in pa.terms)
        )
        if pa.target == "xp_1_fine"
        else pa
        for pa in plan.assigns
    )
    bad = dataclasses.replace(plan, assigns=assigns)
    proof = _offset_proof(bad.program, bad.assigns, loop_model(bad.quantized_program(), nominal.plant))
    assert not proof.offset_free and "not offset-free" in proof.text()


@pytest.mark.slow
def test_without_two_part_coefficients_the_pfoh16_misses_4e_4(nominal, plans32_16, monkeypatch):
    """The same planner with two-part coefficients switched off (and the feedback at shift
    word - 1 kept): the coefficient bound on y2 is twice as large, and the thesis scenario
    ends 5.2e-4 from the ideal design instead of 1.6e-4."""
    plan = plans32_16[("pfoh_lqg", 16)]
    monkeypatch.setattr(planmod, "FINE_SHARE", float("inf"))
    plain = make_plan(realize_controller(nominal, "pfoh_lqg"), 16)
    assert plain.program.fine == () and plain.assign("xp_2").residue
    assert plain.coefficient_error_bound["y2"] > 2.0 * plan.coefficient_error_bound["y2"]
    with_fine, without = _max_y2_vs_ideal(nominal, plan), _max_y2_vs_ideal(nominal, plain)
    assert with_fine < 2e-4 < 4e-4 < without


@pytest.mark.parametrize("name", ["pi", "pid", "zoh_lqg", "pfoh_lqg"])
def test_feedback_at_word_minus_1_only_where_it_can_move_y2(plans32_16, name):
    """16 bits: the roundings with a shift of 15 bits get feedback where it pays (the PFOH's
    mass-2 position prediction xp_2 among them); 32 bits: no rounding at a shift of 31 bits gets
    feedback, its effect on y2 (~1e-9) is below the planner's resolution of 1e-6."""
    p16, p32 = plans32_16[(name, 16)], plans32_16[(name, 32)]
    assert all(pa.shift <= 30 for pa in p32.assigns if pa.residue)
    assert not p32.program.fine
    if name == "pfoh_lqg":
        assert p16.assign("xp_2").shift == 15 and p16.assign("xp_2").residue
    if name == "zoh_lqg":
        assert any(pa.shift == 15 and pa.residue for pa in p16.assigns)
