"""l1 norms of impulse responses (worst-case peak gains) with a proven bound on the tail.

For x_{k+1} = A x_k + B w_k, z_k = C x_k + D w_k the impulse response is h_0 = D,
h_m = C A^{m-1} B; for |w_j| <= W_j, sup_k |z_i,k| <= sum_j W_j sum_m |h_m[i, j]|.

Tail. With rho0 between the spectral radius of A and 1, P solves the Lyapunov equation
(A/rho0)' P (A/rho0) - P = -I, so A' P A = rho0^2 (P - I) <= rho0^2 (1 - 1/lambda_max(P)) P.
The tightest rho with A' P A <= rho^2 P (the largest generalised eigenvalue of (A' P A, P))
is used; rho < 1 and ||A x||_P <= rho ||x||_P. Then for m >= M

    |c' A^m b| <= ||P^-1/2 c||_2 rho^(m-M) ||A^M b||_P,

and the tail sum_{m>=M} |c' A^m b| <= ||P^-1/2 c||_2 ||A^M b||_P / (1 - rho). The returned
value is the truncated sum plus this tail bound, times (1 + 1e-9), plus 1e-11 times the row's
largest gain, for the floating-point rounding of the computation itself; so it is an upper
bound of the infinite sum. A loop whose contraction bound fails in its own state basis is
taken in a diagonally balanced one (:func:`balanced`: the same impulse responses).
"""

from __future__ import annotations

import math
import warnings

import mpmath
import numpy as np
from scipy.linalg import LinAlgWarning, cholesky, matrix_balance, solve_discrete_lyapunov

from ctrlgen.errors import PlanError
from ctrlgen.fixed.l1_fast import DENSE_STEPS, MAX_LEVEL, sum_on

SAFETY = 1.0 + 1e-9
SAFETY_ABS = 1e-11


def contraction(A: np.ndarray) -> tuple[np.ndarray, float]:
    """A positive definite P and rho < 1 with A' P A <= rho^2 P."""
    sr = float(np.max(np.abs(np.linalg.eigvals(A)))) if A.size else 0.0
    if sr >= 1.0 - 1e-10:
        raise PlanError(
            f"closed loop not (robustly) stable: spectral radius {sr:.12f} (margin below 1: {1.0 - sr:.3g}, at least 1e-10"
            " is needed); a faster slowest closed-loop pole or a longer period would help"
        )
    rho0 = sr + 0.5 * (1.0 - sr)
    At = A / rho0
    with warnings.catch_warnings():  # an ill-conditioned P is reported below, with its cause
        warnings.simplefilter("ignore", LinAlgWarning)
        P = solve_discrete_lyapunov(At.T, np.eye(A.shape[0]))
    P = 0.5 * (P + P.T)
    # The smallest rho with A' P A <= rho^2 P: the largest generalised eigenvalue of
    # (A' P A, P), computed as an ordinary symmetric one (P = Lc Lc'). It is at most
    # rho0^2 (1 - 1/lambda_max(P)) < 1 by construction; a hair of slack covers rounding.
    try:
        Lc = cholesky(P, lower=True)
    except np.linalg.LinAlgError:
        raise PlanError(_no_contraction(P, sr, math.inf)) from None
    Li = np.linalg.inv(Lc)
    M = Li @ A.T @ P @ A @ Li.T
    # slack for the rounding in forming M, which grows like eps cond(P)
    slack = 1e-12 * float(np.linalg.cond(P))
    est = float(np.sqrt(max(0.0, np.linalg.eigvalsh(0.5 * (M + M.T)).max())))
    rho = est * (1.0 + slack) + 1e-15
    if rho >= 1.0:
        rho = _verified_rho(A, P, est)
    if rho >= 1.0:
        raise PlanError(_no_contraction(P, sr, est * (1.0 + slack) + 1e-15))
    return P, float(rho)


def _verified_rho(A: np.ndarray, P: np.ndarray, est: float) -> float:
    """A rho < 1 with rho^2 P - A' P A positive definite, proven by its Cholesky factorization
    at 128 bits from the doubles A and P (whose rounding is far below the margin): for a loop
    whose rounding allowance eps cond(P) is not below its margin (a fast-sampled loop, its
    spectral radius within 1e-4 of 1). 1.0 where none of est + (1 - est) {1e-6, 1e-3, 0.1, 0.5}
    is proven."""
    if est >= 1.0:
        return 1.0
    with mpmath.workprec(128):
        a, p = mpmath.matrix(A.tolist()), mpmath.matrix(P.tolist())
        apa = a.T * p * a
        for frac in (1e-6, 1e-3, 0.1, 0.5):
            rho = est + frac * (1.0 - est)
            try:
                mpmath.cholesky(mpmath.mpf(rho) ** 2 * p - apa)
            except ValueError:
                continue
            return rho
    return 1.0


def _no_contraction(P: np.ndarray, sr: float, rho: float) -> str:
    """Why no contraction bound was made: the conditioning of the Lyapunov matrix (the states'
    scales) against the spectral radius's margin below 1, and what would help."""
    with np.errstate(all="ignore"):
        cond = float(np.linalg.cond(P)) if np.all(np.isfinite(P)) else math.inf
    why = (
        "its Lyapunov matrix is not positive definite in double precision"
        if math.isinf(rho)
        else f"the rounding allowance of the bound, 1e-12 times the condition number {cond:.3g} of its Lyapunov matrix,"
        f" is not well below the spectral radius's margin 1 - {sr:.12f} = {1.0 - sr:.3g} (rho {rho:.9f})"
    )
    return (
        f"no contraction bound for the closed loop: {why}; a better-conditioned state basis (states of comparable"
        " scales in the plant's and the controller's realizations, e.g. balanced; a diagonal balancing was tried)"
        " or a larger margin (a faster slowest closed-loop pole, a longer period) would help"
    )


def balanced(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The loop in the state basis x = T x' with T diagonal, of powers of 2 (exact in floating
    point: the impulse responses are the same numbers), that balances the rows and columns of A
    (LAPACK's gebal); None where it is the basis given. A realization whose states differ by
    orders of magnitude in scale gets a contraction bound in this basis that it has not in its
    own (the Lyapunov P inherits the realization's conditioning)."""
    _, (scale, _) = matrix_balance(A, permute=False, separate=True)
    if np.all(scale == 1.0):
        return None
    return A * (1.0 / scale)[:, None] * scale[None, :], B / scale[:, None], C * scale[None, :]


def l1_gains(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, rel_tol: float = 1e-7) -> np.ndarray:
    """Upper bounds of sum_m |h_m[i, j]| for every output i and input j.

    The sum is extended until the proven tail is below ``rel_tol`` times the sum (or 1e-15
    absolutely), then the tail bound is added: sample by sample over the first
    ``l1_fast.DENSE_STEPS``, then in doubling blocks (:mod:`ctrlgen.fixed.l1_fast`).
    """
    n = A.shape[0]
    G = np.abs(D).astype(float)
    if n == 0:
        return _with_rounding(G)
    try:
        P, rho = contraction(A)
    except PlanError:
        scaled = balanced(A, B, C)
        if scaled is None:
            raise
        return l1_gains(*scaled, D, rel_tol)
    Lc = cholesky(P, lower=True)  # P = Lc Lc'
    # ||P^-1/2 c|| = ||Lc^-1 c||, ||x||_P = ||Lc' x||
    cnorm = np.linalg.norm(np.linalg.solve(Lc, C.T), axis=0)  # per output
    # The impulse response is summed a block of K samples at a time:
    # [C; C A; ...; C A^(K-1)] A^m B in one product.
    K = 256
    blocks = [C]
    for _ in range(K - 1):
        blocks.append(blocks[-1] @ A)
    Cpow = np.vstack(blocks)
    AK = np.linalg.matrix_power(A, K)
    X = B.astype(float).copy()  # A^m B
    m = 0
    while m < DENSE_STEPS:
        G += np.abs(Cpow @ X).reshape(K, C.shape[0], -1).sum(axis=0)
        X = AK @ X
        m += K
        xnorm = np.linalg.norm(Lc.T @ X, axis=0)  # ||A^m B_j||_P
        tail = np.outer(cnorm, xnorm) / (1.0 - rho)
        if np.all(tail <= np.maximum(rel_tol * G, 1e-15)):
            return _with_rounding(G + tail)
    done = sum_on(A, C, Lc, cnorm, rho, X, G, m, rel_tol)
    if done is None:
        raise PlanError(
            f"l1 norm did not converge in 2^{MAX_LEVEL + 1} samples (closed loop too slow: spectral radius {max(abs(np.linalg.eigvals(A))):.12f})"
        )
    return _with_rounding(done)


def _with_rounding(G: np.ndarray) -> np.ndarray:
    """Cover the floating-point error of the computed responses: relative to each entry, and
    absolute relative to the row's largest gain (entries that are zero in exact arithmetic,
    like a cancelled mode, come out as rounding noise)."""
    return G * SAFETY + SAFETY_ABS * G.max(axis=1, keepdims=True)


def impulse_response(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, steps: int) -> np.ndarray:
    """h_0 .. h_{steps-1}, shape (steps, outputs, inputs)."""
    out = np.zeros((steps, C.shape[0], B.shape[1]))
    out[0] = D
    X = B.astype(float).copy()
    for m in range(1, steps):
        out[m] = C @ X
        X = A @ X
    return out
