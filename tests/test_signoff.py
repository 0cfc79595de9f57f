"""The sign-off box: every criterion, its threshold, its value and whose it is, from the plan,
the SIL result and the analyses; the verdict fails on any failed criterion and names whose."""

from __future__ import annotations

from ctrlgen.sil.review.analyses import Analyses
from ctrlgen.sil.review.signoff import box, sign_off


def _result(plan, scale: float = 0.5) -> dict:
    """A SIL result whose errors are ``scale`` times the plan's bounds, bit-true."""
    eb = plan.error_bound
    ideal = plan.error_bound["y2"] + plan.coefficient_error_bound["y2"]
    return {
        "max_abs_diff_bittrue": 0,
        "max_abs_err_u": scale * eb["u"],
        "error_bound_u": eb["u"],
        "max_abs_err_y2": scale * eb["y2"],
        "error_bound_y2": eb["y2"],
        "max_abs_err_y2_ideal": scale * ideal,
        "bound_y2_ideal": ideal,
        "steady_error": 1e-9,
        "steady_error_float": 1e-9,
    }


def _campaign(c: float, f: float) -> Analyses:
    g = {"runs": 101, "pass": {"stable": c}, "fail_count": {"stable": round(101 * (1 - c))}, "worst": {}}
    fl = {"runs": 101, "pass": {"stable": f}, "fail_count": {"stable": round(101 * (1 - f))}, "worst": {}}
    return Analyses(campaign={"name": "mc", "groups": {"zoh_lqg": {"32": g, "float": fl}}})


def test_a_faithful_32_bit_plan_passes_with_what_was_not_run_named(plans32_16):
    plan = plans32_16[("zoh_lqg", 32)]
    s = sign_off(plan, _result(plan), Analyses(), "zoh_lqg32", stale=False)
    assert s.verdict == "pass" and not s.failed
    assert s.reason() == "pass (Frama-C Eva, Frama-C WP, MISRA C:2012, campaign: not run)"
    names = [c.name for c in s.criteria]
    assert names[:4] == [
        "C = bit-true model",
        "|Δu| vs the float program",
        "|Δy2| vs the float program",
        "|Δy2| vs the ideal design",
    ]
    acc = next(c for c in s.criteria if c.name == "accuracy asked on y2")
    assert acc.ok and acc.value == f"bound {plan.selection.bound:.3g}" and plan.selection.bound <= 1e-6


def test_an_error_above_its_bound_or_one_lsb_off_fails_as_the_cs(plans32_16):
    plan = plans32_16[("pi", 32)]
    r = _result(plan) | {"max_abs_err_u": 1.5 * plan.error_bound["u"]}
    s = sign_off(plan, r, Analyses(), "pi32", stale=False)
    assert [c.name for c in s.failed] == ["|Δu| vs the float program"] and s.reason().startswith("fail: the C's: |Δu|")
    s = sign_off(plan, _result(plan) | {"max_abs_diff_bittrue": 1}, Analyses(), "pi32", stale=False)
    assert s.failed[0].name == "C = bit-true model" and s.failed[0].value == "1 LSB"


def test_unmet_accuracy_is_the_plans_failure_and_its_first_risk(plans32_16):
    plan = plans32_16[("pi", 16)]
    s = sign_off(plan, _result(plan), Analyses(), "pi16", stale=False)
    assert plan.selection.bound > plan.selection.max_error_y == 1e-6
    assert [(c.name, c.whose) for c in s.failed] == [("accuracy asked on y2", "plan")]
    assert s.risks[0].text.startswith(f"accuracy asked not met: bound on y2 {plan.selection.bound:.3g} > 1e-06")


def test_a_campaign_failure_the_float_design_shares_is_the_designs(plans32_16):
    plan = plans32_16[("zoh_lqg", 32)]
    shared = sign_off(plan, _result(plan), _campaign(0.861, 0.861), "zoh_lqg32", stale=False)
    assert [(c.name, c.whose) for c in shared.failed] == [("campaign: stable", "design")]
    assert shared.reason() == "fail: the design's: campaign: stable 86.1 % of 101, float 86.1 % (threshold 100 % of runs)"
    own = sign_off(plan, _result(plan), _campaign(0.95, 1.0), "zoh_lqg32", stale=False)
    assert [(c.name, c.whose) for c in own.failed] == [("campaign: stable", "C")]
    ok = sign_off(plan, _result(plan), _campaign(1.0, 0.9), "zoh_lqg32", stale=False)
    assert ok.verdict == "pass"


def test_risks_rank_and_link_to_what_they_name(plans32_16):
    plan = plans32_16[("pfoh_lqg", 16)]
    s = sign_off(plan, _result(plan) | {"steady_error": 3e-5, "steady_error_float": 9e-7}, Analyses(), "pfoh_lqg16", stale=True)
    w = [k.weight for k in s.risks]
    assert w == sorted(w, reverse=True) and s.risks[0].anchor == "code"
    lost = [k for k in s.risks if "lost" in k.text]
    assert lost and all(k.anchor == "plan" for k in lost)
    assert any(k.text == "steady-state |r - y2| of the C 3e-05 against 9e-07 in float" for k in s.risks)
    for k in s.risks:
        if k.anchor.startswith("v-"):
            assert plan.headroom_bits(k.anchor[2:]) < 1.0
    html = box(s)
    assert html.count("<li><a href=") == min(6, len(s.risks)) and 'id="signoff"' in html
