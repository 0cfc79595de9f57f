"""The discrete PI/PID form (Astrom & Hagglund 1995, 3.6) and the poles of its sampled loop.

Coefficients at period h: bi = Kc h / Ti, ad = Td / (Td + N h), bd = Kc N ad (N = inf: ad = 0,
bd = Kc Td / h), ao = h / Tt. The designs check the sampled loop's stability with these, because
a gain below the continuous Kc_max can still be too high for a given h.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ctrlgen.design.plant import Plant
from ctrlgen.design.poles import eig_poles
from ctrlgen.design.sampling import zoh


@dataclass(frozen=True)
class PIDCoefficients:
    """Discrete PID coefficients (PI: Td = 0, so ad = bd = 0)."""

    K: float
    beta: float
    gamma: float
    bi: float
    ad: float
    bd: float
    ao: float


def pid_coefficients(
    Kc: float, Ti: float, Td: float, N: float, beta: float, gamma: float, h: float, Tt: float
) -> PIDCoefficients:
    if Td == 0.0:
        ad = bd = 0.0
    elif math.isinf(N):
        ad, bd = 0.0, Kc * Td / h
    else:
        ad = Td / (Td + N * h)
        bd = Kc * N * ad
    return PIDCoefficients(K=Kc, beta=beta, gamma=gamma, bi=Kc * h / Ti, ad=ad, bd=bd, ao=h / Tt)


def sampled_loop(plant: Plant, c: PIDCoefficients, h: float) -> np.ndarray:
    """State matrix of the ZOH-sampled plant with the discrete PID, limits inactive, r = 0.

    State [x; I; D; y_old]: D_k = ad D_{k-1} + bd (y_old - y), u = -K y + I + D_k,
    I_{k+1} = I_k - bi y, with y = C2 x.
    """
    s = zoh(plant.A, plant.B, h)
    C2 = plant.C2[0]
    G = s.Gamma[:, 0]
    M = np.zeros((7, 7))
    u_row = np.concatenate([-(c.K + c.bd) * C2, [1.0, c.ad, c.bd]])
    M[:4, :4] = s.Phi
    M[:4] += np.outer(G, u_row)
    M[4] = np.concatenate([-c.bi * C2, [1.0, 0.0, 0.0]])
    M[5] = np.concatenate([-c.bd * C2, [0.0, c.ad, c.bd]])
    M[6, :4] = C2
    return M


def sampled_poles(plant: Plant, c: PIDCoefficients, h: float) -> tuple[np.ndarray, float]:
    """Continuous equivalents of the sampled loop's poles, and its largest |z|."""
    M = sampled_loop(plant, c, h)
    return eig_poles(M, h), float(np.max(np.abs(np.linalg.eigvals(M))))
