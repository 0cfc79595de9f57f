"""l1 sums of slowly decaying responses in a time that does not grow with their length.

A loop sampled fast against its own time constants (a 20 kHz current loop, a 50 kHz converter)
has impulse responses h_m = C A^m B that take millions of samples to decay. After the first
:data:`DENSE_STEPS` samples (summed one by one, :func:`ctrlgen.fixed.l1.l1_gains`) the sum goes
on in blocks of 2^q samples, the blocks doubling (2^14, 2^15, ...: the tail check of
``l1_gains`` after each), each block summed in closed form where its sign is proven constant:

* in a block from the state y, h_j = c A^j y (j < K = 2^q) and |h_j - h_0| <= sum_{i<j} |c A^i z|
  <= j ||P^-1/2 c|| ||z||_P with z = (A - I) y (the contraction of ``l1.contraction``:
  ||A x||_P <= ||x||_P); so |h_0| > (K - 1) ||P^-1/2 c|| ||z||_P proves every h_j of the block
  has the sign of h_0, and then sum_j |h_j| = |c S_q y| with S_q = sum_{j<K} A^j (doubling:
  S_{q+1} = S_q + A^(2^q) S_q);
* a block where that fails is halved (its second half starts in A^(K/2) y), down to blocks of
  2^8 samples, which are summed sample by sample.

A response changes sign a number of times set by the continuous loop, not by its period, so
the work grows with the logarithm of the response's length. The closed-form sums carry their
own floating-point error bound, 8 (q + n) eps |C| M_q |y| with M_q >= sum_{j<K} |A^j|
elementwise (doubled like S_q), added to the sum (first order in eps: every product and sum
of the doubling and of the product with y is covered by it).
"""

from __future__ import annotations

import numpy as np

DENSE_STEPS = 2**14
"""Samples summed one by one before the blocks (every thesis sum ends before it)."""
DENSE_LEVEL = 8
"""Blocks of 2^8 samples are summed sample by sample."""
MAX_LEVEL = 40
"""The last block ends before 2^41 samples (beyond: not converged)."""
MAX_OPEN = 256
"""Blocks whose sign is not proven, at most, before the rest is summed sample by sample."""
EPS = np.finfo(float).eps


class Powers:
    """A^(2^q), C S_q, |C| M_q and C [I; A; ..; A^255] for the blocks, made as they are needed."""

    def __init__(self, A: np.ndarray, C: np.ndarray):
        n = A.shape[0]
        self.A, self.C, self.n = A, C, n
        self.apow = [A]  # A^(2^q)
        self.S = [np.eye(n)]  # S_q
        self.M = [np.eye(n)]  # M_q
        rows = [C]
        for _ in range(2**DENSE_LEVEL - 1):
            rows.append(rows[-1] @ A)
        self.dense = np.vstack(rows)

    def level(self, q: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A^(2^q), S_q, M_q)."""
        while len(self.S) <= q:
            k = len(self.S) - 1
            a = self.apow[k]
            self.S.append(self.S[k] + a @ self.S[k])
            self.M.append(self.M[k] + np.abs(a) @ self.M[k])
            self.apow.append(a @ a)
        return self.apow[q], self.S[q], self.M[q]


def _spread(pw: Powers, Lt_AmI: np.ndarray, cnorm: np.ndarray, Ys: np.ndarray, k: float) -> np.ndarray:
    """Bounds of max_{j<=k} |h_j - h_0| for blocks from the states Ys, by Newton's forward
    differences: h_j - h_0 = j D1 + C(j, 2) D2 + R with D_r = c (A - I)^r y and
    |R| <= C(j, 3) ||P^-1/2 c|| ||(A - I)^3 y||_P (three nested sums of |c A^i w| <=
    ||P^-1/2 c|| ||w||_P)."""
    AmI = pw.A - np.eye(pw.n)
    Z1 = AmI @ Ys
    Z2 = AmI @ Z1
    z3 = np.linalg.norm(Lt_AmI @ Z2, axis=1)
    c2, c3 = k * (k - 1.0) / 2.0, k * (k - 1.0) * (k - 2.0) / 6.0
    out = k * np.abs(pw.C @ Z1) + c2 * np.abs(pw.C @ Z2) + c3 * cnorm[None, :, None] * z3[:, None, :]
    return out * (1.0 + 1e-9)


def block_sums(pw: Powers, Lt_AmI: np.ndarray, cnorm: np.ndarray, Y: np.ndarray, q: int, ref: np.ndarray) -> np.ndarray:
    """Upper bounds of sum_{j<2^q} |C A^j Y| (outputs x inputs) for the state Y at the block's
    start (states x inputs); ``Lt_AmI`` = Lc' (A - I) with P = Lc Lc', ``cnorm`` the
    ||P^-1/2 c|| of the outputs, ``ref`` the sums so far of each output (the largest over the
    inputs)."""
    p, m = pw.C.shape[0], Y.shape[1]
    total = np.zeros((p, m))
    Ys, need = Y[None], np.ones((1, p, m), dtype=bool)
    # halve while at most MAX_OPEN blocks are left (a response oscillating over many samples
    # needs blocks too short for the sign proof: those are summed sample by sample at once)
    while Ys.shape[0] and q > DENSE_LEVEL and Ys.shape[0] <= MAX_OPEN:
        _, S, M = pw.level(q)
        H0 = pw.C @ Ys
        err = 8.0 * (q + pw.n) * EPS * ((np.abs(pw.C) @ M) @ np.abs(Ys))
        spread = _spread(pw, Lt_AmI, cnorm, Ys, 2.0**q - 1.0)
        sure = need & (np.abs(H0) > spread + err)
        total += np.where(sure, np.abs(pw.C @ S @ Ys) + err, 0.0).sum(axis=0)
        need &= ~sure
        # what stays below a 1e-12-th of its row's sum so far in every sample is added whole
        whole = 2.0**q * (np.abs(H0) + spread + err)
        small = need & (whole <= 1e-12 * ref[None, :, None])
        total += np.where(small, whole, 0.0).sum(axis=0)
        need &= ~small
        keep = need.any(axis=(1, 2))
        Ys, need = Ys[keep], need[keep]
        q -= 1
        Ys = np.concatenate([Ys, pw.level(q)[0] @ Ys])
        need = np.concatenate([need, need])
    return total + _dense_sums(pw, Ys, need, q)


def _dense_sums(pw: Powers, Ys: np.ndarray, need: np.ndarray, q: int) -> np.ndarray:
    """sum_{j<2^q} |C A^j y| of the entries ``need`` of the blocks from the states ``Ys``,
    sample by sample: each block as 2^(q-8) blocks of 2^8 samples, 64 of them at a time."""
    p, m = pw.C.shape[0], Ys.shape[2]
    total = np.zeros((p, m))
    if not Ys.shape[0]:
        return total
    step = pw.level(DENSE_LEVEL)[0]
    starts = [Ys]
    for _ in range(2 ** max(0, q - DENSE_LEVEL) - 1):
        starts.append(step @ starts[-1])
    Ys = np.concatenate(starts)
    need = np.concatenate([need] * len(starts))
    for lo in range(0, Ys.shape[0], 64):
        H = np.abs(pw.dense @ Ys[lo : lo + 64]).reshape(-1, 2**DENSE_LEVEL, p, m).sum(axis=1)
        total += (H * need[lo : lo + 64]).sum(axis=0)
    return total


def sum_on(A, C, Lc, cnorm, rho, X, G, m, rel_tol):
    """Continue the sums G (of the first m samples; X = A^m B) in doubling blocks until the
    proven tail is below ``rel_tol`` G (or 1e-15); returns G + tail, or None if the last block
    (:data:`MAX_LEVEL`) ends first."""
    pw = Powers(A, C)
    Lt_AmI = Lc.T @ (A - np.eye(A.shape[0]))
    q = int(np.log2(m))
    while q <= MAX_LEVEL:
        G = G + block_sums(pw, Lt_AmI, cnorm, X, q, G.max(axis=1))
        X = pw.level(q)[0] @ X
        tail = np.outer(cnorm, np.linalg.norm(Lc.T @ X, axis=0)) / (1.0 - rho)
        if np.all(tail <= np.maximum(rel_tol * G, 1e-15)):
            return G + tail
        q += 1
    return None
