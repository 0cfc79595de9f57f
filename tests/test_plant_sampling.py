import control
import numpy as np
import pytest
from scipy.integrate import quad_vec
from scipy.linalg import expm
from scipy.signal import cont2discrete

from ctrlgen.config_sections import PlantConfig
from ctrlgen.design.plant import two_mass_plant
from ctrlgen.design.sampling import pfoh, sample_cost, sample_noise, zoh

H = 0.0274


@pytest.fixture(scope="module")
def plant():
    return two_mass_plant(PlantConfig())


def test_printed_A_needs_m2_2544(plant):
    assert plant.A[3, 0] == pytest.approx(8.2939, abs=5e-5)
    assert plant.A[3, 3] == pytest.approx(-1.4662, abs=5e-5)
    other = two_mass_plant(PlantConfig(m2=2.54))
    assert other.A[3, 0] == pytest.approx(8.3005, abs=5e-5)
    assert other.A[3, 3] == pytest.approx(-1.4685, abs=5e-5)
    assert plant.B[1, 0] == pytest.approx(0.5987, abs=5e-5)


def test_transfer_function_parameters(plant):
    # errata values
    assert plant.Kp == pytest.approx(326.16, abs=5e-3)
    assert plant.a == pytest.approx(1.28451, abs=5e-6)
    assert plant.omega_p == pytest.approx(11.4666, abs=5e-5)
    assert plant.zeta_p == pytest.approx(0.05668, abs=5e-6)
    assert plant.b == pytest.approx(2.4807, abs=5e-5)
    # independent: python-control's transfer function to y2
    g = control.ss2tf(control.ss(plant.A, plant.B, plant.C2, 0.0))
    num = np.trim_zeros(np.array(g.num[0][0], dtype=float), "f")
    den = np.array(g.den[0][0], dtype=float)
    num = num[np.abs(num) > 1e-9 * np.abs(num).max()]
    assert len(num) == 1 and num[0] / den[0] == pytest.approx(plant.Kp, rel=1e-9)
    assert np.allclose(den / den[0], plant.denominator(), rtol=1e-9, atol=1e-9)


def test_overdamped_plant_still_splits_into_a_and_a_quadratic():
    p = two_mass_plant(PlantConfig(k=5.0, c1=40.0, c2=40.0))
    assert p.zeta_p > 1.0
    assert np.allclose(np.poly(p.A), p.denominator(), rtol=1e-8, atol=1e-8)


def test_zoh_against_quadrature(plant):
    s = zoh(plant.A, plant.B, H)
    assert np.allclose(s.Phi, expm(plant.A * H), atol=1e-14)
    gamma, _ = quad_vec(lambda t: expm(plant.A * t) @ plant.B, 0.0, H, epsabs=1e-14, epsrel=1e-12)
    assert np.allclose(s.Gamma, gamma, rtol=1e-10, atol=1e-15)


def test_pfoh_against_scipy_foh_after_change_of_state(plant):
    """scipy's (non-causal) FOH uses the state x - Gamma1/h u: Bd = Gamma - Gamma1/h + Phi Gamma1/h,
    Dd = C Gamma1/h."""
    s = pfoh(plant.A, plant.B, H)
    Ad, Bd, Cd, Dd, _ = cont2discrete((plant.A, plant.B, plant.C, np.zeros((2, 1))), H, method="foh")
    G1h = s.Gamma1 / H
    assert np.allclose(Ad, s.Phi, atol=1e-14)
    assert np.allclose(Bd, s.Gamma - G1h + s.Phi @ G1h, atol=1e-14)
    assert np.allclose(Dd, plant.C @ G1h, atol=1e-16)
    assert np.allclose(s.Gamma, zoh(plant.A, plant.B, H).Gamma, atol=1e-16)
    g1, _ = quad_vec(lambda t: expm(plant.A * t) @ plant.B * (H - t), 0.0, H, epsabs=1e-16, epsrel=1e-12)
    assert np.allclose(s.Gamma1, g1, rtol=1e-9, atol=1e-17)


def test_printed_gamma1_needs_h_exactly_0274():
    p = two_mass_plant(PlantConfig())
    assert round(pfoh(p.A, p.B, 0.0274).Gamma1[1, 0] * 1e4, 4) == 2.2159
    for h in (np.pi / (10 * 11.5), np.pi / (10 * p.omega_p)):
        assert round(pfoh(p.A, p.B, h).Gamma1[1, 0] * 1e4, 4) != 2.2159


def test_van_loan_cost_against_quadrature(plant):
    rng = np.random.default_rng(1)
    M = rng.normal(size=(5, 5))
    Qc = M @ M.T
    F = np.zeros((5, 5))
    F[:4, :4] = plant.A
    F[:4, 4:] = plant.B
    c = sample_cost(plant.A, plant.B, Qc, H)
    ref, _ = quad_vec(lambda t: expm(F.T * t) @ Qc @ expm(F * t), 0.0, H, epsabs=1e-14, epsrel=1e-12)
    Qd = np.block([[c.Q1, c.Q12], [c.Q12.T, c.Q2]])
    assert np.allclose(Qd, ref, rtol=1e-9, atol=1e-14)


def test_van_loan_noise_against_quadrature(plant):
    Az = np.zeros((5, 5))
    Az[:4, :4] = plant.A
    Az[:4, 4:] = plant.B
    Rc = np.zeros((5, 5))
    Rc[4, 4] = 1.0
    R1 = sample_noise(Az, Rc, H)
    ref, _ = quad_vec(lambda t: expm(Az * t) @ Rc @ expm(Az.T * t), 0.0, H, epsabs=1e-16, epsrel=1e-12)
    assert np.allclose(R1, ref, rtol=1e-9, atol=1e-16)
    assert R1[4, 4] == pytest.approx(H, rel=1e-12)
