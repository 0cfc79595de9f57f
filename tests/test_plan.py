"""The fixed-point plan: proven ranges, proven error bounds, and checks that can fail."""

import dataclasses
import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ctrlgen.cli import main
from ctrlgen.config import Config
from ctrlgen.design.designs import CONTROLLERS
from ctrlgen.errors import PlanError
from ctrlgen.fixed.arith import Format
from ctrlgen.fixed.bittrue import BitTrue
from ctrlgen.fixed.l1 import impulse_response, l1_gains
from ctrlgen.fixed.linear import loop_model
from ctrlgen.fixed.plan import make_plan
from ctrlgen.fixed.plan_report import format_plan
from ctrlgen.fixed.scaling import plan_assign
from ctrlgen.pipeline import design_all, realize_controller
from ctrlgen.sil.scenario import THESIS, Scenario, worst_case
from ctrlgen.sil.simulate import compare_plan, loop_spec, simulate_plan

WORDS = (32, 16)
CASES = [(n, w) for w in WORDS for n in CONTROLLERS]


@pytest.fixture(scope="module")
def plans(nominal):
    return {(n, w): make_plan(realize_controller(nominal, n), w) for n, w in CASES}


def _within_bounds(plan, c):
    for z in ("u", "y1", "y2"):
        assert c["fixed_vs_quantized"][z] <= plan.error_bound[z], z
        assert c["fixed_vs_ideal"][z] <= plan.error_bound[z] + plan.coefficient_error_bound[z], z
    assert not any(c["saturations"].values())
    assert not any(c["clamps"].values())


@pytest.mark.parametrize("name, word", CASES)
def test_thesis_scenario_within_bounds(nominal, plans, name, word):
    plan = plans[(name, word)]
    assert plan.linear_guarantee
    c = compare_plan(nominal, plan, THESIS)
    _within_bounds(plan, c)
    # the simulated peaks lie inside the proven ranges
    for v, peak in c["peaks"].items():
        assert peak <= plan.guaranteed[v] + plan.formats[v].lsb, v


@pytest.mark.slow
@pytest.mark.parametrize("name, word", CASES)
@pytest.mark.parametrize("output", ["u", "plant_y2"])
def test_worst_case_sequences_reach_the_proven_range(nominal, plans, name, word, output):
    plan = plans[(name, word)]
    out = plan.u_var if output == "u" else output
    model = loop_model(plan.quantized_program(), nominal.plant)
    sc = worst_case(model, out, 1500, loop_spec(nominal, name).h, plan.bounds)
    c = compare_plan(nominal, plan, sc)
    _within_bounds(plan, c)
    fixed = c["traces"][0]
    reached = abs(fixed.u[-1]) if output == "u" else abs(fixed.y[-1, 1])
    z = "u" if output == "u" else "y2"
    # the l1 bound is tight: the sign sequence attains the ideal loop's bound, up to the
    # tail, the coefficient quantization and the rounding
    slack = plan.error_bound[z] + plan.coefficient_error_bound[z]
    assert 0.999 * plan.ideal_range[out] - slack <= reached <= plan.guaranteed[out]


def test_32_bit_quantized_poles_equal_the_ideal_ones(plans):
    for n in CONTROLLERS:
        p = plans[(n, 32)]
        h = p.program.h
        zq, zi = np.exp(p.quantized_poles * h), np.exp(p.ideal_poles * h)
        # the reference model's double poles (s = -alpha, -beta) split like sqrt(coefficient error)
        assert max(np.abs(zq - z).min() for z in zi) < 2e-5


def test_error_bounds_shrink_with_the_word(plans):
    for n in CONTROLLERS:
        assert plans[(n, 32)].error_bound["u"] < 1e-3 * plans[(n, 16)].error_bound["u"]


@pytest.mark.parametrize("name, word", CASES)
def test_accumulators_fit_for_any_word_inputs(plans, name, word):
    """Most negative and most positive integers on every input, in every pattern: no partial
    sum leaves the accumulator (the proof is for any word values) and u stays in its limits."""
    plan = plans[(name, word)]
    a = plan.arith
    bt = BitTrue(plan)
    u = plan.assign(plan.u_var)
    rng = np.random.default_rng(3)
    for _ in range(400):
        ins = [int(x) for x in rng.choice([a.word_min, a.word_max, 0, -1], size=len(plan.program.inputs))]
        vals = bt.step_int(ins)
        assert u.clamp[0] <= vals[bt.names.index(plan.u_var)] <= u.clamp[1]
    for pa in plan.assigns:
        assert pa.acc_bound <= a.acc_max


def test_output_saturates_at_both_limits(nominal, plans):
    """Inputs far outside the declared bounds: u sits exactly on its integer limits."""
    plan = plans[("pid", 32)]
    bt = BitTrue(plan)
    lo, hi = plan.assign("u").clamp
    vals = bt.step_int([plan.arith.word_max, plan.arith.word_min])
    assert vals[bt.names.index("u")] == hi
    for _ in range(3):
        vals = bt.step_int([plan.arith.word_min, plan.arith.word_max])
    assert vals[bt.names.index("u")] == lo
    assert bt.clamps["u"] >= 2


def _random_scenario(draw_r, draw_d, draw_n, h, bounds):
    n = len(draw_r)
    return Scenario(
        t_end=(n - 1) * h,
        r_steps=(),
        d_steps=(),
        r_table=bounds.r_max * np.array(draw_r),
        d_table=bounds.d_max * np.array(draw_d),
        noise_table=bounds.n_max * np.array(draw_n),
        table_h=h,
        name="hypothesis",
    )


unit = st.sampled_from([-1.0, 1.0]) | st.floats(-1.0, 1.0, allow_nan=False)


@pytest.mark.slow
@pytest.mark.parametrize("name, word", CASES)
def test_random_sequences_within_bounds_never_overflow(nominal, plans, name, word):
    plan = plans[(name, word)]
    h = loop_spec(nominal, name).h
    steps = 150

    @settings(
        max_examples=12,
        deadline=None,
        derandomize=True,
        suppress_health_check=[HealthCheck.large_base_example, HealthCheck.too_slow],
    )
    @given(
        st.lists(unit, min_size=steps, max_size=steps),
        st.lists(unit, min_size=steps, max_size=steps),
        st.lists(st.tuples(unit, unit), min_size=steps, max_size=steps),
    )
    def check(r, d, n):
        c = compare_plan(nominal, plan, _random_scenario(r, d, n, h, plan.bounds))  # raises on overflow
        _within_bounds(plan, c)

    check()


def _narrowed(plan, var):
    """The plan with ``var`` (and its state partner) one bit narrower; coefficients re-planned."""
    names = {var, var[: -len("_next")] if var.endswith("_next") else var + "_next"} & set(plan.formats)
    formats = dict(plan.formats) | {v: Format(plan.word, plan.formats[v].frac + 1) for v in names}
    assigns = tuple(plan_assign(a, formats, plan.arith, plan.program.rest) for a in plan.program.assigns)
    for pa in assigns:
        if pa.residue:
            formats[pa.residue] = formats[pa.residue + "_next"] = Format(plan.word, pa.acc_frac)
    return dataclasses.replace(plan, formats=formats, assigns=assigns)


@pytest.mark.slow
@pytest.mark.parametrize("name, var", [("zoh_lqg", "xhat_1"), ("pfoh_lqg", "xhat_1"), ("pfoh_lqg", "ufb")])
def test_one_bit_too_narrow_is_caught(nominal, name, var):
    """With no margin, a variable one bit narrower than planned saturates on its worst case."""
    plan = make_plan(realize_controller(nominal, name), 32, margin_bits=0)
    model = loop_model(plan.quantized_program(), nominal.plant)
    sc = worst_case(model, var, 1500, loop_spec(nominal, name).h, plan.bounds)
    _, ok = simulate_plan(nominal, plan, sc)
    assert not any(ok.saturations.values())
    _, broken = simulate_plan(nominal, _narrowed(plan, var), sc)
    assert sum(broken.saturations.values()) > 0


def test_a_bound_without_the_tail_is_caught(nominal):
    """l1 truncated after 100 samples (no tail term) is exceeded by the worst-case sequence;
    the bound with the proven tail is not."""
    plan = make_plan(realize_controller(nominal, "pi"), 32)
    model = loop_model(plan.quantized_program(), nominal.plant)
    k = model.out("plant_y2")
    ex = [model.inp(n) for n in model.exogenous]
    W = np.array([plan.bounds.r_max, plan.bounds.d_max, plan.bounds.n_max])
    hr = impulse_response(model.A, model.B[:, ex], model.C[k : k + 1], model.D[k : k + 1, ex], 100)
    truncated = float(np.abs(hr).sum(axis=0)[0] @ W)
    proven = float(l1_gains(model.A, model.B[:, ex], model.C[k : k + 1], model.D[k : k + 1, ex])[0] @ W)
    sc = worst_case(model, "plant_y2", 1500, nominal.pi.h, plan.bounds)
    tr, _ = simulate_plan(nominal, plan, sc)
    reached = abs(tr.y[-1, 1])
    assert reached > truncated * 1.01
    assert reached <= proven


@pytest.mark.slow
def test_l1_tail_bound_against_a_long_sum(nominal):
    plan = make_plan(realize_controller(nominal, "pfoh_lqg"), 32)
    m = loop_model(plan.program, nominal.plant)
    g = l1_gains(m.A, m.B, m.C, m.D)
    long = np.abs(impulse_response(m.A, m.B, m.C, m.D, 20000)).sum(axis=0)
    assert np.all(g >= long)
    assert np.all(g <= long * (1 + 1e-6) + 1e-10 * long.max(axis=1, keepdims=True))


@pytest.mark.slow
def test_unstable_quantized_loop_is_refused():
    # a PI tuned to a damping of 0.016 sampled at 1 ms: fine in float and at 32 bits; at 16 bits
    # the quantized loop is (too close to) unstable and refused, naming the plan
    d = design_all(Config().with_(pi={"zeta": 0.016}, sampling={"h": 0.001}))
    make_plan(realize_controller(d, "pi"), 32, realization="direct")
    with pytest.raises(PlanError, match=r"pi \(16-bit, direct\): .*(unstable|too slow)"):
        make_plan(realize_controller(d, "pi"), 16, realization="direct")


@pytest.mark.slow
def test_plan_cli_json(capsys):
    assert main(["plan", "--controller", "pid", "--json"]) == 0
    j = json.loads(capsys.readouterr().out)["pid"]
    for key in ("variables", "error_bound_u", "error_bound_y2", "coefficient_error_bound_u", "ideal_poles", "quantized_poles"):
        assert key in j
    v = {x["name"]: x for x in j["variables"]}
    assert {"name", "word", "frac_bits", "guaranteed_max", "simulated_max"} <= set(v["u"])
    assert v["I"]["simulated_max"] <= v["I"]["guaranteed_max"]
    thesis = j["evidence"][0]
    assert thesis["scenario"] == "thesis" and thesis["fixed_vs_quantized"]["u"] <= j["error_bound_u"]


@pytest.mark.slow
def test_plan_cli_max_error(capsys):
    assert main(["plan", "--controller", "pid", "--max-error-u", "0.001", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)["pid"]
    w = r["smallest_word"]
    words = {int(k): v for k, v in r["words"].items()}
    # the word lengths from 12 are tried in order up to the first that meets X
    assert sorted(words) == list(range(12, w + 1)) and 16 < w < 32
    assert words[w]["total"] <= 1e-3 < words[w - 1]["total"]
    assert main(["plan", "--controller", "pi", "--max-error-u", "1e-12"]) == 1
    assert "no word length meets" in capsys.readouterr().out
    assert main(["plan", "--max-error-u", "-3"]) == 2
    capsys.readouterr()
    assert main(["plan", "--max-error-y", "5e9"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--max-error-y" in err and "fixed.max_error_y" in err


@pytest.mark.slow
@pytest.mark.parametrize("limit", [4.0, 8.0, 16.0])
def test_power_of_two_limits_fit_their_format(limit):
    d = design_all(Config().with_(signals={"u_min": -limit, "u_max": limit}))
    for name in CONTROLLERS:
        p = make_plan(realize_controller(d, name), 32)
        f = p.formats[p.u_var]
        lo, hi = p.assign(p.u_var).clamp
        assert f.to_real(hi) == limit and f.to_real(lo) == -limit


@pytest.mark.slow
def test_linear_guarantee_uses_the_deployed_loop(nominal):
    """A limit between the ideal loop's peak and the quantized, rounding loop's peak: the
    clamp can engage, and the plan says so."""
    p = make_plan(realize_controller(nominal, "pid"), 16)
    assert p.ideal_range["u"] < p.guaranteed["u"]
    tight = (p.ideal_range["u"] + p.guaranteed["u"]) / 2
    q = make_plan(realize_controller(design_all(Config().with_(signals={"u_max": tight})), "pid"), 16)
    assert not q.linear_guarantee
    assert any("limits are inactive" in n for n in q.notes)


def test_signals_that_excite_nothing_are_refused_clearly():
    d = design_all(Config().with_(signals={"d_max": 0.0, "n_max": 0.0}))
    with pytest.raises(PlanError, match=r"xi.*declare signals\.d_max or signals\.n_max"):
        make_plan(realize_controller(d, "zoh_lqg"), 32)
    d = design_all(Config().with_(signals={"d_max": 0.0, "n_max": 0.0}, sampling={"h": 0.005}))
    with pytest.raises(PlanError):  # marginally stable: a PlanError, never a LinAlgError
        make_plan(realize_controller(d, "zoh_lqg"), 32)


def test_a_live_term_that_rounds_to_zero_is_refused(nominal):
    from ctrlgen.fixed.scaling import PlannedTerm
    from ctrlgen.fixed.scaling import check_dropped as _check_dropped

    plan = make_plan(realize_controller(nominal, "pi"), 16, realization="direct")
    a = plan.assign("I_next")
    dead = PlannedTerm("r", 0, a.acc_frac - plan.formats["r"].frac, 1e-3, "tiny")
    broken = dataclasses.replace(a, dropped=(dead,))
    _check_dropped(
        "pi (16-bit)", (dataclasses.replace(a, dropped=(dataclasses.replace(dead, ideal=1e-9),)),), plan.formats, plan.guaranteed
    )
    with pytest.raises(PlanError, match="I_next: the term tiny"):
        _check_dropped("pi (16-bit)", (broken,), plan.formats, plan.guaranteed)


def _offset_free_rows(plan):
    return [c for c in plan.candidates if "error" not in c and c["offset_free"]]


def test_max_error_y_picks_the_cheapest_candidate_that_meets_it(nominal, plans):
    """The shipped 32-bit PID meets fixed.max_error_y with its cheapest offset-free candidate;
    a requirement between that one's bound and the most accurate one's picks the accurate one."""
    from ctrlgen.fixed.choice import candidate_row
    from ctrlgen.fixed.cost import mac_bound

    shipped = plans[("pid", 32)]
    rows = _offset_free_rows(shipped)
    cheap = min(rows, key=lambda r: (r["cost"], r["state_words"], r["bound_tracked"]))
    accurate = min(rows, key=lambda r: r["bound_tracked"])
    # a real trade-off: the accurate candidate costs more instructions
    assert cheap["realization"] != accurate["realization"] and cheap["cost"] < accurate["cost"]
    assert accurate["bound_tracked"] < cheap["bound_tracked"] <= shipped.spec.max_error_y
    assert shipped.realization == cheap["realization"] and shipped.selection.rule == "cheapest"
    assert candidate_row(shipped) == cheap and cheap["cost"] == mac_bound(shipped)
    tight = (cheap["bound_tracked"] + accurate["bound_tracked"]) / 2
    plan = make_plan(realize_controller(nominal, "pid"), 32, max_error_y=tight)
    row = candidate_row(plan)
    assert plan.realization == accurate["realization"] and row["bound_tracked"] <= tight < cheap["bound_tracked"]
    assert plan.selection.rule == "cheapest" and not plan.selection.fallback
    # the plan is made with the accuracy asked, for the choice and for what more arithmetic buys
    assert plan.spec.max_error_y == tight
    assert f"realization: {plan.realization} (the cheapest offset-free candidate" in format_plan(plan)


def test_a_cheaper_candidate_with_an_offset_is_not_picked(plans):
    """The direct 32-bit PFOH is cheaper and its bound meets 1e-6, but its integers break the
    rest point: the difference realization ships."""
    plan = plans[("pfoh_lqg", 32)]
    rows = {c["realization"]: c for c in plan.candidates}
    direct = rows["direct"]
    assert direct["offset_free"] is False and direct["bound_tracked"] <= plan.spec.max_error_y
    assert all(direct["cost"] < r["cost"] for r in _offset_free_rows(plan))
    assert plan.realization == min(_offset_free_rows(plan), key=lambda r: r["cost"])["realization"] != "direct"


def test_no_candidate_meets_the_requirement_the_most_accurate_and_a_fact_line(plans):
    """At 16 bits no candidate's bound meets 1e-6: the most accurate ships, and the plan (its
    facts, the C header's lines, the JSON) says so."""
    from ctrlgen.fixed.choice import select
    from ctrlgen.fixed.plan_json import plan_to_json

    plan = plans[("pid", 16)]
    rows = [c for c in plan.candidates if "error" not in c]
    req = plan.spec.max_error_y
    assert min(r["bound_tracked"] for r in rows) > req
    best = min(_offset_free_rows(plan), key=lambda r: r["bound_tracked"])
    assert plan.realization == best["realization"] and plan.selection.fallback
    line = f"realization choice: no offset-free candidate's bound on y2 meets fixed.max_error_y = {req:.3g}"
    assert sum(f.startswith(line) for f in plan.facts()) == 1
    assert plan_to_json(plan)["selection"]["fallback"] is True and line in format_plan(plan)
    # 0 asks for the most accurate on purpose: no fallback line
    chosen, sel = select(rows, 0.0)
    assert chosen == best and sel.rule == "most accurate" and not sel.fallback
    # a forced realization is reported as forced
    chosen, sel = select(rows[:1], req, forced=True)
    assert sel.text() == "forced"


@pytest.mark.parametrize("name, word", CASES)
def test_the_rounding_bound_splits_into_its_sources(plans, name, word):
    plan = plans[(name, word)]
    parts = [v for _, v in plan.bound_sources]
    assert parts == sorted(parts, reverse=True) and min(parts) > 0
    assert sum(parts) == pytest.approx(plan.error_bound[plan.tracked], rel=1e-12)


def test_the_quantization_of_r_in_the_bound_is_its_gain_times_half_its_lsb(nominal, plans):
    # r reaches the plant only through the controller, so its quantization error has r's own
    # impulse response to y2: a long direct sum of it times half an LSB of r's format
    plan = plans[("pi", 32)]
    m = loop_model(plan.quantized_program(), nominal.plant)
    h = impulse_response(m.A, m.B, m.C, m.D, 20000)[:, m.out("plant_y2"), m.inp("r")]
    expected = np.abs(h).sum() * 0.5 * plan.formats["r"].quantum
    assert dict(plan.bound_sources)["q_r"] == pytest.approx(expected, rel=1e-6)
    assert "input r" in format_plan(plan) and "of which, on y2" in format_plan(plan)
