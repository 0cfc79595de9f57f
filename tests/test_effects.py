"""Plant effects of the SIL plant: each shown acting, against an independent computation."""

import numpy as np
import pytest

from ctrlgen.design.sampling import pfoh
from ctrlgen.errors import ConfigError
from ctrlgen.fixed.l1 import impulse_response
from ctrlgen.fixed.linear import loop_model
from ctrlgen.pipeline import realize
from ctrlgen.realization.program import FloatProgram
from ctrlgen.sil.effects import CStep, PlantEffects, effects_from_dict, run_effects
from ctrlgen.sil.loop import run_loop
from ctrlgen.sil.scenario import THESIS, Scenario
from ctrlgen.sil.simulate import float_controller, loop_spec


def _run(d, name, sc, effects, controller=None, substeps=8):
    sp = loop_spec(d, name)
    ctl = controller if controller is not None else float_controller(d, name)
    return run_effects(
        effects.plant(d.config.plant), ctl, sc, sp.h, effects, measure_both=sp.measure_all, hold=sp.hold, substeps=substeps
    )


@pytest.mark.parametrize("name", ["pid", "pfoh_lqg"])
def test_no_effect_is_the_exact_loop_bit_for_bit(nominal, name):
    sp = loop_spec(nominal, name)
    a = run_loop(nominal.plant, float_controller(nominal, name), THESIS, sp.h, measure_both=sp.measure_all, hold=sp.hold)
    b, rail = _run(nominal, name, THESIS, PlantEffects())
    assert np.array_equal(a.y_fine, b.y_fine) and np.array_equal(a.u_fine, b.u_fine) and not rail.contacts


def test_bumper_stops_the_mass_at_its_limit_at_the_contact_time(nominal):
    """PI overshoots to y2 = 1.45; a bumper at 1.2 stops mass 2 there. Up to the contact the
    run is the free run; the contact time is where the free trajectory reaches 1.2."""
    free, _ = _run(nominal, "pi", THESIS, PlantEffects())
    tr, rail = _run(nominal, "pi", THESIS, effects_from_dict({"bumpers": [[-5.0, 5.0], [-5.0, 1.2]]}))
    assert free.y_fine[:, 1].max() > 1.4
    assert tr.y_fine[:, 1].max() == pytest.approx(1.2, abs=1e-12)
    tc, mass, limit = rail.contacts[0]
    assert (mass, limit) == (1, 1.2)
    before = tr.t_fine < tc
    assert np.array_equal(tr.y_fine[before], free.y_fine[before])
    # independent: propagate the free state from the last fine point before contact
    k = np.flatnonzero(free.t_fine < tc)[-1]
    h = loop_spec(nominal, "pi").h
    j = int(np.floor(free.t_fine[k] / h + 1e-9))
    xs = _states_at_samples(nominal, "pi", free)
    s = pfoh(nominal.plant.A, nominal.plant.B, tc - j * h)
    x = s.Phi @ xs[j] + s.Gamma[:, 0] * (free.u[j] + THESIS.d(j * h))
    assert x[2] == pytest.approx(1.2, abs=1e-9)
    # resting on the bumper until the release: position at the limit at every fine point
    tr_ = rail.releases[0][0]
    rest = (tr.t_fine > tc) & (tr.t_fine < tr_)
    assert rest.any() and np.all(tr.y_fine[rest, 1] == 1.2)


def _states_at_samples(d, name, trace):
    """Plant states at the samples of a free ZOH run (recomputed from its u)."""
    h = loop_spec(d, name).h
    s = pfoh(d.plant.A, d.plant.B, h)
    x = np.zeros(4)
    xs = []
    for k in range(len(trace.t)):
        xs.append(x)
        # the load step at 20 s falls inside a period: integrate that one in two pieces
        t0 = k * h
        if t0 < 20.0 < t0 + h:
            a = pfoh(d.plant.A, d.plant.B, 20.0 - t0)
            b = pfoh(d.plant.A, d.plant.B, t0 + h - 20.0)
            x = b.Phi @ (a.Phi @ x + a.Gamma[:, 0] * trace.u[k]) + b.Gamma[:, 0] * (trace.u[k] - 0.1)
        else:
            x = s.Phi @ x + s.Gamma[:, 0] * (trace.u[k] + THESIS.d(t0))
    return np.array(xs)


QUIET = Scenario(t_end=120.0, r_steps=((0.0, 1.0),), d_steps=(), noise_amp=0.0)


def test_encoder_quantization_limit_cycle_as_predicted(nominal):
    """PI with a 1 mm encoder. With r on a count the integral action finds an equilibrium: no
    limit cycle. With r between counts no equilibrium exists (the integrator needs
    r = Q(y2)): the measurement toggles between the two counts around r, one count of
    limit cycle, with the duty cycle that makes its mean r."""
    enc = effects_from_dict({"counts_per_m": 1000.0})
    on, _ = _run(nominal, "pi", QUIET, enc, substeps=1)
    tail = on.t >= 80.0
    assert np.ptp(on.u[tail]) == 0.0 and set(np.round(on.y_meas[tail, 1] * 1000)) == {1000.0}
    r = 1.0003
    off, _ = _run(nominal, "pi", Scenario(t_end=120.0, r_steps=((0.0, r),), d_steps=(), noise_amp=0.0), enc, substeps=1)
    meas = off.y_meas[tail, 1]
    assert set(np.round(meas * 1000)) == {1000.0, 1001.0}
    assert np.ptp(off.u[tail]) > 0.0 and np.ptp(off.y[tail, 1]) < 1e-3
    assert meas.mean() == pytest.approx(r, abs=2e-5)


def test_delay_matches_the_textbook_sampled_model(nominal):
    """A computation delay tau: x_{k+1} = Phi x_k + Gamma(h - tau) u_k + Phi(h - tau) Gamma(tau) u_{k-1}
    (Astrom & Wittenmark 2.3), with the same controller, agrees at the samples."""
    tau_f = 0.4
    sc = Scenario(t_end=20.0, r_steps=((0.0, 1.0),), d_steps=(), noise_amp=0.0)
    tr, _ = _run(nominal, "pid", sc, effects_from_dict({"delay": tau_f}))
    h = loop_spec(nominal, "pid").h
    tau = tau_f * h
    A, B = nominal.plant.A, nominal.plant.B
    full, g0, g1 = pfoh(A, B, h), pfoh(A, B, h - tau), pfoh(A, B, tau)
    G0, G1 = g0.Gamma[:, 0], g0.Phi @ g1.Gamma[:, 0]
    ctl = float_controller(nominal, "pid")
    x, u_prev = np.zeros(4), 0.0
    for k in range(len(tr.t)):
        y2 = x[2]
        assert tr.y[k, 1] == pytest.approx(y2, abs=1e-12)
        u = ctl.step(1.0, y2)
        x = full.Phi @ x + G0 * u + G1 * u_prev
        u_prev = u
    # and the delay costs damping: more overshoot than without it
    free, _ = _run(nominal, "pid", sc, PlantEffects())
    assert tr.y_fine[:, 1].max() > free.y_fine[:, 1].max() + 0.01


def test_dropout_holds_the_last_value_and_spikes_add_the_impulse_response(nominal):
    sc = Scenario(t_end=15.0, r_steps=((0.0, 0.2),), d_steps=(), noise_amp=0.0)
    drop, _ = _run(
        nominal, "zoh_lqg", sc, effects_from_dict({"faults": [{"sensor": "y2", "kind": "dropout", "t": 2.0, "t_stop": 2.5}]})
    )
    k0 = int(np.ceil(2.0 / drop.t[1] - 1e-9))
    win = (drop.t >= 2.0 - 1e-12) & (drop.t < 2.5 - 1e-12)
    assert np.all(drop.y_meas[win, 1] == drop.y_meas[k0 - 1, 1])
    assert np.all(drop.y_meas[win, 0] == drop.y[win, 0]) and np.ptp(drop.y[win, 1]) > 1e-3
    # spike: with the limits inactive the loop is linear, so a spike of a on y2 at sample j
    # adds a h_m to y2 at sample j + m (h: the impulse response of the closed-loop model)
    p = realize(nominal, "zoh_lqg")
    j, amp = 100, 0.01
    base, _ = _run(nominal, "zoh_lqg", sc, PlantEffects(), FloatProgram(p), substeps=1)
    h = loop_spec(nominal, "zoh_lqg").h
    spike = effects_from_dict({"faults": [{"sensor": "y2", "kind": "spike", "times": [j * h], "amplitude": amp}]})
    hit, _ = _run(nominal, "zoh_lqg", sc, spike, FloatProgram(p), substeps=1)
    m = loop_model(p, nominal.plant)
    ir = impulse_response(m.A, m.B, m.C, m.D, 200)[:, m.out("plant_y2"), m.inp("n_y2")]
    assert hit.y_meas[j, 1] - base.y_meas[j, 1] == pytest.approx(amp, abs=1e-15)
    assert np.allclose(hit.y[j : j + 200, 1] - base.y[j : j + 200, 1], amp * ir, atol=1e-13, rtol=0)
    assert np.abs(ir).max() > 1e-3


@pytest.mark.slow
def test_stuck_sensor_drives_the_state_feedback_off_as_the_float_controller_does(nominal, built):
    """y1 stuck for 2 s: the estimator takes mass 1 for still, and the loop (unstable while the
    sensor is stuck) runs off by thousands of times its nominal deviation; the generated C does
    what the float controller does, and both recover when the sensor does."""
    sc = Scenario(t_end=30.0, r_steps=((0.0, 0.5),), d_steps=(), noise_amp=0.0)
    stuck = effects_from_dict({"faults": [{"sensor": "y1", "kind": "stuck", "t": 10.0, "t_stop": 12.0}]})
    for name in ("zoh_lqg", "pfoh_lqg"):
        c = CStep(built[(name, 32)])
        tc, _ = _run(nominal, name, sc, stuck, c, substeps=1)
        tf, _ = _run(nominal, name, sc, stuck, substeps=1)
        tn, _ = _run(nominal, name, sc, PlantEffects(), substeps=1)
        after = tf.t > 10.0
        excursion = np.abs(tf.y[after, 1] - 0.5).max()
        assert excursion > 1000 * np.abs(tn.y[after, 1] - 0.5).max()
        assert np.all(tf.y_meas[(tf.t >= 10.0) & (tf.t < 12.0 - 1e-9), 0] == tf.y_meas[int(round(10.0 / tf.t[1])), 0])
        assert np.abs(tc.y[:, 1] - tf.y[:, 1]).max() < 1e-3 * excursion
        assert abs(tc.y[-1, 1] - 0.5) < 1e-5 and c.bittrue_diff() == 0


def test_mismatch_growth_rate_is_the_perturbed_loops_spectral_radius(nominal):
    """The controller designed on the nominal plant, the SIL plant's spring 20 % softer: the ZOH
    state feedback's loop is unstable, and the simulated error grows per sample by the largest
    eigenvalue modulus of the perturbed closed loop; a 10 % softer spring stays stable."""
    p = realize(nominal, "zoh_lqg")
    sc = Scenario(t_end=40.0, r_steps=((0.0, 1e-6),), d_steps=(), noise_amp=0.0)
    for rel, unstable in ((-0.2, True), (-0.1, False)):
        e = effects_from_dict({"mismatch": {"k": rel}})
        rho = max(abs(np.linalg.eigvals(loop_model(p, e.plant(nominal.config.plant)).A)))
        assert (rho > 1.0) == unstable
        tr, _ = _run(nominal, "zoh_lqg", sc, e, FloatProgram(p), substeps=1)
        err = np.abs(tr.y[:, 1] - 1e-6)
        if unstable:
            assert np.abs(tr.u).max() < 10.0  # limits never engaged: the loop stayed linear
            k1, k2 = int(20 / tr.t[1]), len(tr.t) - 1
            e1, e2 = err[k1 - 60 : k1].max(), err[k2 - 60 : k2].max()  # envelopes over ~2 oscillations
            assert np.log(e2 / e1) / (k2 - k1) == pytest.approx(np.log(rho), rel=0.05)
        else:
            assert err[-100:].max() < 1e-8


def test_effects_validation_names_the_field():
    for raw, field in [
        ({"mismatch": {"q": 0.1}}, "effects.mismatch.q"),
        ({"mismatch": {"k": -2.0}}, "effects.mismatch.k"),
        ({"bumpers": [[0.1, 1.0], [-1, 1]]}, "effects.bumpers[0]"),
        ({"counts_per_m": 0.0}, "effects.counts_per_m"),
        ({"delay": 1.0}, "effects.delay"),
        ({"faults": [{"sensor": "y3", "kind": "stuck"}]}, "effects.faults[0].sensor"),
        ({"faults": [{"sensor": "y1", "kind": "spike"}]}, "effects.faults[0].times"),
        ({"wind": 1}, "effects.wind"),
    ]:
        with pytest.raises(ConfigError, match=field.replace("[", r"\[").replace("]", r"\]")):
            effects_from_dict(raw)
