import math

import control
import numpy as np
import pytest

from ctrlgen.config_sections import PIConfig, PIDConfig, PlantConfig
from ctrlgen.design.pi import design_pi
from ctrlgen.design.pid import cancelling_ti, characteristic, design_pid, max_stable_gain, pid_polynomials
from ctrlgen.design.plant import two_mass_plant
from ctrlgen.errors import DesignError

H = 0.0274


@pytest.fixture(scope="module")
def plant():
    return two_mass_plant(PlantConfig())


@pytest.mark.parametrize(
    "zeta, alpha, zc, kc, smax",
    [(0.3, 0.8028, -0.5018, 0.4157, 2.328), (0.5, 0.6423, -0.3211, 0.3326, 1.700), (0.7, 0.5352, -0.2230, 0.2771, 1.461)],
)
def test_table_3_1_and_3_2(plant, zeta, alpha, zc, kc, smax):
    d = design_pi(plant, PIConfig(zeta=zeta), H)
    assert d.alpha == pytest.approx(alpha, abs=5e-5)
    assert d.z_c == pytest.approx(zc, abs=5e-5)
    assert d.Kc == pytest.approx(kc, abs=5e-5)
    assert d.Smax == pytest.approx(smax, abs=5e-4)  # errata's three-digit values


@pytest.mark.filterwarnings("ignore::scipy.signal.BadCoefficients")
def test_pi_closed_loop_poles_printed_and_by_python_control(plant):
    d = design_pi(plant, PIConfig(), H)
    assert d.Ti == pytest.approx(3.1140, abs=5e-5)
    printed = [-0.6511 + 11.4119j, -0.3211 + 0.5598j, -0.6402]
    for p in printed:
        assert np.min(np.abs(d.closed_loop_poles - p)) < 1e-4
    G = control.ss(plant.A, plant.B, plant.C2, 0.0)
    C = control.tf([d.Kc * d.Ti, d.Kc], [d.Ti, 0.0])
    cl = control.feedback(C * G, 1)
    assert np.allclose(np.sort_complex(cl.poles()), np.sort_complex(d.closed_loop_poles), atol=1e-8)


def test_rounded_plant_parameters_would_miss_the_printed_kc(plant):
    """With the rounded 326 and 11.5 the PI gain would be 0.3323, not the printed 0.3326."""
    kc_rounded = plant.a**2 * 11.5**2 / (326.0 * 2.0)
    assert round(kc_rounded, 4) != 0.3326
    assert round(design_pi(plant, PIConfig(), H).Kc, 4) == 0.3326


@pytest.mark.parametrize("N", [math.inf, 10.0, 3.0])
def test_ti_cancels_the_plant_pole(plant, N):
    Td = 0.3 / plant.a
    Ti = cancelling_ti(plant.a, Td, N)
    num, _ = pid_polynomials(plant, 1.0, Td, Ti, N)
    assert abs(np.polyval(num, -plant.a)) < 1e-9 * np.abs(num).max()
    # -a is then a closed-loop pole for every Kc
    for Kc in (0.5, 2.0):
        assert np.min(np.abs(np.roots(characteristic(plant, Kc, Td, Ti, N)) + plant.a)) < 1e-8


@pytest.mark.parametrize("td, kmax", [(0.1, 5.962), (0.2, 3.195), (0.3, 2.177), (0.5, 1.329)])
def test_table_3_3(plant, td, kmax):
    Td = td / plant.a
    k = max_stable_gain(plant, Td, math.inf)
    assert k == pytest.approx(kmax, abs=5e-4)
    Ti = cancelling_ti(plant.a, Td, math.inf)
    assert np.roots(characteristic(plant, 0.999 * k, Td, Ti, math.inf)).real.max() < 0
    assert np.roots(characteristic(plant, 1.001 * k, Td, Ti, math.inf)).real.max() > 0


def test_nominal_td_is_0_2_over_a(plant):
    assert max_stable_gain(plant, 0.2, math.inf) == pytest.approx(2.52, abs=5e-3)  # Kc = 3 would be unstable
    d = design_pid(plant, PIDConfig(), H)
    assert d.Td == pytest.approx(0.2 / plant.a)
    assert d.Ti == pytest.approx(1 / (plant.a * 0.8))
    assert d.Kc_max == pytest.approx(3.195, abs=5e-4)
    design_pid(plant, PIDConfig(Kc=3.0), H)  # the Fig. 3.8 case is stable


def test_fig_3_13_sensitivity_peak(plant):
    d = design_pid(plant, PIDConfig(Kc=1.0, Td_a=0.5, N=10.0), H)
    assert d.Smax == pytest.approx(3.485, abs=5e-4)
    assert 20 * math.log10(d.Smax) == pytest.approx(10.84, abs=5e-3)
    assert d.w_Smax == pytest.approx(11.18, abs=5e-3)
    # independent: python-control's frequency response of S = 1/(1 + C G)
    Tf = d.Td / d.N
    C = d.Kc * control.tf([d.Ti * (Tf + d.Td), d.Ti + Tf, 1.0], [d.Ti * Tf, d.Ti, 0.0])
    G = control.tf(control.ss(plant.A, plant.B, plant.C2, 0.0))
    S = control.feedback(1, C * G)
    w = np.linspace(10.0, 12.5, 5001)
    mag = np.abs(S(1j * w))
    assert mag.max() == pytest.approx(d.Smax, rel=1e-5)


def test_unstable_or_impossible_pid_is_refused(plant):
    with pytest.raises(DesignError, match="pid.Kc"):
        design_pid(plant, PIDConfig(Kc=3.5), H)
    with pytest.raises(DesignError, match="pid.Td_a"):
        design_pid(plant, PIDConfig(Td_a=1.2), H)


def test_sampled_loop_poles_agree_with_the_realized_program(plant):
    """Two constructions of the sampled PID loop: the design's own state matrix and the
    closed loop built from the controller program (ctrlgen.fixed.linear)."""
    from ctrlgen.config import Config
    from ctrlgen.design.discrete_pid import sampled_loop
    from ctrlgen.design.reference import pid_coefficients_of
    from ctrlgen.fixed.linear import loop_model
    from ctrlgen.pipeline import design_all, realize

    for pid in ({}, {"N": 10.0}, {"Kc": 1.0, "Td_a": 0.5, "N": 10.0}):
        d = design_all(Config().with_(pid=pid))
        c = pid_coefficients_of(d.pid)
        z_design = np.linalg.eigvals(sampled_loop(d.plant, c, d.pid.h))
        z_program = np.linalg.eigvals(loop_model(realize(d, "pid"), d.plant).A)
        big = lambda z: np.sort_complex(z[np.abs(z) > 1e-6])  # noqa: E731 (delay states at z = 0 differ)
        assert np.allclose(big(z_design), big(z_program), atol=1e-9)


def test_a_gain_too_high_for_the_sampling_period_is_refused():
    from ctrlgen.config import Config
    from ctrlgen.pipeline import design_all

    # a heavier, more damped plant: Kc = 10.5 is stable in continuous time, not at h = 0.0395 s
    plant = {"k": 157.1, "m1": 4.163, "m2": 1.895, "c1": 6.318, "c2": 8.419}
    cfg = Config().with_(plant=plant, pid={"Kc": 10.5, "Td_a": 0.1205, "N": 30.0})
    d = design_all(cfg.with_(sampling={"h": 0.02}))
    assert 10.5 < d.pid.Kc_max
    with pytest.raises(DesignError, match=r"pid: the loop sampled at h = 0.0395 s is unstable.*pid.Kc"):
        design_all(cfg.with_(sampling={"h": 0.0395}))
