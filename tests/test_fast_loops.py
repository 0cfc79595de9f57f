"""Fast loops: periods down to 10 us, l1 sums whose cost does not grow with the samples to
settle, loops sampled at 20 kHz through plan, generate and sil."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import control
import lti_examples as ex
import numpy as np
import pytest
import scipy.linalg

from ctrlgen import api
from ctrlgen.cli import main
from ctrlgen.config import config_from_dict as load_config_dict
from ctrlgen.design.discrete_pid import pid_coefficients
from ctrlgen.errors import ConfigError, PlanError
from ctrlgen.fixed import l1, l1_fast
from ctrlgen.fixed.l1 import l1_gains
from ctrlgen.fixed.linear import loop_model
from ctrlgen.kinds import closed_loop_poles
from ctrlgen.realization.program import FloatProgram


def _slow_modes() -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float, float]:
    """A real mode 1 - 1e-5 and a complex pair of radius 1 - 2e-5 turning 1e-3 rad a sample
    (a loop of 0.5 and 1 rad/s sampled at 50 kHz): millions of samples to decay."""
    lam, r, th = 1.0 - 1e-5, 1.0 - 2e-5, 1e-3
    A = np.zeros((3, 3))
    A[0, 0] = lam
    A[1:, 1:] = r * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    return A, np.array([[1.0], [0.5], [-2.0]]), np.array([[1.0, 1.0, 0.0], [0.0, 0.3, 1.0]]), lam, r, th


def _exact_l1(A, B, C, lam, r, th, steps: int) -> np.ndarray:
    """sum_m |h_m| from the modes' closed forms h_m = c0 b0 lam^m + Re(alpha (r e^{i th})^m),
    m >= 1 (h_0 = D = 0), vectorized over the samples."""
    m = np.arange(steps, dtype=float)  # h_{m+1} = C A^m B
    out = np.zeros((C.shape[0], 1))
    for i in range(C.shape[0]):
        alpha = (C[i, 1] - 1j * C[i, 2]) * (B[1, 0] + 1j * B[2, 0])
        h = C[i, 0] * B[0, 0] * lam**m + np.real(alpha * (r * np.exp(1j * th)) ** m)
        out[i, 0] = np.abs(h).sum()
    return out


def test_l1_of_a_slow_response_in_doubling_blocks():
    A, B, C, lam, r, th = _slow_modes()
    exact = _exact_l1(A, B, C, lam, r, th, 4_000_000)
    got = l1_gains(A, B, C, np.zeros((2, 1)))
    # an upper bound, within 1e-7 of the sum (the real mode alone: 1 / (1 - lam) = 1e5)
    assert np.all(got >= exact)
    assert np.all(got <= exact * (1.0 + 1e-7))
    assert exact[0, 0] > 1e5  # it takes far more than the DENSE_STEPS summed one by one
    assert l1_fast.DENSE_STEPS < 1e5


EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
LOOPS = {"buck_voltage_pid.toml": "buck_pid", "motor_current_pi.toml": "motor_pi"}


def test_periods_from_10_us_and_not_below():
    raw = tomllib.loads((EXAMPLES / "buck_voltage_pid.toml").read_text())
    assert load_config_dict(raw).sampling.h == 5e-05
    raw["sampling"]["h"] = 1e-5
    assert load_config_dict(raw).sampling.h == 1e-5
    raw["sampling"]["h"] = 9e-6
    with pytest.raises(ConfigError, match=r"^config: sampling\.h = 9e-06: must be in \[1e-05, 10\]$"):
        load_config_dict(raw)
    raw["sampling"]["h"] = 5e-5
    raw["controller"][0]["h"] = 5e-6
    with pytest.raises(ConfigError, match=r"^config: controller\.buck_pid\.h = 5e-06: must be in \[1e-05, 10\]$"):
        load_config_dict(raw)


def _window_steps(example: str) -> int:
    """The loop scenario's window in periods, from python-control's closed loop of the ZOH-sampled
    plant and the PID's difference equations (u = -(K + bi / (z - 1) + bd (z - 1) / (z - ad)) y)."""
    raw = tomllib.loads((EXAMPLES / example).read_text())
    g, pl, h = raw["controller"][0], raw["plant"], raw["sampling"]["h"]
    Td, N = g.get("Td", 0.0), g.get("N", math.inf)
    c = pid_coefficients(g["Kc"], g["Ti"], Td, N, g["beta"], 0.0, h, math.sqrt(g["Ti"] * Td) or g["Ti"])
    z = control.tf([1.0, 0.0], [1.0], h)
    fb = c.K + c.bi / (z - 1) + (c.bd * (z - 1) / (z - c.ad) if Td else 0.0)
    plant = control.ss(pl["A"], pl["B"], pl["C"], 0.0)
    poles = control.feedback(control.c2d(plant, h, "zoh"), control.ss(fb), sign=-1).poles()
    slowest = max(abs(poles))
    assert slowest < 1.0
    return min(20_000, max(200, math.ceil(math.log(1e4) / -math.log(slowest))))


@pytest.mark.parametrize("example", sorted(LOOPS))
def test_a_20_khz_loop_plans_in_its_own_time_scale(example, capsys):
    name = LOOPS[example]
    for word in (16, 32):
        capsys.readouterr()
        assert main(["plan", "--config", str(EXAMPLES / example), "--word", str(word), "--json"]) == 0
        p = json.loads(capsys.readouterr().out)[name]
        assert p["h"] == 5e-05
        loop = p["evidence"][0]
        assert loop["scenario"] == "loop"
        assert loop["steps"] == 3 * _window_steps(example) + 1
        for run in p["evidence"]:
            assert 0.0 < run["fixed_vs_quantized"]["u"] <= p["error_bound_u"]
            assert 0.0 < run["fixed_vs_quantized"]["y1"] <= p["error_bound_y1"]
            assert not any(run["saturations"].values())


@pytest.mark.slow
@pytest.mark.parametrize("example", sorted(LOOPS))
def test_a_20_khz_loop_through_generate_and_sil(example, tmp_path, capsys):
    cfg, name, out = str(EXAMPLES / example), LOOPS[example], tmp_path / "gen"
    assert main(["generate", "--config", cfg, "--out", str(out)]) == 0
    for word in (16, 32):
        capsys.readouterr()
        status = main(["sil", "--config", cfg, "--word", str(word), "--from", str(out), "--json"])
        captured = capsys.readouterr()
        assert status == 0, captured.err
        res = json.loads(captured.out)[name]
        assert res["scenario"] == "loop"
        assert res["steps"] == 3 * _window_steps(example) + 1
        assert res["max_abs_diff_bittrue"] == 0
        assert res["within_bounds"] is True and res["declared_signals"] is True
        assert res["saturations"] == 0
        assert 0.0 < res["max_abs_err_u"] <= res["error_bound_u"]
        assert 0.0 < res["max_abs_err_y1"] <= res["error_bound_y1"]


def _scaled_lqg(scale: float):
    """Two lags in series (1 s and 20 s) with an LQ + Kalman predictor + integral designed in
    python-control, then both realized with the second state in units ``scale`` times smaller
    (x = T x', T = diag(1, scale); the controller's estimate and integral likewise): the same
    loop (spectral radius 0.99864) in a basis whose states differ by ``scale``."""
    A = np.array([[-1.0, 0.0], [0.05, -0.05]])
    plant = control.ss(A, [[1.0], [0.0]], [[0.0, 1.0]], 0.0)
    k = ex.observer_lq(plant, 0.01, tracked=0, q_int=1.0, r_u=1.0, w_proc=1.0)
    T, Tk = np.diag([1.0, scale]), np.diag([1.0, scale, 1.0])
    plant = control.similarity_transform(plant, np.linalg.inv(T))
    k = control.similarity_transform(k, np.linalg.inv(Tk))
    return api.design(api.config_from(plant, {"slow": k}, h=0.01, signals=dict(ex.SIGNALS, u_min=-10.0, u_max=10.0)))


def test_a_badly_scaled_lqg_plans_in_a_balanced_basis(monkeypatch):
    well, bad = _scaled_lqg(1.0), _scaled_lqg(1e4)
    assert max(abs(closed_loop_poles(bad, "slow"))) == pytest.approx(max(abs(closed_loop_poles(well, "slow"))), abs=1e-9)
    p_well, p_bad = api.plan(well, "slow", 32), api.plan(bad, "slow", 32)
    # the same loop: its bounds within 10 % of the well-scaled realization's
    assert p_bad.error_bound.u == pytest.approx(p_well.error_bound.u, rel=0.1)
    assert p_bad.error_bound.y[0] == pytest.approx(p_well.error_bound.y[0], rel=0.1)
    # each of the two ways to a contraction bound alone gives the same bounds: the balanced
    # basis, and the contraction rate proven at 128 bits in the loop's own basis
    with monkeypatch.context() as m:
        m.setattr(l1, "_verified_rho", lambda A, P, est: 1.0)
        assert api.plan(bad, "slow", 32).error_bound.u == pytest.approx(p_bad.error_bound.u, rel=1e-6)
    with monkeypatch.context() as m:
        m.setattr(l1, "balanced", lambda A, B, C: None)
        assert api.plan(bad, "slow", 32).error_bound.u == pytest.approx(p_bad.error_bound.u, rel=1e-6)
        # with neither, the double-precision allowance fails on the conditioning, and says so
        m.setattr(l1, "_verified_rho", lambda A, P, est: 1.0)
        with pytest.raises(PlanError, match=r"condition number [0-9.e+]+ of its Lyapunov matrix.*better-conditioned state basis"):
            api.plan(bad, "slow", 32)


def test_balancing_keeps_the_l1_gains():
    """Where both bases give a bound, they agree to the rounding allowance: the balancing's
    powers of 2 change no impulse response."""
    d = _scaled_lqg(30.0)
    p = api.plan(d, "slow", 32)
    m = loop_model(p.program, d.plant)
    Ab, Bb, Cb = l1.balanced(m.A, m.B, m.C)
    assert not np.array_equal(Ab, m.A)
    assert np.array_equal(l1.impulse_response(Ab, Bb, Cb, m.D, 50), l1.impulse_response(m.A, m.B, m.C, m.D, 50))
    np.testing.assert_allclose(l1.l1_gains(Ab, Bb, Cb, m.D), l1.l1_gains(m.A, m.B, m.C, m.D), rtol=2e-7, atol=1e-12)


@pytest.mark.parametrize("h", [1e-4, 1e-5])
def test_thesis_lq_at_short_periods_tends_to_the_continuous_lq(h, tmp_path, capsys):
    """The Riccati iteration at 0.1 ms and 10 us (the closed loop's |z| within 7e-5 and 7e-6 of 1):
    the sampled LQ's poles, as s = ln(z) / h, are the continuous LQ's (scipy's CARE with the same
    Q1c = I, Q2c = 1) to O(h^2)."""
    cfg = tmp_path / "h.toml"
    cfg.write_text(f"[sampling]\nh = {h!r}\n")
    assert main(["design", "--config", str(cfg), "--json"]) == 0
    j = json.loads(capsys.readouterr().out)
    A, B = np.array(j["plant"]["A"]), np.array(j["plant"]["B"])
    S = scipy.linalg.solve_continuous_are(A, B, np.eye(4), np.eye(1))
    ref = np.sort_complex(np.linalg.eigvals(A - B @ B.T @ S))
    ours = np.sort_complex(np.array([complex(a, b) for a, b in j["zoh_lqg"]["controller_poles"]]))
    assert np.max(np.abs(ours - ref)) < 0.1 * h**2 * np.max(np.abs(ref))  # 0.044 h^2, 0.058 h^2


def _companion_pi():
    """The 20 kHz current loop's plant (R 0.5 ohm, L 1 mH) at 50 kHz with a PI (Kc 0.628, Ti 2 ms)
    behind a third-order 1 kHz low-pass, by Tustin, in the controllable canonical (companion)
    form: its A's last row holds the characteristic polynomial's coefficients (-3.645, 4.978,
    -3.018, 0.686), whose roots (1 and three at 0.882) move far more than their rounding."""
    h, s = 2e-5, control.tf("s")
    k = control.c2d(0.628 * (1 + 1 / (2e-3 * s)) / (1 + s / (2 * np.pi * 1e3)) ** 3, h, "tustin")
    num, den = (np.squeeze(v) for v in control.tfdata(k))
    num, den = num / den[0], den / den[0]
    n = len(den) - 1
    A = np.zeros((n, n))
    A[0], A[1:, :-1] = -den[1:], np.eye(n - 1)
    B = np.eye(n, 1)
    C = (num[1:] - num[0] * den[1:]).reshape(1, n)
    plant = control.ss([[-500.0]], [[1000.0]], [[1.0]], 0.0)
    signals = {"r_max": 1.0, "d_max": 1.0, "n_max": 0.01, "u_min": -24.0, "u_max": 24.0}
    return api.design(api.config_from(plant, {"cc": control.ss(A, B, C, num[0], h)}, h=h, signals=signals))


def test_a_companion_form_controller_is_planned_in_its_schur_basis():
    from ctrlgen.fixed.plan import make_plan, plan_realizations
    from ctrlgen.pipeline import realize_controller

    d = _companion_pi()
    given = realize_controller(d, "cc")
    with pytest.raises(PlanError, match=r"the quantized closed loop is unstable"):
        plan_realizations(given, 16)
    g32 = plan_realizations(given, 32)
    p16, p32 = make_plan(given, 16), make_plan(given, 32)
    assert "the plan failed: plan cc (16-bit, direct): the quantized closed loop is unstable" in p16.notes[-1]
    assert "state basis: the real Schur form of A" in p32.notes[-1]
    g, b16, b32 = (p.error_bound["y1"] + p.coefficient_error_bound["y1"] for p in (g32, p16, p32))
    assert g > 1e-4 and b32 < 1e-6  # 1.2e-4 in the companion form, 3.6e-7 in Schur's
    assert b16 < 0.05  # 0.0235
    # the same controller: the programs in float64 give the same u for the same inputs
    rng = np.random.default_rng(1)
    ours, theirs = FloatProgram(p32.program), FloatProgram(given.programs["direct"])
    u = np.array([[ours.step(r, y), theirs.step(r, y)] for r, y in rng.uniform(-1, 1, (500, 2))])
    assert np.max(np.abs(u[:, 0] - u[:, 1])) < 1e-9 * np.max(np.abs(u))


@pytest.mark.slow
def test_the_schur_basis_plan_runs_bit_exactly_within_its_bounds():
    import ctrlgen.sil.api

    d = _companion_pi()
    for word in (16, 32):
        res = ctrlgen.sil.api.sil(d, api.plan(d, "cc", word))
        assert res.max_abs_diff_bittrue == 0 and res.within_bounds
        assert res.to_json()["scenario"] == "loop" and res.to_json()["saturations"] == 0


def test_the_two_mass_plant_keeps_the_thesis_scenario_down_to_1_ms():
    from types import SimpleNamespace

    from ctrlgen.sil.scenario import THESIS, evidence_steps, thesis_scale

    def plan(h: float, thesis: bool = True):
        return SimpleNamespace(program=SimpleNamespace(h=h), spec=SimpleNamespace(plant=SimpleNamespace(thesis=thesis)))

    assert thesis_scale(plan(0.0274)) and thesis_scale(plan(1e-3))  # 2191 and 60,001 periods
    assert not thesis_scale(plan(9.9e-4)) and not thesis_scale(plan(0.0274, thesis=False))
    assert evidence_steps(plan(1e-3), 1500) == 1500
    assert THESIS.t_end == 60.0


def _modal_pi():
    """A PI (Kc 0.628, Ti 2 ms) behind a 1 kHz low-pass on the 20 kHz current loop's plant,
    sampled (ZOH) at 50 kHz in its modal form: A = diag(1, 0.8819), both entries near 1."""
    import scipy.linalg

    h, s = 2e-5, control.tf("s")
    k = control.c2d(control.ss(0.628 * (1 + 1 / (2e-3 * s)) / (1 + s / (2 * np.pi * 1e3))), h, "zoh")
    T, Q = scipy.linalg.schur(np.asarray(k.A), output="real")
    clean = lambda M: np.where(abs(M) < 1e-11 * abs(M).max(), 0.0, M)  # noqa: E731 (Schur's round-off)
    kk = control.ss(clean(T), clean(Q.T @ np.asarray(k.B)), clean(np.asarray(k.C) @ Q), np.asarray(k.D), h)
    plant = control.ss([[-500.0]], [[1000.0]], [[1.0]], 0.0)
    signals = {"r_max": 1.0, "d_max": 1.0, "n_max": 0.01, "u_min": -24.0, "u_max": 24.0}
    return api.design(api.config_from(plant, {"cc": kk}, h=h, signals=signals))


def test_the_delta_form_is_a_ranked_candidate_and_wins_where_a_is_near_one():
    from ctrlgen.fixed.plan import make_plan, plan_realizations
    from ctrlgen.pipeline import realize_controller

    r = realize_controller(_modal_pi(), "cc")
    assert r.realizations == ("direct", "delta")
    dx = [a for a in r.programs["delta"].assigns if a.target == "dx_0"][0]
    assert all(abs(t.coef) < 1e-12 for t in dx.terms if t.var == "x_0")  # the integrator: A[0][0] - 1 = 0
    direct, delta = (plan_realizations(r, 16, realization=n) for n in ("direct", "delta"))
    cb = lambda p: p.coefficient_error_bound["y1"]  # noqa: E731
    assert cb(delta) < cb(direct) / 50  # 6.0e-5 against 5.7e-3: A - I keeps the bits A loses
    p16, p32 = make_plan(r, 16), make_plan(r, 32)
    assert p16.realization == "delta" and {c["realization"] for c in p16.candidates} == {"direct", "delta"}
    # at 32 bits both meet max_error_y = 1e-6, and the direct form is the cheaper
    assert p32.realization == "direct" and p32.selection.rule == "cheapest"


@pytest.mark.slow
def test_the_delta_form_runs_bit_exactly_within_its_bounds():
    import ctrlgen.sil.api

    d = _modal_pi()
    p = api.plan(d, "cc", 16)
    assert p.realization == "delta"
    res = ctrlgen.sil.api.sil(d, p)
    assert res.max_abs_diff_bittrue == 0 and res.within_bounds and res.to_json()["saturations"] == 0
