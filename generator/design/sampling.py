"""Sampling by block matrix exponentials (thesis 2.3, 2.4) and Van Loan's method.

Every sampled quantity comes from one matrix exponential of a block matrix (:func:`ctrlgen.exact.expm`,
so the same on every machine):

* ZOH:  expm([[A, B], [0, 0]] h) = [[Phi, Gamma], [0, I]]
* PFOH: expm([[A, B, 0], [0, 0, I], [0, 0, 0]] h) = [[Phi, Gamma, Gamma1], [0, I, I h], [0, 0, I]]
* cost: expm([[-F^T, Q], [0, F]] h) = [[., E12], [0, E22]], Q_d = E22^T E12, the integral of
  e^{F^T t} Q e^{F t} over one period, with F = [[A, B], [0, 0]] (the input held constant).
* noise: expm([[-A, R], [0, A^T]] h) = [[., E12], [0, E22]], R_d = E22^T E12, the integral of
  e^{A t} R e^{A^T t} over one period.

References
----------
Astrom & Wittenmark, Computer-Controlled Systems (1997), 2.3 and 11.1;
C. F. Van Loan, "Computing integrals involving the matrix exponential", IEEE TAC 23 (1978).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ctrlgen.exact import expm, mm


@dataclass(frozen=True)
class ZOH:
    Phi: np.ndarray
    Gamma: np.ndarray


@dataclass(frozen=True)
class PFOH:
    """x(kh+h) = Phi x(kh) + Gamma u(kh) + Gamma1 (u(kh+h) - u(kh)) / h."""

    Phi: np.ndarray
    Gamma: np.ndarray
    Gamma1: np.ndarray


def zoh(A: np.ndarray, B: np.ndarray, h: float) -> ZOH:
    """Zero-order-hold sampling of (A, B) with period h."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = expm(M * h)
    return ZOH(Phi=E[:n, :n], Gamma=E[:n, n:])


def pfoh(A: np.ndarray, B: np.ndarray, h: float) -> PFOH:
    """Predictive first-order-hold sampling: the input is linear between samples."""
    n, m = B.shape
    M = np.zeros((n + 2 * m, n + 2 * m))
    M[:n, :n] = A
    M[:n, n : n + m] = B
    M[n : n + m, n + m :] = np.eye(m)
    E = expm(M * h)
    return PFOH(Phi=E[:n, :n], Gamma=E[:n, n : n + m], Gamma1=E[:n, n + m :])


@dataclass(frozen=True)
class SampledCost:
    """Discrete cost sum x' Q1 x + 2 x' Q12 u + u' Q2 u equal to the continuous integral."""

    Q1: np.ndarray
    Q12: np.ndarray
    Q2: np.ndarray


def sample_cost(A: np.ndarray, B: np.ndarray, Qc: np.ndarray, h: float) -> SampledCost:
    """Van Loan sampling of a continuous quadratic cost with the input held over the period.

    Parameters
    ----------
    A, B : ndarray
        Continuous model (n x n, n x m).
    Qc : ndarray
        (n+m) x (n+m) weight [[Q1c, Q12c], [Q12c^T, Q2c]] of [x; u].
    h : float
        Sampling period.

    Returns
    -------
    SampledCost
        Q1 (n x n), Q12 (n x m), Q2 (m x m); the same as Matlab's ``lqrd``.
    """
    n, m = B.shape
    F = np.zeros((n + m, n + m))
    F[:n, :n] = A
    F[:n, n:] = B
    Qd = _van_loan(-F.T, Qc, F, h)
    Qd = 0.5 * (Qd + Qd.T)
    return SampledCost(Q1=Qd[:n, :n], Q12=Qd[:n, n:], Q2=Qd[n:, n:])


def sample_noise(A: np.ndarray, Rc: np.ndarray, h: float) -> np.ndarray:
    """Van Loan sampling of a continuous white-noise intensity Rc through dx/dt = A x + w."""
    Rd = _van_loan(-A, Rc, A.T, h)
    return 0.5 * (Rd + Rd.T)


def _van_loan(F11: np.ndarray, Q: np.ndarray, F22: np.ndarray, h: float) -> np.ndarray:
    n = F11.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = F11
    M[:n, n:] = Q
    M[n:, n:] = F22
    E = expm(M * h)
    return mm(E[n:, n:].T, E[:n, n:])
