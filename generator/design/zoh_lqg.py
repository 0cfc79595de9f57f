"""ZOH state feedback of thesis 4.3: LQ gain, Kalman predictor with a disturbance state,
and a sampled feedforward reference model.

Control law (one sample): u_k = u_ff,k + L (x^m_k - xhat_k) - xihat_k, with
zhat = [xhat; xihat] from the predictor zhat_{k+1} = Phi_z zhat_k + Gamma_z u_k + K (y_k - C_z zhat_k).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ctrlgen.config_sections import LQGConfig
from ctrlgen.design.feedforward import ReferenceModel, reference_model
from ctrlgen.design.plant import Plant
from ctrlgen.design.poles import eig_poles
from ctrlgen.design.riccati import kalman_predictor, lq_gain
from ctrlgen.design.sampling import SampledCost, sample_cost, sample_noise, zoh
from ctrlgen.errors import DesignError
from ctrlgen.exact import mm


@dataclass(frozen=True)
class ZOHLQGDesign:
    """Everything the ZOH state-feedback controller needs.

    Attributes
    ----------
    h : float
    Phi, Gamma : ndarray
        ZOH-sampled plant.
    cost : SampledCost
        Van Loan sampled Q1, Q12, Q2.
    L : ndarray
        1x4 LQ gain (u = -L x).
    Phi_z, Gamma_z, C_z : ndarray
        Disturbance-augmented model z = [x; xi] (5 states).
    R1, R2 : ndarray
        Discrete noise covariances used by the Kalman design.
    K : ndarray
        5x2 predictor gain.
    ref : ReferenceModel
        Feedforward model (A_m, B_m, C_m, D_m, Phi_m, Gamma_m).
    controller_poles, observer_poles : ndarray
        log(eig(Phi - Gamma L))/h and log(eig(Phi_z - K C_z))/h, sorted by modulus.
    """

    h: float
    Phi: np.ndarray
    Gamma: np.ndarray
    cost: SampledCost
    L: np.ndarray
    Phi_z: np.ndarray
    Gamma_z: np.ndarray
    C_z: np.ndarray
    R1: np.ndarray
    R2: np.ndarray
    K: np.ndarray
    ref: ReferenceModel
    controller_poles: np.ndarray
    observer_poles: np.ndarray


def continuous_cost(cfg: LQGConfig) -> np.ndarray:
    """[[Q1c, Q12c], [Q12c', Q2c]] of [x; u]."""
    Q = np.zeros((5, 5))
    Q[:4, :4] = np.array(cfg.Q1c)
    Q[:4, 4] = cfg.Q12c
    Q[4, :4] = cfg.Q12c
    Q[4, 4] = cfg.Q2c
    return Q


def disturbance_model(plant: Plant) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A_z, B_z, B_v, C_z of z = [x; xi], dxi/dt = v, with B_xi = B (thesis 4.3)."""
    Az = np.zeros((5, 5))
    Az[:4, :4] = plant.A
    Az[:4, 4:] = plant.B
    Bz = np.vstack([plant.B, [[0.0]]])
    Bv = np.zeros((5, 1))
    Bv[4, 0] = 1.0
    Cz = np.hstack([plant.C, np.zeros((2, 1))])
    return Az, Bz, Bv, Cz


def check_stable(loop: np.ndarray, observer: np.ndarray) -> None:
    """The LQ loop and the observer must be asymptotically stable (a weight or a noise model
    that leaves a mode unobserved, like Q1c = 0, does not give that)."""
    if np.max(np.abs(np.linalg.eigvals(loop))) >= 1.0 - 1e-12:
        raise DesignError("lqg: the LQ loop is not stable: lqg.Q1c must weight the positions (the rigid-body mode)")
    if np.max(np.abs(np.linalg.eigvals(observer))) >= 1.0 - 1e-12:
        raise DesignError("lqg: the observer is not stable: check lqg.sigma_v and lqg.sigma_e")


def design_zoh_lqg(plant: Plant, cfg: LQGConfig, h: float) -> ZOHLQGDesign:
    """Thesis 4.3 nominal structure for the given weights and noise parameters.

    References
    ----------
    Thesis 4.3; errata: Van Loan sampling of the cost (cross term kept), R1 = Van Loan sampling
    of sigma_v^2 B_v B_v', R2 = sigma_e I, C_m(2) = (a - 2 alpha) / (c1 b).
    """
    s = zoh(plant.A, plant.B, h)
    cost = sample_cost(plant.A, plant.B, continuous_cost(cfg), h)
    L, _ = lq_gain(s.Phi, s.Gamma, cost.Q1, cost.Q12, cost.Q2)
    Az, Bz, Bv, Cz = disturbance_model(plant)
    sz = zoh(Az, Bz, h)
    R1 = sample_noise(Az, cfg.sigma_v**2 * mm(Bv, Bv.T), h)
    R2 = cfg.sigma_e * np.eye(2)
    K, _ = kalman_predictor(sz.Phi, Cz, R1, R2)
    ref = reference_model(plant, cfg.alpha, cfg.beta, h)
    loop, observer = s.Phi - mm(s.Gamma, L), sz.Phi - mm(K, Cz)
    check_stable(loop, observer)
    return ZOHLQGDesign(
        h=h,
        Phi=s.Phi,
        Gamma=s.Gamma,
        cost=cost,
        L=L,
        Phi_z=sz.Phi,
        Gamma_z=sz.Gamma,
        C_z=Cz,
        R1=R1,
        R2=R2,
        K=K,
        ref=ref,
        controller_poles=eig_poles(loop, h),
        observer_poles=eig_poles(observer, h),
    )
