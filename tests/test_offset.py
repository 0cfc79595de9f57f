"""Offset-free realizations: the rest-point proof, its failure on a perturbed integer,
rounding-error feedback, authority for large loads, planner word lengths."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ctrlgen.cli import main
from ctrlgen.config import Config
from ctrlgen.errors import PlanError
from ctrlgen.fixed.bittrue import BitTrue
from ctrlgen.fixed.linear import loop_model
from ctrlgen.fixed.plan import _offset_proof, make_plan
from ctrlgen.fixed.scaling import PlannedTerm
from ctrlgen.pipeline import design_all, realize, realize_controller
from ctrlgen.realization.program import THESIS_REALIZATIONS, run_float
from ctrlgen.sil.scenario import LARGE_LOADS, THESIS, Scenario
from ctrlgen.sil.simulate import simulate_float, simulate_plan, simulate_program


@pytest.fixture(scope="module")
def pf16(nominal):
    return make_plan(realize_controller(nominal, "pfoh_lqg"), 16)


def _perturbed(plan, target: str, var: str, delta: int = 1):
    """The plan with the integer of ``var`` in ``target`` moved by ``delta`` LSB."""
    assigns = []
    for pa in plan.assigns:
        if pa.target == target:
            terms = tuple(dataclasses.replace(t, coef=t.coef + delta) if t.var == var else t for t in pa.terms)
            pa = dataclasses.replace(pa, terms=terms)
        assigns.append(pa)
    return dataclasses.replace(plan, assigns=tuple(assigns))


def test_every_chosen_plan_is_offset_free(plans32_16):
    for (name, word), plan in plans32_16.items():
        assert plan.offset.offset_free, (name, word, plan.offset.text())
        # the floating-point DC gains of the quantized loop agree with the exact proof
        assert abs(plan.offset.dc_gain_r - 1.0) < 1e-9 and abs(plan.offset.dc_gain_d) < 1e-9


@pytest.mark.parametrize("target, var", [("xp_1", "xhat_0"), ("xi_next", "y1"), ("xm_0_next", "xm_0")])
def test_one_lsb_on_a_rest_coefficient_is_not_offset_free(nominal, pf16, target, var):
    """The proof can fail: one rest-point integer moved by one LSB breaks it, and the
    quantized loop's DC gain moves off 1 (r) or 0 (load)."""
    bad = _perturbed(pf16, target, var)
    model = loop_model(bad.quantized_program(), nominal.plant)
    proof = _offset_proof(bad.program, bad.assigns, model)
    assert not proof.offset_free
    assert "not offset-free" in proof.text()
    assert abs(proof.dc_gain_r - 1.0) > 1e-7 or abs(proof.dc_gain_d) > 1e-7


def test_direct_pfoh_16_is_not_offset_free_and_its_dc_gain_predicts_the_offset(nominal):
    """The direct realization rounds each coefficient on its own: the rest point moves, and the
    quantized loop's DC gain from r is the measured steady state (no noise, no load)."""
    plan = make_plan(realize_controller(nominal, "pfoh_lqg"), 16, realization="direct")
    assert not plan.offset.offset_free
    sc = Scenario(d_steps=(), noise_amp=0.0, name="step")
    tr, _ = simulate_plan(nominal, plan, sc)
    # 1.3 % off; the DC gain predicts it to within the rounding's share (10 %)
    assert abs(plan.offset.dc_gain_r - 1.0) > 1e-2
    assert abs((1.0 - tr.y[-1, 1]) / (1.0 - plan.offset.dc_gain_r) - 1.0) < 0.1


def test_candidates_side_by_side_and_forced(nominal, pf16):
    rows = {c["realization"]: c for c in pf16.candidates}
    assert set(rows) == set(THESIS_REALIZATIONS)  # delta is for state-space controllers
    assert pf16.realization == "difference+feedback"
    assert not rows["direct"]["offset_free"] and rows["difference"]["offset_free"]
    # feedback lowers the rounding's bound on y2 several times
    assert rows["difference+feedback"]["rounding_bound_tracked"] < 0.3 * rows["difference"]["rounding_bound_tracked"]
    forced = make_plan(realize_controller(nominal, "pfoh_lqg"), 16, realization="difference")
    assert forced.realization == "difference" and len(forced.candidates) == 1
    assert forced.state_words == rows["difference"]["state_words"] < rows["difference+feedback"]["state_words"]


@pytest.mark.slow
def test_feedback_residue_semantics(nominal, pf16):
    """The residue is what the rounding dropped: acc + residue_in = 2^shift target + residue_out,
    for every feedback assignment at every step of the thesis run (exact integer identity)."""
    fb = [pa for pa in pf16.assigns if pa.residue]
    assert len(fb) >= 9
    states = set(pf16.program.states)
    checked = []

    class Checked(BitTrue):
        def step_int(self, inputs):
            before = dict(zip(self.names, self.v))
            vals = super().step_int(inputs)
            env = before | {v: x for v, x in zip(self.names, vals) if v not in states}
            now = dict(zip(self.names, vals))
            for pa in fb:
                acc = sum(t.coef * env[t.var] for t in pa.terms) + before[pa.residue]
                res = now[pa.residue + "_next"]
                assert acc == now[pa.target] * (1 << pa.shift) + res
                assert -(1 << (pa.shift - 1)) <= res < (1 << (pa.shift - 1))
            checked.append(1)
            return vals

    from ctrlgen.sil.simulate import simulate_with

    simulate_with(nominal, "pfoh_lqg", Checked(pf16), THESIS, substeps=1)
    assert len(checked) > 2000


@pytest.mark.slow
def test_float_program_is_unchanged_by_the_realization(nominal):
    """The difference realization is the same controller: in float64 its u equals the direct one."""
    for name in ("zoh_lqg", "pfoh_lqg", "pid"):
        a = simulate_program(nominal, name, realize(nominal, name, "direct"), THESIS)
        b = simulate_program(nominal, name, realize(nominal, name, "difference"), THESIS)
        assert np.max(np.abs(a.u - b.u)) < 1e-9


@pytest.mark.slow
def test_16_bit_state_feedback_at_float_quality(nominal, plans32_16):
    """Thesis scenario: the 16-bit ZOH and PFOH stay within 4e-4 of the ideal design on y2 in
    the worst case... measured; PFOH's load peak within 2 % of the float design's, and the
    thesis ranking (PFOH better than ZOH on load peak, noise on u, peak u) holds at 16 bits."""
    from ctrlgen.sil.metrics import scenario_metrics

    m = {}
    for name, limit in (("zoh_lqg", 4e-4), ("pfoh_lqg", 4e-4)):
        ideal = simulate_program(nominal, name, realize(nominal, name), THESIS)
        tr, bt = simulate_plan(nominal, plans32_16[(name, 16)], THESIS)
        assert np.max(np.abs(tr.y[:, 1] - ideal.y[:, 1])) < limit
        assert not any(bt.saturations.values())
        m[name] = scenario_metrics(tr, THESIS)
    fl = scenario_metrics(simulate_float(nominal, "pfoh_lqg", THESIS, substeps=1), THESIS)
    assert abs(m["pfoh_lqg"]["load_peak"] / fl["load_peak"] - 1.0) < 0.02
    for k in ("load_peak", "noise_u", "peak_u"):
        assert m["pfoh_lqg"][k] < m["zoh_lqg"][k], k


@pytest.mark.slow
@pytest.mark.parametrize("sc", LARGE_LOADS, ids=lambda s: s.name)
@pytest.mark.parametrize("name", ["pi", "pid", "zoh_lqg", "pfoh_lqg"])
def test_large_loads_rejected_without_saturation(nominal, plans32_16, sc, name):
    """Loads the actuator can balance (-2, +5 with limits +-10): the fixed-point loop ends where
    the float loop does (within 1e-3), no variable of the program saturates, and the measured
    inputs never clip (the PI's y reaches 13.4 under d = +5), at both word lengths."""
    fl = simulate_float(nominal, name, sc, substeps=1)
    for word in (16, 32):
        plan = plans32_16[(name, word)]
        assert plan.authority, "the effort variables are sized for the limits"
        tr, bt = simulate_plan(nominal, plan, sc)
        assert abs(tr.y[-1, 1] - fl.y[-1, 1]) < 1e-3
        assert not any(bt.saturations.values()), bt.saturations
        for m in plan.program.measures:
            y = tr.y[:, 1] if m in ("y", "y2") else tr.y[:, 0]
            assert np.abs(y).max() < plan.formats[m].max_real, (m, np.abs(y).max())


def test_authority_costs_bits_and_is_reported(plans32_16):
    pi = plans32_16[("pi", 16)]
    rng, bits = pi.authority["I"]
    assert rng >= 10.0 and bits >= 1
    assert pi.formats["I"].max_real >= rng


def test_planner_words_12_to_32(nominal):
    bounds = []
    for word in (12, 20, 24, 28):
        plan = make_plan(realize_controller(nominal, "zoh_lqg"), word, realization="difference")
        assert plan.word == word and plan.offset.offset_free
        bounds.append(plan.error_bound["u"])
    assert all(a > b for a, b in zip(bounds, bounds[1:]))
    with pytest.raises(PlanError, match="outside 12..32"):
        make_plan(realize_controller(nominal, "pi"), 40)


@pytest.mark.slow
def test_plan_cli_realization_and_word(capsys):
    assert main(["plan", "--controller", "pi", "--word", "20", "--realization", "direct"]) == 0
    out = capsys.readouterr().out
    assert "realization: direct (forced)" in out and "analysis result" in out
    assert main(["plan", "--controller", "pi", "--word", "40"]) == 2
    assert "--word" in capsys.readouterr().err


def test_rest_vectors_are_the_plant_rest(nominal):
    """At rest: positions r, velocities 0, the disturbance estimate = -u (the load)."""
    from ctrlgen.realization.rest import rest_vectors

    p = realize(nominal, "zoh_lqg")
    r, u = (dict(x) for x in rest_vectors(p))
    assert r["xhat_0"] == r["xhat_2"] == r["xm_0"] == 1 and r["xhat_1"] == r["xm_1"] == 0 and r["xi"] == 0
    assert u["xi"] == -1 and u["u"] == 1 and u["xhat_0"] == 0
    state = {s: 0.0 for s in p.states} | {"xhat_0": 0.7, "xhat_2": 0.7, "xm_0": 0.7, "xm_2": 0.7, "xi": -0.3}
    vals, nxt = run_float(p, state, {"r": 0.7, "y1": 0.7, "y2": 0.7})
    assert abs(vals["u"] - 0.3) < 1e-9
    assert max(abs(nxt[s] - state[s]) for s in p.states) < 1e-9


@pytest.mark.slow
def test_other_plant_offset_free_and_large_load(tmp_path):
    """A different two-mass plant (heavier, stiffer, slower sampling): every chosen plan is
    offset-free and the 16-bit PFOH rejects a load of +5 like the float loop."""
    d = design_all(Config().with_(plant={"k": 300.0, "m1": 3.5, "m2": 1.8}, sampling={"h": 0.02}))
    sc = LARGE_LOADS[1]
    fl = simulate_float(d, "pfoh_lqg", sc, substeps=1)
    for name in ("pid", "zoh_lqg", "pfoh_lqg"):
        plan = make_plan(realize_controller(d, name), 16)
        assert plan.offset.offset_free, (name, plan.offset.text())
    tr, bt = simulate_plan(d, make_plan(realize_controller(d, "pfoh_lqg"), 16), sc)
    assert abs(tr.y[-1, 1] - fl.y[-1, 1]) < 1e-3 and not any(bt.saturations.values())


def test_pivot_keeps_the_rest_sum(pf16):
    """In the difference form the position integers of xp_1 (a velocity: rest value 0) sum to
    exactly 0 on the common binary point; in the direct form they do not."""
    pa = pf16.assign("xp_1")
    pos = {"xhat_0", "xhat_2", "y1", "y2", "xm_0", "xm_2"}
    s = sum(PlannedTerm.real.fget(t) for t in pa.terms if t.var in pos)
    assert s == 0.0


QUIET = Scenario(noise_amp=0.0, name="thesis-no-noise")


def _steady_lsb(nominal, plan) -> float:
    """max |y2 - y2 of the float loop| over 50-60 s of the thesis scenario without noise, in
    LSB of the y2 input."""
    fl = simulate_float(nominal, plan.controller, QUIET, substeps=1)
    tr, _ = simulate_plan(nominal, plan, QUIET)
    late = fl.t >= 50.0
    return float(np.abs(tr.y[late, 1] - fl.y[late, 1]).max() / plan.formats[plan.program.measures[-1]].lsb)


@pytest.mark.slow
def test_double_word_integrator_removes_the_pi_limit_cycle(nominal, plans32_16):
    """The 16-bit PI reads its integrator whole (I + I_res): its steady state after the load
    step stays within 1 LSB of the y2 input of the float loop's (0.23 LSB); with I read rounded,
    the same integers otherwise, the loop cycles around the rest point over 3 times as far."""
    pi = plans32_16[("pi", 16)]
    assert pi.double_words == ("I",)
    v = pi.assign("v")
    assert [t.coef for t in v.terms if t.var == "I_res"] == [1]  # the low word on v's binary point
    whole = _steady_lsb(nominal, pi)
    assert whole < 1.0
    rounded = dataclasses.replace(
        pi, assigns=tuple(dataclasses.replace(a, terms=tuple(t for t in a.terms if t.var != "I_res")) for a in pi.assigns)
    )
    assert _steady_lsb(nominal, rounded) > 2.0 * whole


def test_double_word_reads_leave_the_float_program(nominal, plans32_16):
    """The low words are 0 in float: the program with them is the design's controller."""
    plan = plans32_16[("zoh_lqg", 16)]
    assert plan.double_words
    a = simulate_program(nominal, "zoh_lqg", plan.program, THESIS)
    b = simulate_program(nominal, "zoh_lqg", realize(nominal, "zoh_lqg", "direct"), THESIS)
    assert np.max(np.abs(a.u - b.u)) < 1e-9


@pytest.mark.slow
def test_bounds_with_reproduces_the_plan_and_follows_a_changed_integer(nominal, pf16):
    from ctrlgen.fixed.plan import bounds_with

    rounding, coef = bounds_with(pf16, pf16.assigns)
    assert rounding == pf16.error_bound and coef == pf16.coefficient_error_bound
    moved = _perturbed(pf16, "xp_1", "y1", 1)
    r2, c2 = bounds_with(pf16, moved.assigns)
    assert c2["y2"] != coef["y2"]


def test_integer_elimination_decides_like_fractions():
    """The rest-point solvability check on integer rows, against a direct rational solve."""
    from fractions import Fraction as F

    from ctrlgen.realization.rest import _solvable

    rows = [{"a": F(1, 2), "b": F(3, 4)}, {"a": F(1), "b": F(3, 2)}, {"b": F(1, 8), "c": F(-1)}]
    assert _solvable(rows, [F(1), F(2), F(0)])  # the second row is twice the first
    assert not _solvable(rows, [F(1), F(2) + F(1, 1 << 40), F(0)])  # off by 2^-40: inconsistent
