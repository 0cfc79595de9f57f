"""PFOH state feedback of thesis 4.4.

The control signal is linear between samples; z = [x; u] with input v = du/dt makes the
PFOH-sampled plant a ZOH-sampled one: Phi_z = [[Phi, Gamma], [0, 1]], Gamma_z = [Gamma1; h].
LQ on z (continuous cost blockdiag(Q, 0), Van Loan sampled) gives L_z = [L, l_u], and the law

    u_{k+1} = s u_k + s h L (x^m_k - xhat_{k+1}),   s = 1 / (1 + h l_u).

The estimator knows u_{k+1}; substituting the law into the prediction equation gives
[xhat; xihat]_{k+1} = Phi_E [xhat; xihat]_k + Gamma_E [y; u; u_fb; u_ff; x^m]_k with
W = (I + s Gamma1 L)^-1 and (errata) the lower-left block of Phi_E equal to -Kxi C.

The Kalman gain K = [Kx; Kxi] is designed on the thesis's "loop and disturbance" model.
``estimator_model = "thesis"`` uses it as printed (it reproduces the printed observer poles);
``"rederived"`` fixes its sign error and missing W's. Whatever K is used, the estimator's
actual error dynamics are [[Phi - Kx C, Gamma_xi], [-Kxi C, 1]], because it knows u_{k+1}.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ctrlgen.config_sections import LQGConfig, PFOHConfig
from ctrlgen.design.feedforward import ReferenceModel, reference_model
from ctrlgen.design.plant import Plant
from ctrlgen.design.poles import eig_poles
from ctrlgen.design.riccati import kalman_predictor, lq_gain
from ctrlgen.design.sampling import SampledCost, pfoh, sample_cost, zoh
from ctrlgen.design.zoh_lqg import check_stable, continuous_cost
from ctrlgen.exact import inv, mm


@dataclass(frozen=True)
class PFOHLQGDesign:
    """Everything the PFOH state-feedback controller needs.

    Attributes
    ----------
    h : float
    Phi, Gamma, Gamma1 : ndarray
        PFOH-sampled plant.
    Phi_z, Gamma_z : ndarray
        Sampled augmented model z = [x; u], input v.
    cost : SampledCost
        Van Loan sampled Q1z, Q12z, Q2z (fields Q1, Q12, Q2).
    L, l_u, s : ndarray, float, float
        L_z = [L, l_u]; s = 1 / (1 + h l_u).
    W : ndarray
        (I + s Gamma1 L)^-1.
    estimator_model : str
        "thesis" or "rederived".
    F, G : ndarray
        Estimator design model z_{k+1} = F z_k + ... + G w_k.
    R1, R2 : ndarray
    Kx, Kxi : ndarray
        4x2 and 1x2 blocks of the predictor gain.
    Phi_E, Gamma_E : ndarray
        5x5 and 5x9 estimator matrices; Gamma_E's columns act on [y1, y2, u, u_fb, u_ff, x^m(4)].
    ref : ReferenceModel
    controller_poles : ndarray
        Poles of the implemented law with measured states.
    lq_optimal_poles : ndarray
        eig(Phi_z - Gamma_z L_z): the LQ-optimal loop (not what the law implements).
    observer_poles : ndarray
        eig(F - K C_z) of the estimator design model.
    estimator_error_poles : ndarray
        eig([[Phi - Kx C, Gamma], [-Kxi C, 1]]): the actual estimation error dynamics.
    """

    h: float
    Phi: np.ndarray
    Gamma: np.ndarray
    Gamma1: np.ndarray
    Phi_z: np.ndarray
    Gamma_z: np.ndarray
    cost: SampledCost
    L: np.ndarray
    l_u: float
    s: float
    W: np.ndarray
    estimator_model: str
    F: np.ndarray
    G: np.ndarray
    R1: np.ndarray
    R2: np.ndarray
    Kx: np.ndarray
    Kxi: np.ndarray
    Phi_E: np.ndarray
    Gamma_E: np.ndarray
    ref: ReferenceModel
    controller_poles: np.ndarray
    lq_optimal_poles: np.ndarray
    observer_poles: np.ndarray
    estimator_error_poles: np.ndarray

    def closed_loop_matrix(self) -> np.ndarray:
        """State matrix of [x; u] under the implemented law with measured states."""
        return implemented_loop(self.Phi, self.Gamma, self.Gamma1, self.W, self.L, self.l_u, self.s, self.h)


def implemented_loop(Phi, Gamma, Gamma1, W, L, l_u, s, h) -> np.ndarray:
    """[[W Phi, W (Gamma - l_u s Gamma1)], [-s h L W Phi, s - s h L W (Gamma - l_u s Gamma1)]].

    From x_{k+1} = Phi x + Gamma u_k + Gamma1 (u_{k+1} - u_k)/h and u_{k+1} = s u_k - s h L x_{k+1},
    using (s - 1)/h = -l_u s.
    """
    top_x = mm(W, Phi)
    top_u = mm(W, Gamma - l_u * s * Gamma1)
    return np.block([[top_x, top_u], [-s * h * mm(L, top_x), s - s * h * mm(L, top_u)]])


def estimator_design_model(Phi, Gamma, Gamma1, W, l_u, s, h, model: str) -> tuple[np.ndarray, np.ndarray]:
    """F and noise input G of the "loop and disturbance" model the Kalman gain is designed on.

    thesis:    F = [[W Phi, W (Gamma_xi + l_u s Gamma1)], [0, 1]],  G = [-Gamma1/h; 1]
    rederived: F = [[W Phi, W (Gamma_xi - l_u s Gamma1)], [0, 1]],  G = [-W Gamma1/h; 1]
    with Gamma_xi = Gamma (the disturbance enters like u and is constant over a period).
    """
    sign = 1.0 if model == "thesis" else -1.0
    F = np.block([[mm(W, Phi), mm(W, Gamma + sign * l_u * s * Gamma1)], [np.zeros((1, 4)), np.eye(1)]])
    g = -Gamma1 / h if model == "thesis" else -mm(W, Gamma1) / h
    G = np.vstack([g, [[1.0]]])
    return F, G


def estimator_matrices(Phi, Gamma, Gamma1, W, C, L, Kx, Kxi, s, h) -> tuple[np.ndarray, np.ndarray]:
    """Phi_E (5x5) and Gamma_E (5x9) of thesis 4.4 "State estimation" (errata: -Kxi C)."""
    G1h = Gamma1 / h
    Phi_E = np.block(
        [
            [mm(W, Phi - mm(Kx, C) + mm(G1h, Kxi, C)), mm(W, Gamma - G1h)],
            [-mm(Kxi, C), np.eye(1)],
        ]
    )
    Gamma_E = np.block(
        [
            [mm(W, Kx - mm(G1h, Kxi)), mm(W, Gamma - G1h), s * mm(W, G1h), mm(W, G1h), s * mm(W, Gamma1, L)],
            [Kxi, np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 4))],
        ]
    )
    return Phi_E, Gamma_E


def design_pfoh_lqg(plant: Plant, cfg: LQGConfig, pcfg: PFOHConfig, h: float) -> PFOHLQGDesign:
    """Thesis 4.4 design with the same weights as the ZOH design.

    References
    ----------
    Thesis 4.4; errata: the printed closed-loop poles are those of the implemented law, the
    printed observer poles those of the printed estimator model; Phi_E lower-left = -Kxi C.
    """
    samp = pfoh(plant.A, plant.B, h)
    Phi, Gamma, Gamma1 = samp.Phi, samp.Gamma, samp.Gamma1
    Az = np.zeros((5, 5))
    Az[:4, :4] = plant.A
    Az[:4, 4:] = plant.B
    Bz = np.zeros((5, 1))
    Bz[4, 0] = 1.0
    sz = zoh(Az, Bz, h)
    Qc = np.zeros((6, 6))
    Qc[:5, :5] = continuous_cost(cfg)
    cost = sample_cost(Az, Bz, Qc, h)
    Lz, _ = lq_gain(sz.Phi, sz.Gamma, cost.Q1, cost.Q12, cost.Q2)
    L = Lz[:, :4]
    l_u = float(Lz[0, 4])
    s = 1.0 / (1.0 + h * l_u)
    W = inv(np.eye(4) + s * mm(Gamma1, L))
    F, G = estimator_design_model(Phi, Gamma, Gamma1, W, l_u, s, h, pcfg.estimator_model)
    Cz = np.hstack([plant.C, np.zeros((2, 1))])
    R1 = cfg.sigma_v**2 * mm(G, G.T)
    R2 = cfg.sigma_e * np.eye(2)
    K, _ = kalman_predictor(F, Cz, R1, R2)
    Kx, Kxi = K[:4], K[4:5]
    Phi_E, Gamma_E = estimator_matrices(Phi, Gamma, Gamma1, W, plant.C, L, Kx, Kxi, s, h)
    err = np.block([[Phi - mm(Kx, plant.C), Gamma], [-mm(Kxi, plant.C), np.eye(1)]])
    check_stable(implemented_loop(Phi, Gamma, Gamma1, W, L, l_u, s, h), err)
    return PFOHLQGDesign(
        h=h,
        Phi=Phi,
        Gamma=Gamma,
        Gamma1=Gamma1,
        Phi_z=sz.Phi,
        Gamma_z=sz.Gamma,
        cost=cost,
        L=L,
        l_u=l_u,
        s=s,
        W=W,
        estimator_model=pcfg.estimator_model,
        F=F,
        G=G,
        R1=R1,
        R2=R2,
        Kx=Kx,
        Kxi=Kxi,
        Phi_E=Phi_E,
        Gamma_E=Gamma_E,
        ref=reference_model(plant, cfg.alpha, cfg.beta, h),
        controller_poles=eig_poles(implemented_loop(Phi, Gamma, Gamma1, W, L, l_u, s, h), h),
        lq_optimal_poles=eig_poles(sz.Phi - mm(sz.Gamma, Lz), h),
        observer_poles=eig_poles(F - mm(K, Cz), h),
        estimator_error_poles=eig_poles(err, h),
    )
