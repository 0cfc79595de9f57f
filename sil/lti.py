"""Exact propagation of a continuous LTI system under a piecewise-affine input.

Over a segment of length tau on which the input goes linearly from u0 to u1,

    x(t + tau) = Phi(tau) x(t) + Gamma(tau) u0 + Gamma1(tau) (u1 - u0) / tau,

with (Phi, Gamma, Gamma1) from one block matrix exponential (ctrlgen.design.sampling.pfoh). Steps
of the input are placed on segment boundaries, so the result is exact up to rounding.
"""

from __future__ import annotations

import numpy as np

from ctrlgen.design.sampling import pfoh


class Propagator:
    """Caches the sampling matrices of (A, B) for each segment length used."""

    def __init__(self, A: np.ndarray, B: np.ndarray):
        self.A = np.asarray(A, dtype=float)
        self.B = np.asarray(B, dtype=float)
        self._cache: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def matrices(self, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        key = round(tau, 15)
        m = self._cache.get(key)
        if m is None:
            s = pfoh(self.A, self.B, tau)
            m = (s.Phi, s.Gamma, s.Gamma1 / tau)
            if len(self._cache) < 4096:
                self._cache[key] = m
        return m

    def step(self, x: np.ndarray, tau: float, u0: np.ndarray, u1: np.ndarray) -> np.ndarray:
        """State after ``tau`` with the input linear from ``u0`` to ``u1``."""
        Phi, Gam, G1 = self.matrices(tau)
        if u1 is u0:  # a held input: the ramp's term is 0
            return Phi @ x + Gam @ u0
        return Phi @ x + Gam @ u0 + G1 @ (u1 - u0)
