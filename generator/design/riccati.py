"""Stationary LQ gain and Kalman predictor gain from scipy's discrete Riccati solver."""

from __future__ import annotations

import numpy as np
from ctrlgen.errors import DesignError
from scipy.linalg import solve_discrete_are


def lq_gain(Phi: np.ndarray, Gamma: np.ndarray, Q1: np.ndarray, Q12: np.ndarray, Q2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gain L of u = -L x minimising sum x'Q1x + 2x'Q12u + u'Q2u, and the Riccati solution S.

    L = (Q2 + Gamma' S Gamma)^-1 (Gamma' S Phi + Q12')   (thesis 4.3, "Linear quadratic
    control design", in steady state).
    """
    try:
        S = solve_discrete_are(Phi, Gamma, Q1, Q2, s=Q12)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(f"lqg: the LQ Riccati equation has no stabilising solution ({exc})") from None
    L = np.linalg.solve(Q2 + Gamma.T @ S @ Gamma, Gamma.T @ S @ Phi + Q12.T)
    return L, S


def kalman_predictor(F: np.ndarray, C: np.ndarray, R1: np.ndarray, R2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Stationary predictor gain K = F P C' (R2 + C P C')^-1 and the error covariance P.

    For z_{k+1} = F z_k + ... + w_k (cov R1), y_k = C z_k + e_k (cov R2), the one-step
    predictor zhat_{k+1} = F zhat_k + ... + K (y_k - C zhat_k).
    """
    try:
        P = solve_discrete_are(F.T, C.T, R1, R2)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(f"lqg: the Kalman Riccati equation has no stabilising solution ({exc})") from None
    K = F @ P @ C.T @ np.linalg.inv(R2 + C @ P @ C.T)
    return K, P
