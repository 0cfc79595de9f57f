"""Linear algebra whose results are a function of its inputs, not of the machine.

BLAS and LAPACK kernels round differently on different CPUs (vector width, fused
multiply-adds, blocking, thread count): a 5 x 5 product, an ``expm`` or a Riccati solution in
double precision differs in its last bits from one machine to another, and the Riccati
solutions of the state-feedback designs amplify that to 1e-11, enough to move a 32-bit
coefficient or a printed digit. Every float the design stage hands on is therefore computed
here:

* products and sums exactly (integer arithmetic on the doubles' mantissas), rounded once;
* ``expm`` in integers (a fixed-point Taylor series with scaling and squaring);
* solves, symmetric least squares, polynomial roots and the discrete Riccati equation in
  mpmath at :data:`PREC` bits, the Riccati equation by Newton's method (Hewer's iteration)
  started from scipy's double-precision solution;

and each result is the double nearest to the high-precision value. Where a double-precision
kernel only gives the starting point of an iteration (:func:`dare`, :func:`polyroots`), that
iteration converges to the same value from any start within its basin, so a different kernel,
or a start perturbed by 1e-11, gives the same bytes.
"""

from __future__ import annotations

import functools
import math
from fractions import Fraction

import mpmath
import numpy as np
import scipy.linalg

PREC = 128
"""Bits of the high-precision computations (a double has 53)."""

_MAX_NEWTON = 30


def _split(M: np.ndarray) -> tuple[np.ndarray, int]:
    """(N, e) with M == N * 2**e exactly, N an object array of Python ints."""
    if not np.all(np.isfinite(M)):
        raise ValueError("exact: matrix entries must be finite")
    mant, ex = np.frexp(M)
    ints = (mant * 2.0**53).astype(np.int64)  # exact: |mant| < 1 has 53 bits
    ex = ex.astype(np.int64) - 53
    lo = int(ex[ints != 0].min()) if np.any(ints) else 0
    out = np.empty(M.shape, dtype=object)
    for k, (n, e) in enumerate(zip(ints.flat, ex.flat)):
        out.flat[k] = int(n) << (int(e) - lo) if n else 0
    return out, lo


def _to_float(n: int, e: int) -> float:
    """n * 2**e rounded to the nearest double (Python's int division rounds correctly)."""
    return float(n << e) if e >= 0 else n / (1 << -e)


def _product(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    NA, ea = _split(A)
    NB, eb = _split(B)
    P = np.asarray(NA @ NB, dtype=object)
    out = np.array([_to_float(int(p), ea + eb) for p in P.flat], dtype=float)
    return out.reshape(P.shape)


def mm(*ms) -> np.ndarray:
    """The matrix product m0 @ m1 @ ..., left to right, each product exact and rounded once
    (1-D operands as numpy's ``@`` treats them)."""
    out = np.asarray(ms[0], dtype=float)
    for m in ms[1:]:
        out = _product(out, np.asarray(m, dtype=float))
    return out


def matrix_power(A: np.ndarray, k: int) -> np.ndarray:
    out = np.eye(np.asarray(A).shape[0])
    for _ in range(k):
        out = mm(out, A)
    return out


def _mp(A: np.ndarray) -> mpmath.matrix:
    A = np.atleast_2d(np.asarray(A, dtype=float))
    return mpmath.matrix([[mpmath.mpf(float(x)) for x in row] for row in A])


def _np(M: mpmath.matrix, shape: tuple[int, ...]) -> np.ndarray:
    return np.array([[float(M[i, j]) for j in range(M.cols)] for i in range(M.rows)], dtype=float).reshape(shape)


_W = PREC + 64
"""Fraction bits of :func:`expm`'s fixed-point integers (the squarings spend some)."""


def _fixed(M: np.ndarray) -> np.ndarray:
    """round(M * 2**_W) as an object array of Python ints (exact where M's bits allow)."""
    N, e = _split(M)
    sh = e + _W
    if sh >= 0:
        return N * (1 << sh)
    return (N + (1 << (-sh - 1))) >> -sh


def _rescale(P: np.ndarray) -> np.ndarray:
    """A product of two fixed-point matrices back to _W fraction bits, rounded."""
    return (P + (1 << (_W - 1))) >> _W


def expm(M: np.ndarray) -> np.ndarray:
    """The matrix exponential: scaling and squaring of a Taylor series, in integers with _W
    fraction bits (Python's integers: the same on every machine), rounded once to doubles."""
    M = np.asarray(M, dtype=float)
    if not np.all(np.isfinite(M)):
        raise ValueError("exact: matrix entries must be finite")
    n = M.shape[0]
    norm = float(np.max(np.sum(np.abs(M), axis=1))) if M.size else 0.0
    s = max(0, int(np.ceil(np.log2(norm))) + 1) if norm > 0 else 0  # ||M / 2^s|| <= 1/2
    A = _fixed(np.ldexp(M, -s))
    one = np.diag([1 << _W] * n).astype(object)
    K, term = 1, 0.5  # terms until (1/2)^K / K! < 2^-(_W + 8)
    while term >= 2.0 ** -(_W + 8):
        K += 1
        term *= 0.5 / K
    T = one.copy()
    for k in range(K, 0, -1):  # Horner: T = I + A T / k
        T = one + (_rescale(A @ T) + k // 2) // k
    for _ in range(s):
        T = _rescale(T @ T)
    return np.array([_to_float(int(t), -_W) for t in T.flat], dtype=float).reshape(M.shape)


def solve(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """x with A x = B (A square and non-singular), rounded from PREC bits."""
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    with mpmath.workprec(PREC):
        return _np(_mp_solve(_mp(A), _mp(B.reshape(B.shape[0], -1))), B.shape)


def inv(A: np.ndarray) -> np.ndarray:
    return solve(A, np.eye(np.asarray(A).shape[0]))


def lstsq_sym(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """The least-norm least-squares solution of A x = B for a symmetric A (a KKT system):
    through A's eigen-decomposition at PREC bits, eigenvalues below machine epsilon times the
    order times the largest counting as 0 (numpy's ``lstsq`` rule); rounded once."""
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    if A.shape[0] != A.shape[1] or not np.array_equal(A, A.T):
        raise ValueError("lstsq_sym: the matrix must be square and symmetric")
    return _lstsq_sym(A.shape, A.tobytes(), B.shape, B.tobytes()).copy()


@functools.lru_cache(maxsize=256)
def _lstsq_sym(a_shape, a_bytes: bytes, b_shape, b_bytes: bytes) -> np.ndarray:
    """Memoized on the operands' bytes: a bumpless start's gains are asked for at every run of
    the same controller, and the eigen-decomposition at PREC bits takes 0.1 s."""
    A = np.frombuffer(a_bytes).reshape(a_shape)
    B = np.frombuffer(b_bytes).reshape(b_shape)
    rcond = np.finfo(float).eps * A.shape[0]
    with mpmath.workprec(PREC):
        ev, Q = mpmath.eigsy(_mp(A))
        top = max((abs(e) for e in ev), default=mpmath.mpf(0))
        Einv = mpmath.diag([1 / e if abs(e) > rcond * top else 0 for e in ev])
        x = Q * Einv * Q.T * _mp(B.reshape(B.shape[0], -1))
        return _np(x, B.shape)


def _mp_solve(A: mpmath.matrix, B: mpmath.matrix) -> mpmath.matrix:
    try:
        return mpmath.inverse(A) * B  # at PREC bits the inverse's error is far below a double's
    except ZeroDivisionError:
        raise np.linalg.LinAlgError("singular matrix") from None


def _float_dare(A, B, Q, R, S):
    return scipy.linalg.solve_discrete_are(A, B, Q, R, s=S)


def dare(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, S: np.ndarray | None = None) -> np.ndarray:
    """The stabilising solution X of X = A'XA - (A'XB + S)(R + B'XB)^-1 (B'XA + S') + Q.

    scipy's double-precision solution starts Newton's method (Hewer's iteration), with the
    residual of the equation computed at PREC bits and each correction dX from the Stein
    equation of the current closed loop, Ac' dX Ac - dX + res = 0, in double precision: the
    iteration is a contraction whose fixed point is the PREC-bit solution, whatever errors the
    double-precision kernels make on the way; the result is rounded once. It stops when dX is
    below 2^(10 - PREC) of X, or, where it stalls (shrinks by less than 2^10 in a step), below
    that times the Stein equation's conditioning 1 / (1 - rho(Ac)^2): a loop sampled fast
    against its time constants (rho(Ac) = 0.99993 for the thesis plant at 0.1 ms) resolves X
    to no more than that at PREC bits.

    References
    ----------
    G. A. Hewer, "An iterative technique for the computation of the steady state gains for
    the discrete optimal regulator", IEEE TAC 16 (1971).
    """
    A, B, Q, R = (np.asarray(m, dtype=float) for m in (A, B, Q, R))
    S = np.zeros(B.shape) if S is None else np.asarray(S, dtype=float)
    X0 = _float_dare(A, B, Q, R, S)
    X0 = (X0 + X0.T) / 2  # X is symmetric; the iteration corrects only its symmetric part
    with mpmath.workprec(PREC):
        a, b, q, r, s, X = _mp(A), _mp(B), _mp(Q), _mp(R), _mp(S), _mp(X0)
        tol, prev = 2.0 ** (10 - PREC), math.inf
        for _ in range(_MAX_NEWTON):
            K = _mp_solve(r + b.T * X * b, b.T * X * a + s.T)
            res = a.T * X * a - (a.T * X * b + s) * K + q - X
            Ac = _np(a - b * K, A.shape)
            dX = scipy.linalg.solve_discrete_lyapunov(Ac.T, _np((res + res.T) / 2, Q.shape))
            X = X + _mp((dX + dX.T) / 2)
            Xf = _np(X, Q.shape)
            step = np.max(np.abs(dX)) / np.max(np.abs(Xf))
            if step <= tol:
                return Xf
            if step > prev * 2.0**-10 and step <= tol / (1.0 - np.max(np.abs(np.linalg.eigvals(Ac))) ** 2):
                return Xf
            prev = step
    raise np.linalg.LinAlgError("the Riccati iteration did not converge")


def polyroots(coeffs) -> np.ndarray:
    """The roots of the polynomial with ``coeffs`` (highest power first), at PREC bits, rounded
    to complex doubles and sorted by (real, imaginary) part."""
    c = [float(x) for x in np.trim_zeros(np.asarray(coeffs, dtype=float), "f")]
    with mpmath.workprec(PREC):
        r = mpmath.polyroots([mpmath.mpf(x) for x in c[::-1]], maxsteps=200, extraprec=2 * PREC, asc=True)
        out = np.array([complex(float(mpmath.re(z)), float(mpmath.im(z))) for z in np.atleast_1d(r)])
    return out[np.lexsort((out.imag, out.real))]


def charpoly(A: np.ndarray) -> np.ndarray:
    """Coefficients of det(sI - A), highest power first (numpy's ``poly``), exact: the
    Faddeev-LeVerrier recursion in rational arithmetic, rounded once."""
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    F = [[Fraction(float(x)) for x in row] for row in A]
    M = [[Fraction(int(i == j)) for j in range(n)] for i in range(n)]
    c = [Fraction(1)]
    for k in range(1, n + 1):
        AM = [[sum(F[i][m] * M[m][j] for m in range(n)) for j in range(n)] for i in range(n)]
        ck = -sum(AM[i][i] for i in range(n)) / k
        c.append(ck)
        M = [[AM[i][j] + (ck if i == j else 0) for j in range(n)] for i in range(n)]
    return np.array([float(x) for x in c])
