"""Stationary LQ gain and Kalman predictor gain from the discrete Riccati equation (solved by
:func:`ctrlgen.exact.dare`, the same on every machine)."""

from __future__ import annotations

import numpy as np

from ctrlgen.errors import DesignError
from ctrlgen.exact import dare, inv, mm, solve


def lq_gain(Phi: np.ndarray, Gamma: np.ndarray, Q1: np.ndarray, Q12: np.ndarray, Q2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gain L of u = -L x minimising sum x'Q1x + 2x'Q12u + u'Q2u, and the Riccati solution S.

    L = (Q2 + Gamma' S Gamma)^-1 (Gamma' S Phi + Q12')   (thesis 4.3, "Linear quadratic
    control design", in steady state).
    """
    try:
        S = dare(Phi, Gamma, Q1, Q2, Q12)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(f"lqg: the LQ Riccati equation has no stabilising solution ({exc})") from None
    L = solve(Q2 + mm(Gamma.T, S, Gamma), mm(Gamma.T, S, Phi) + Q12.T)
    return L, S


def kalman_predictor(F: np.ndarray, C: np.ndarray, R1: np.ndarray, R2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Stationary predictor gain K = F P C' (R2 + C P C')^-1 and the error covariance P.

    For z_{k+1} = F z_k + ... + w_k (cov R1), y_k = C z_k + e_k (cov R2), the one-step
    predictor zhat_{k+1} = F zhat_k + ... + K (y_k - C zhat_k).
    """
    try:
        P = dare(F.T, C.T, R1, R2)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(f"lqg: the Kalman Riccati equation has no stabilising solution ({exc})") from None
    K = mm(F, P, C.T, inv(R2 + mm(C, P, C.T)))
    return K, P
