import control
import numpy as np
import pytest
from scipy.linalg import expm

from ctrlgen.config_sections import LQGConfig, PFOHConfig, PlantConfig
from ctrlgen.design.pfoh_lqg import design_pfoh_lqg
from ctrlgen.design.plant import two_mass_plant
from ctrlgen.design.zoh_lqg import design_zoh_lqg

H = 0.0274


def near(poles, printed, tol=5e-5):
    return all(np.min(np.abs(poles - p)) <= tol * 1.5 for p in printed)


@pytest.fixture(scope="module")
def plant():
    return two_mass_plant(PlantConfig())


@pytest.fixture(scope="module")
def zl(plant):
    return design_zoh_lqg(plant, LQGConfig(), H)


@pytest.fixture(scope="module")
def pl(plant):
    return design_pfoh_lqg(plant, LQGConfig(), PFOHConfig(), H)


def test_zoh_lq_gain_against_dlqr_and_riccati(zl):
    c = zl.cost
    L_ctrl, S, _ = control.dlqr(zl.Phi, zl.Gamma, c.Q1, c.Q2, c.Q12)
    assert np.allclose(zl.L, L_ctrl, rtol=1e-9)
    Phi, G, L = zl.Phi, zl.Gamma, zl.L
    # the thesis's Riccati equation in steady state
    rhs = (Phi - G @ L).T @ S @ (Phi - G @ L) + c.Q1 - L.T @ c.Q12.T - c.Q12 @ L + L.T @ c.Q2 @ L
    assert np.allclose(S, rhs, rtol=1e-9, atol=1e-9)
    assert np.abs(c.Q12).max() > 0  # Van Loan gives a cross term even though Q12c = 0


def test_zoh_poles_printed(zl):
    assert near(zl.controller_poles, [-0.6974 + 11.4475j, -0.6974 - 11.4475j, -1.4882 + 1.1367j, -1.4882 - 1.1367j])
    assert near(zl.observer_poles, [-9.6679 + 18.9098j, -3.8795 + 9.0700j, -20.0756])


def test_zoh_kalman_against_dlqe(zl):
    L_est, P, _ = control.dlqe(zl.Phi_z, np.eye(5), zl.C_z, zl.R1, zl.R2)
    assert np.allclose(zl.K, L_est, rtol=1e-7, atol=1e-10)
    assert np.allclose(zl.R2, 1e-5 * np.eye(2))


def test_feedforward_model(plant, zl):
    ref = zl.ref
    assert ref.D_m == pytest.approx(1.6125, abs=5e-5)
    assert ref.C_m[0, 0] == pytest.approx(-1.6125, abs=5e-5)
    assert ref.C_m[0, 1] == pytest.approx(-8.670, abs=5e-4)
    assert np.allclose(ref.Phi_m, expm(ref.A_m * H), atol=1e-14)
    # unit DC gain from u_c to x1m and x3m
    xs = np.linalg.solve(np.eye(4) - ref.Phi_m, ref.Gamma_m)[:, 0]
    assert xs[0] == pytest.approx(1.0) and xs[2] == pytest.approx(1.0)
    # u_ff inverts b/(s(s+a)) on x1m: in steady state u_ff = 0 (the plant has an integrator)
    assert float(ref.C_m[0] @ xs + ref.D_m) == pytest.approx(0.0, abs=1e-12)


def test_pfoh_structure_and_printed_numbers(pl):
    assert np.allclose(pl.Phi_z, np.block([[pl.Phi, pl.Gamma], [np.zeros((1, 4)), np.eye(1)]]), atol=1e-14)
    assert np.allclose(pl.Gamma_z, np.vstack([pl.Gamma1, [[H]]]), atol=1e-16)
    assert pl.l_u == pytest.approx(46.92, abs=5e-3)
    assert pl.s == pytest.approx(0.4375, abs=5e-5)
    assert near(pl.controller_poles, [-0.6942 + 11.4476j, -1.4878 + 1.1387j, -28.8820])
    assert near(pl.observer_poles, [-23.9309 + 36.7502j, -3.8455 + 9.0825j, -36.3741])
    assert near(pl.estimator_error_poles, [-25.27 + 45.44j, -17.61, -3.846 + 9.083j], tol=5e-3)
    z = np.exp(pl.lq_optimal_poles * H)
    assert np.min(np.abs(z + 0.268)) < 5e-4


def test_pfoh_lq_gain_against_dlqr(pl):
    c = pl.cost
    Lz, _, _ = control.dlqr(pl.Phi_z, pl.Gamma_z, c.Q1, c.Q2, c.Q12)
    assert np.allclose(np.hstack([pl.L, [[pl.l_u]]]), Lz, rtol=1e-8)


def test_phi_e_lower_left_block_is_minus_kxi_c(plant, pl):
    assert np.allclose(pl.Phi_E[4:, :4], -pl.Kxi @ plant.C)
    assert np.allclose(pl.Gamma_E[4:, :2], pl.Kxi) and not np.any(pl.Gamma_E[4:, 2:])


def test_phi_e_equals_the_unsubstituted_estimator(plant, pl):
    """Iterate the estimator before substitution, solving the implicit u_{k+1} at every step,
    and compare with the Phi_E / Gamma_E state-space form."""
    rng = np.random.default_rng(7)
    C, Phi, G, G1, s, L = plant.C, pl.Phi, pl.Gamma, pl.Gamma1, pl.s, pl.L
    xh, xi, u, ufb = rng.normal(size=4), 0.3, 0.2, -0.1
    z = np.concatenate([xh, [xi]])
    for _ in range(50):
        y, uff, xm = rng.normal(size=2), rng.normal(), rng.normal(size=4)
        # reference: unknowns xh1 (4), xi1, ufb1, u1 in one linear system
        e = y - C @ xh
        xi1 = xi + float((pl.Kxi @ e)[0])
        # xh1 = Phi xh + G u + G1/h (u1 - u) + G xi + Kx e,  u1 = uff + ufb1 - xi1,
        # ufb1 = s ufb + s h L (xm - xh1)
        M = np.eye(4) + (G1 / H) @ (s * H * L)
        rhs = Phi @ xh + G[:, 0] * u - G1[:, 0] / H * u + G[:, 0] * xi + pl.Kx @ e
        rhs += G1[:, 0] / H * (uff + s * ufb + s * H * float((L @ xm)[0]) - xi1)
        xh1 = np.linalg.solve(M, rhs)
        ufb1 = s * ufb + s * H * float((L @ (xm - xh1))[0])
        u1 = uff + ufb1 - xi1
        z = pl.Phi_E @ z + pl.Gamma_E @ np.concatenate([y, [u, ufb, uff], xm])
        assert np.allclose(z, np.concatenate([xh1, [xi1]]), rtol=1e-10, atol=1e-10)
        xh, xi, u, ufb = xh1, xi1, u1, ufb1


def test_rederived_estimator_model(plant):
    th = design_pfoh_lqg(plant, LQGConfig(), PFOHConfig(estimator_model="thesis"), H)
    re = design_pfoh_lqg(plant, LQGConfig(), PFOHConfig(estimator_model="rederived"), H)
    assert np.allclose(re.F[:4, 4:], re.W @ (re.Gamma - re.l_u * re.s * re.Gamma1))
    assert np.allclose(re.G[:4], -(re.W @ re.Gamma1) / H)
    assert not near(re.observer_poles, [-36.3741])
    assert np.all(re.estimator_error_poles.real < 0) and np.all(th.estimator_error_poles.real < 0)
    # the controller itself does not depend on the estimator model
    assert np.allclose(re.L, th.L) and re.l_u == th.l_u
