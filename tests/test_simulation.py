import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ctrlgen.config import Config
from ctrlgen.pipeline import design_all
from ctrlgen.sil.loop import run_loop
from ctrlgen.sil.lti import Propagator
from ctrlgen.sil.metrics import scenario_metrics
from ctrlgen.sil.scenario import THESIS, Scenario
from ctrlgen.sil.simulate import simulate_all, simulate_float


def test_propagator_is_exact_for_a_ramp(nominal):
    p = nominal.plant
    prop = Propagator(p.A, p.B)
    x0 = np.array([0.1, -0.2, 0.3, 0.05])
    tau, u0, u1 = 0.0123, 0.7, -0.4

    def f(t, x):
        return p.A @ x + p.B[:, 0] * (u0 + (u1 - u0) * t / tau)

    ref = solve_ivp(f, (0, tau), x0, rtol=1e-12, atol=1e-14, method="DOP853").y[:, -1]
    assert np.allclose(prop.step(x0, tau, np.array([u0]), np.array([u1])), ref, atol=1e-12)


def test_input_pieces_of_each_hold_with_a_delay_and_an_event():
    """The affine pieces of one period: the previous hold until the delay, then this one; the
    ramp's ends, the staircase's midpoint slots, an event and the grid as cuts."""
    from ctrlgen.sil.loop import input_pieces

    h, tau, outs = 0.04, 0.01, (1.0, 2.0, 4.0)
    zoh = input_pieces("zoh", h, tau, outs, [0.02, 0.03], 4)
    assert zoh == [(0.0, 0.01, 2.0, 2.0), (0.01, 0.02, 4.0, 4.0), (0.02, 0.03, 4.0, 4.0), (0.03, 0.04, 4.0, 4.0)]
    foh = input_pieces("foh", h, tau, outs, [0.02], 4)
    # before the delay the ramp from 1 to 2 ends (s = 0.03 .. 0.04 of it); then 2 to 4 starts,
    # at 3.5 at the period's end (s = 0.03)
    assert [(a, b) for a, b, _, _ in foh] == [(0.0, 0.01), (0.01, 0.02), (0.02, 0.04)]
    assert [u for _, _, ua, ub in foh for u in (ua, ub)] == pytest.approx([1.75, 2.0, 2.0, 2.5, 2.5, 3.5])
    stairs = input_pieces("staircase", h, 0.0, outs, [], 4)
    assert [x for a, b, _, _ in stairs for x in (a, b)] == pytest.approx([0.0, 0.01, 0.01, 0.02, 0.02, 0.03, 0.03, 0.04])
    assert [ua for _, _, ua, _ in stairs] == [2.25, 2.75, 3.25, 3.75]  # 2 + (j + 1/2) (4 - 2) / 4
    assert all(ua == ub for _, _, ua, ub in stairs)


def test_loop_layouts_periods_with_and_without_events_alike(nominal):
    """A load step inside one period cuts only that period: the other periods' pieces, made
    once, give the same intersample grid as a period laid out on its own."""
    p, h = nominal.plant, nominal.h
    sc = Scenario(t_end=6 * h, r_steps=(), d_steps=((2.5 * h, -0.1),), noise_amp=0.0)
    u = np.linspace(0.3, -0.2, 7)
    tr = run_loop(p, Replay(u), sc, h, measure_both=True, hold="zoh", substeps=4)
    assert np.allclose(np.diff(tr.t_fine), h / 4, rtol=1e-9)  # (the event's cut adds no grid point)
    assert len(tr.t_fine) == 6 * 4 + 1
    assert list(tr.u_fine[:-1]) == [v for v in u[:-1] for _ in range(4)]


class Replay:
    """Open-loop controller returning a fixed sequence (to compare the loop with an ODE solver)."""

    def __init__(self, u):
        self.u, self.k = u, 0

    def step(self, r, y):
        self.k += 1
        return self.u[self.k - 1]


def test_loop_handles_a_disturbance_step_inside_an_interval(nominal):
    """ZOH input plus a load step at t = 0.05 (not a sample instant), against an ODE solver."""
    p, h = nominal.plant, nominal.h
    sc = Scenario(t_end=10 * h, r_steps=(), d_steps=((0.05, -0.1),), noise_amp=0.0)
    u = np.linspace(0.3, -0.2, 11)
    tr = run_loop(p, Replay(u), sc, h, measure_both=True, hold="zoh", substeps=4)

    def f(t, x):
        k = min(int(t / h + 1e-12), 10)
        return p.A @ x + p.B[:, 0] * (u[k] + (-0.1 if t >= 0.05 else 0.0))

    sol = solve_ivp(f, (0, 10 * h), np.zeros(4), t_eval=tr.t, rtol=1e-12, atol=1e-14, method="DOP853", max_step=h / 50)
    assert np.allclose(tr.y, (p.C @ sol.y).T, atol=1e-9)


@pytest.mark.slow
def test_foh_and_staircase_holds_converge(nominal):
    """The PFOH controller through a DAC staircase approaches the ideal ramp as M grows."""
    d = nominal
    from ctrlgen.sil.simulate import float_controller

    ideal = simulate_float(d, "pfoh_lqg", THESIS)
    errs = []
    for m in (1, 4, 16):
        tr = run_loop(d.plant, float_controller(d, "pfoh_lqg"), THESIS, d.h, measure_both=True, hold="staircase", dac_updates=m)
        errs.append(np.abs(tr.y[:, 1] - ideal.y[:, 1]).max())
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 0.3 * errs[1]


def test_thesis_qualitative_results(thesis_runs):
    m = {k: v[1] for k, v in thesis_runs.items()}
    pi, pid, zoh, pfoh = m["pi"], m["pid"], m["zoh_lqg"], m["pfoh_lqg"]
    # PI slow with large overshoot; PID faster with less overshoot and more noise on u
    assert pi["overshoot"] > 30.0
    assert pid["settling_time"] < 0.7 * pi["settling_time"]
    assert pid["overshoot"] < 0.5 * pi["overshoot"]
    assert pid["noise_u"] > 10.0 * pi["noise_u"]
    # state feedback: almost no overshoot, far better load rejection, noisier u
    for sf in (zoh, pfoh):
        assert sf["overshoot"] < 0.5
        assert sf["load_peak"] < 0.3 * pid["load_peak"] and sf["load_peak"] < 0.05 * pi["load_peak"]
        assert sf["noise_u"] > pid["noise_u"]
    # PFOH slightly better than ZOH on load and on noise, and a smaller initial control step
    assert pfoh["load_peak"] < zoh["load_peak"]
    assert pfoh["noise_u"] < zoh["noise_u"] and pfoh["noise_y1"] < zoh["noise_y1"]
    assert pfoh["peak_u"] < zoh["peak_u"]
    # sampled PI and PID close to the continuous loops the thesis simulated
    assert abs(pi["overshoot"] - m["pi_continuous"]["overshoot"]) < 2.0
    assert abs(pid["overshoot"] - m["pid_continuous"]["overshoot"]) < 3.0


@pytest.mark.slow
def test_setpoint_weight_reduces_pi_overshoot():
    over = []
    for beta in (1.0, 0.5, 0.0):
        d = design_all(Config().with_(pi={"zeta": 0.3, "beta": beta}))
        over.append(scenario_metrics(simulate_float(d, "pi", THESIS), THESIS)["overshoot"])
    assert over[0] > over[1] > over[2]


@pytest.mark.slow
def test_pid_anti_windup_limits_overshoot():
    """With tight output limits, tracking anti-windup keeps the overshoot far below a wound-up PID."""
    tight = Config().with_(signals={"u_min": -0.3, "u_max": 0.3})
    d = design_all(tight)
    sat = scenario_metrics(simulate_float(d, "pid", THESIS), THESIS)
    wound = design_all(tight.with_(pid={"Tt": 1e6}))
    no_aw = scenario_metrics(simulate_float(wound, "pid", THESIS), THESIS)
    assert sat["peak_u"] == pytest.approx(0.3)
    assert sat["overshoot"] < 0.5 * no_aw["overshoot"]


def test_feedforward_model_mismatch_as_the_errata_says(nominal):
    """y2 - x3m reaches about 0.22 in closed loop (the model is unrealistic)."""
    d = nominal.zoh_lqg
    xm = np.zeros(4)
    tr = simulate_float(nominal, "zoh_lqg", THESIS)
    x3m = []
    for r in tr.r:
        x3m.append(xm[2])
        xm = d.ref.Phi_m @ xm + d.ref.Gamma_m[:, 0] * r
    gap = np.abs(tr.y[:, 1] - np.array(x3m))[tr.t < 20].max()
    assert gap == pytest.approx(0.22, abs=0.02)


@pytest.mark.slow
def test_other_plant_designs_and_simulates_without_code_changes(tmp_path):
    p = tmp_path / "other.toml"
    p.write_text("[plant]\nk = 320.0\nm1 = 1.6\nm2 = 1.1\nc1 = 1.5\nc2 = 0.9\n[sampling]\nh = 0.015\n[pid]\nKc = 0.3\n")
    from ctrlgen.config import load_config

    d = design_all(load_config(p))
    assert d.plant.omega_p > 20
    runs = simulate_all(d)
    for name, (tr, _m) in runs.items():
        assert abs(tr.y[(tr.t > 18) & (tr.t < 20), 1].mean() - 1.0) < 0.05, name
