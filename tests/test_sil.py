"""SIL: the compiled C against the exact sampled plant, bit-true and within the bounds."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ctrlgen.cli import main
from ctrlgen.config import Config
from ctrlgen.design.designs import CONTROLLERS
from ctrlgen.fixed.bittrue import ramp_value
from ctrlgen.fixed.plan import make_plan
from ctrlgen.pipeline import design_all, realize_controller
from ctrlgen.sil.build import build
from ctrlgen.sil.compiled import run_c, sil_check
from ctrlgen.sil.scenario import THESIS, random_scenario
from ctrlgen.sil.simulate import simulate_float

ROOT = Path(__file__).resolve().parent.parent
CASES = [(n, w) for w in (32, 16) for n in CONTROLLERS]
# the builds of the fast tier (make test-fast): one per word
FAST_BUILDS = {("pfoh_lqg", 32), ("zoh_lqg", 16)}


@pytest.mark.parametrize("name, word", [pytest.param(*c, marks=() if c in FAST_BUILDS else pytest.mark.slow) for c in CASES])
def test_thesis_scenario(nominal, built, name, word):
    r = sil_check(built[(name, word)], THESIS).to_json()
    assert r["max_abs_diff_bittrue"] == 0
    assert r["saturations"] == 0 and r["limit_clamps"] == 0
    assert r["max_abs_err_u"] <= r["error_bound_u"]
    assert r["max_abs_err_y1"] <= r["error_bound_y1"]
    assert r["max_abs_err_y2"] <= r["error_bound_y2"]
    assert r["max_abs_err_u_ideal"] <= r["bound_u_ideal"]
    assert r["within_bounds"]


@pytest.mark.slow
@pytest.mark.parametrize("name, word", CASES)
@pytest.mark.parametrize("seed", [11, 12])
def test_random_scenarios_within_declared_bounds(nominal, built, name, word, seed):
    b = built[(name, word)]
    s = nominal.config.signals
    sc = random_scenario(seed, 30.0, b.plan.program.h, s.r_max, s.d_max, s.n_max)
    r = sil_check(b, sc).to_json()
    assert r["max_abs_diff_bittrue"] == 0 and r["saturations"] == 0
    assert r["within_bounds"]


@pytest.mark.slow
def test_sil_metrics_match_the_float_simulation(nominal, built):
    """At 32 bits the C controller reproduces the float design's scenario metrics."""
    for name in CONTROLLERS:
        r = sil_check(built[(name, 32)], THESIS).to_json()
        from ctrlgen.sil.metrics import scenario_metrics

        f = scenario_metrics(simulate_float(nominal, name, THESIS), THESIS)
        for k in ("overshoot", "load_peak", "noise_u"):
            assert r["metrics"][k] == pytest.approx(f[k], rel=1e-4, abs=1e-6), (name, k)


@pytest.mark.slow
def test_pfoh_staircase_approaches_the_ideal_hold(nominal):
    """The PFOH C driven through M DAC updates per period (its own midpoint staircase) converges
    to the ideal first-order hold like 1/M^2 as M grows."""
    ideal = simulate_float(nominal, "pfoh_lqg", THESIS).y[:, 1]
    errs = []
    for m in (1, 4, 16):
        d = design_all(Config().with_(pfoh={"dac_updates": m}))
        b = build(make_plan(realize_controller(d, "pfoh_lqg"), 32))
        run = run_c(b, THESIS, hold="staircase", dac_updates=m)
        errs.append(float(np.abs(run.y[:, 1] - ideal).max()))
    assert errs[0] > 12 * errs[1] > 144 * errs[2]  # 16 per factor 4 in M


@pytest.mark.slow
def test_ramp_helper_is_the_midpoint_staircase(built):
    b = built[("pfoh_lqg", 32)]
    p, ffi, lib = b.prefix, b.ffi, b.lib
    st, inp, out = ffi.new(f"{p}_state *"), ffi.new(f"{p}_in *"), ffi.new(f"{p}_out *")
    lib.pfoh_lqg32_init(st)
    m = 8
    f = b.plan.formats
    inp.r = f["r"].to_int(1.0)
    for k in range(50):
        inp.y1 = inp.y2 = f["y1"].to_int(0.01 * k)
        lib.pfoh_lqg32_step(st, inp, out)
        lo, hi = b.plan.assign("u_next").clamp
        for j in range(m):
            assert lib.pfoh_lqg32_ramp(out, j) == ramp_value(out.u_start, out.du, j, m, 32, (lo, hi))
            assert lib.pfoh_lqg32_ramp(out, j) == min(hi, max(lo, out.u_start + ((2 * j + 1) * out.du) // 2))
        # the slots' mean is the ramp's mean: (u_start + u_next) / 2, up to the rounding of du
        mean = sum(lib.pfoh_lqg32_ramp(out, j) for j in range(m)) / m
        assert abs(mean - (out.u_start + out.u) / 2) <= m / 2 + 1
    assert out.du != 0
    # a late j is taken as the last slot: no overflow for any j, never past the ramp's end
    assert lib.pfoh_lqg32_ramp(out, 2**32 - 1) == lib.pfoh_lqg32_ramp(out, m) == lib.pfoh_lqg32_ramp(out, m - 1)


@pytest.mark.slow
def test_ramp_stays_inside_the_limits(nominal):
    """Swings between the limits with few DAC slots: the rounding of du cannot step past them."""
    for m in (1, 3, 8):
        d = design_all(Config().with_(pfoh={"dac_updates": m}))
        plan = make_plan(realize_controller(d, "pfoh_lqg"), 16)
        b = build(plan)
        lo, hi = plan.assign("u_next").clamp
        f = plan.formats
        st, inp, out = b.ffi.new("pfoh_lqg16_state *"), b.ffi.new("pfoh_lqg16_in *"), b.ffi.new("pfoh_lqg16_out *")
        b.lib.pfoh_lqg16_init(st)
        for k in range(400):
            inp.r = f["r"].to_int(3.0 if (k // 40) % 2 else -3.0)  # beyond r_max: u swings limit to limit
            inp.y1 = inp.y2 = 0
            b.lib.pfoh_lqg16_step(st, inp, out)
            for j in range(m + 2):
                assert lo <= b.lib.pfoh_lqg16_ramp(out, j) <= hi
        assert out.du != 32767 and out.du != -32768  # du never saturates: its format holds (u_max - u_min)/M


@pytest.mark.slow
def test_other_plant_generates_c_that_passes_sil(tmp_path, capsys):
    cfg = tmp_path / "other.toml"
    cfg.write_text("[plant]\nk = 320.0\nm1 = 1.6\nm2 = 1.1\nc1 = 1.5\nc2 = 0.9\n[sampling]\nh = 0.015\n[pid]\nKc = 0.3\n")
    out = tmp_path / "gen"
    assert main(["generate", "--config", str(cfg), "--out", str(out)]) == 0
    assert main(["generate", "--config", str(cfg), "--out", str(out), "--check"]) == 0
    capsys.readouterr()
    for word in ("32", "16"):
        code = main(["sil", "--config", str(cfg), "--from", str(out), "--word", word, "--json"])
        res = capsys.readouterr()
        assert code == 0, res.err + res.out
        j = json.loads(res.out)
        assert set(j) == set(CONTROLLERS)
        assert all(r["max_abs_diff_bittrue"] == 0 and r["within_bounds"] for r in j.values())
    # the default config does not match these sources: refused with a clear error
    assert main(["sil", "--from", str(out), "--controller", "pi"]) == 2


@pytest.mark.slow
def test_sil_cli_json(capsys):
    assert main(["sil", "--controller", "zoh_lqg", "--word", "16", "--json", "--scenario", "random:3"]) == 0
    r = json.loads(capsys.readouterr().out)["zoh_lqg"]
    for key in (
        "steps",
        "max_abs_diff_bittrue",
        "max_abs_err_u",
        "error_bound_u",
        "max_abs_err_y2",
        "error_bound_y2",
        "saturations",
        "metrics",
    ):
        assert key in r
    assert r["max_abs_diff_bittrue"] == 0
    assert main(["sil", "--scenario", "bogus"]) == 2


@pytest.mark.slow
def test_sanitizer_run_is_clean():
    res = subprocess.run([sys.executable, "-m", "ctrlgen.sil.checks.sanitize"], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "runtime error" not in res.stderr
    rep = json.loads(res.stdout)
    assert len(rep) == 8
    for r in rep.values():
        assert r["bittrue_diff"] == 0 and r["outputs_outside_limits"] == 0 and r["bittrue_mismatches"] == 0
    # the extremes did drive words into saturation (a controller whose effort variables are
    # sized for the limits may hold them all)
    assert sum(r["saturations"] for r in rep.values()) > 0


BROKEN = """
import dataclasses, sys
from ctrlgen.config import Config
from ctrlgen.pipeline import design_all
from ctrlgen.fixed.plan import make_plan
from ctrlgen.pipeline import realize_controller
from ctrlgen.fixed.bittrue import ramp_value
from ctrlgen.sil.build import build
d = design_all(Config())
plan = make_plan(realize_controller(d, "zoh_lqg"), 32)
a = plan.assigns[0]
big = tuple(dataclasses.replace(t, coef=plan.arith.coef_max) for t in a.terms)
plan = dataclasses.replace(plan, assigns=(dataclasses.replace(a, terms=big),) + plan.assigns[1:])
b = build(plan, sanitize=True)
st, inp, out = b.ffi.new("zoh_lqg32_state *"), b.ffi.new("zoh_lqg32_in *"), b.ffi.new("zoh_lqg32_out *")
b.lib.zoh_lqg32_init(st)
inp.r = inp.y1 = inp.y2 = 2**31 - 1
for _ in range(100):
    b.lib.zoh_lqg32_step(st, inp, out)
print("no report")
"""


@pytest.mark.slow
def test_sanitizer_catches_an_accumulator_overflow():
    """A plan whose accumulator can overflow (all coefficients at the int32 maximum) is
    reported by UBSan: the sanitizer run can fail."""
    res = subprocess.run([sys.executable, "-c", BROKEN], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode != 0
    assert "signed integer overflow" in res.stderr


@pytest.mark.slow
def test_harness_converts_inputs_like_the_python_model(nominal, built):
    """The integer inputs the C saw are exactly Format.to_int of the plant's outputs plus noise."""
    b = built[("zoh_lqg", 16)]
    s = nominal.config.signals
    sc = random_scenario(4, 10.0, nominal.h, s.r_max, s.d_max, s.n_max)
    run = run_c(b, sc)
    f = b.plan.formats
    t = np.arange(len(run.u)) * nominal.h
    noise = sc.noise(t, np.arange(len(t)))
    for k in range(len(t)):
        y = run.xs[k] @ nominal.plant.C.T + noise[k]
        assert list(run.ins[k]) == [f["r"].to_int(float(sc.r(t[k]))), f["y1"].to_int(float(y[0])), f["y2"].to_int(float(y[1]))]


def test_sil_from_a_damaged_folder_is_refused(tmp_path, capsys):
    import shutil

    src = ROOT / "generated"
    for damage, expect in (
        (lambda d: (d / "manifest.json").write_text("{"), "not a ctrlgen manifest"),
        (lambda d: (d / "manifest.json").write_text("[]"), "not a ctrlgen manifest"),
        (lambda d: (d / "int32" / "pi32.c").write_text("/* edited */\n"), "differs from its manifest"),
    ):
        d = tmp_path / f"g{len(list(tmp_path.iterdir()))}"
        shutil.copytree(src, d)
        damage(d)
        assert main(["sil", "--from", str(d), "--controller", "pi"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and expect in err


def test_header_says_when_the_limits_can_engage(tmp_path):
    cfg = Config().with_(signals={"u_min": -1.0, "u_max": 1.0})
    d = design_all(cfg)
    from ctrlgen.codegen.render import render

    plan = make_plan(realize_controller(d, "zoh_lqg"), 32)
    assert not plan.linear_guarantee
    h = render(plan).files["zoh_lqg32.h"]
    assert "the output clamp can engage" in h and "no longer hold" in h
    assert "the output limits never engage" in (ROOT / "generated" / "int32" / "zoh_lqg32.h").read_text()


@pytest.mark.slow
def test_pfoh_anti_windup_state_does_not_saturate_at_the_limits(tmp_path):
    """Tight, asymmetric limits that engage often: u_fb is sized for the limited regime
    (|u_fb| <= |u| + |u_ff| + |xihat|), nothing saturates and the C stays with the float design."""
    d = design_all(Config().with_(signals={"u_min": -0.3, "u_max": 2.0}))
    for word in (32, 16):
        plan = make_plan(realize_controller(d, "pfoh_lqg"), word)
        assert not plan.linear_guarantee and "ufb_next" in plan.limited_regime
        s = d.config.signals
        sc = random_scenario(7, 60.0, d.h, s.r_max, s.d_max, s.n_max)
        r = sil_check(build(plan), sc).to_json()
        assert r["limit_clamps"] > 0 and r["saturations"] == 0 and r["max_abs_diff_bittrue"] == 0
        assert r["max_abs_err_u_ideal"] <= r["bound_u_ideal"]


@pytest.mark.slow
def test_sil_says_when_a_scenario_exceeds_the_declared_signals(capsys):
    assert main(["sil", "--controller", "pi", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["pi"]["declared_signals"] is True
    cfg = ROOT / "tests" / "data_r_half.toml"
    try:
        cfg.write_text("[signals]\nr_max = 0.5\n")
        main(["sil", "--config", str(cfg), "--controller", "zoh_lqg", "--word", "16"])
        out = capsys.readouterr().out
        assert "exceeds the declared [signals]" in out
    finally:
        cfg.unlink()
