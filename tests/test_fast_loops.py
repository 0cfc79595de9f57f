"""Fast loops: periods down to 10 us, l1 sums whose cost does not grow with the samples to
settle, loops sampled at 20 kHz through plan, generate and sil."""

from __future__ import annotations

import numpy as np
import pytest

from ctrlgen.fixed import l1_fast
from ctrlgen.fixed.l1 import l1_gains


def _slow_modes() -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float, float]:
    """A real mode 1 - 1e-5 and a complex pair of radius 1 - 2e-5 turning 1e-3 rad a sample
    (a loop of 0.5 and 1 rad/s sampled at 50 kHz): millions of samples to decay."""
    lam, r, th = 1.0 - 1e-5, 1.0 - 2e-5, 1e-3
    A = np.zeros((3, 3))
    A[0, 0] = lam
    A[1:, 1:] = r * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    return A, np.array([[1.0], [0.5], [-2.0]]), np.array([[1.0, 1.0, 0.0], [0.0, 0.3, 1.0]]), lam, r, th


def _exact_l1(A, B, C, lam, r, th, steps: int) -> np.ndarray:
    """sum_m |h_m| from the modes' closed forms h_m = c0 b0 lam^m + Re(alpha (r e^{i th})^m),
    m >= 1 (h_0 = D = 0), vectorized over the samples."""
    m = np.arange(steps, dtype=float)  # h_{m+1} = C A^m B
    out = np.zeros((C.shape[0], 1))
    for i in range(C.shape[0]):
        alpha = (C[i, 1] - 1j * C[i, 2]) * (B[1, 0] + 1j * B[2, 0])
        h = C[i, 0] * B[0, 0] * lam**m + np.real(alpha * (r * np.exp(1j * th)) ** m)
        out[i, 0] = np.abs(h).sum()
    return out


def test_l1_of_a_slow_response_in_doubling_blocks():
    A, B, C, lam, r, th = _slow_modes()
    exact = _exact_l1(A, B, C, lam, r, th, 4_000_000)
    got = l1_gains(A, B, C, np.zeros((2, 1)))
    # an upper bound, within 1e-7 of the sum (the real mode alone: 1 / (1 - lam) = 1e5)
    assert np.all(got >= exact)
    assert np.all(got <= exact * (1.0 + 1e-7))
    assert exact[0, 0] > 1e5  # it takes far more than the DENSE_STEPS summed one by one
    assert l1_fast.DENSE_STEPS < 1e5
