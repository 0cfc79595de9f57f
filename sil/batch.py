"""One controller against many plants at once (numpy over the plants): the float program in
closed loop at the samples, the bit-true replay of recorded integer inputs, and the closed-loop
spectral radius for plant variants.

The per-sample arithmetic is that of ctrlgen.realization.program.run_float (float) and
ctrlgen.fixed.bittrue.BitTrue (integers, here in int64: the plan proves every accumulator fits,
and int64 holds both the 32-bit plans' int64 and the 16-bit plans' int32 accumulators).
"""

from __future__ import annotations

import numpy as np

from ctrlgen.design.plant import Plant
from ctrlgen.design.sampling import pfoh
from ctrlgen.fixed.bittrue import BitTrue
from ctrlgen.fixed.linear import loop_model
from ctrlgen.fixed.plan import Plan
from ctrlgen.realization.program import Program


def hold_gains(plant: Plant, h: float, hold: tuple[str, str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Phi, g_start, g_end) of one period: ZOH when the program's hold variables agree, else
    the PFOH ramp (the same split as ctrlgen.sil.compiled.hold_terms and ctrlgen.fixed.linear.loop_model)."""
    s = pfoh(plant.A, plant.B, h)
    G, G1 = s.Gamma[:, 0], s.Gamma1[:, 0]
    if hold[0] == hold[1]:
        return s.Phi, G, np.zeros(4)
    return s.Phi, G - G1 / h, G1 / h


class LoopRadius:
    """Spectral radius of the closed loop of ``program`` with a plant variant.

    The controller rows of ctrlgen.fixed.linear.loop_model do not depend on the plant (the
    measured outputs are the same positions), so they are built once; per variant only the
    plant block changes.
    """

    def __init__(self, program: Program, plant: Plant):
        self.p = program
        m = loop_model(program, plant)
        self.A0 = m.A.copy()
        Phi, gs, ge = hold_gains(plant, program.h, program.hold)
        # A[:4] = [Phi 0] + gs cs + ge ce: recover the plant-independent rows cs, ce
        self.top = m.A[:4] - np.pad(Phi, ((0, 0), (0, len(program.states))))
        names = m.outputs
        self.cs = m.C[names.index(program.hold[0])]
        self.ce = m.C[names.index(program.hold[1])]

    def __call__(self, plant: Plant) -> float:
        Phi, gs, ge = hold_gains(plant, self.p.h, self.p.hold)
        A = self.A0.copy()
        A[:4] = np.pad(Phi, ((0, 0), (0, len(self.p.states)))) + np.outer(gs, self.cs) + np.outer(ge, self.ce)
        return float(np.abs(np.linalg.eigvals(A)).max())


def _ops(program: Program, coefs=None):
    index = {v: k for k, v in enumerate(program.variables)}
    ops = []
    for n, a in enumerate(program.assigns):
        idx = np.array([index[t.var] for t in a.terms], dtype=int)
        c = np.array([t.coef for t in a.terms]) if coefs is None else np.array(coefs[n], dtype=np.int64)
        ops.append((index[a.target], idx, c))
    return index, ops


def batch_float(program: Program, plants: list[Plant], r: np.ndarray, noise: np.ndarray, w: np.ndarray, measure_both: bool):
    """The float program against N plants at the samples.

    r (K), noise (K x 2), w (N x K x 4): the load's sampled effect per plant. Returns
    y (N x K x 2, plant outputs at the samples) and u (N x K, the output "u").
    """
    N, K = len(plants), len(r)
    p = program
    index, ops = _ops(p)
    gains = [hold_gains(pl, p.h, p.hold) for pl in plants]
    Phi = np.array([g[0] for g in gains])
    gs = np.array([g[1] for g in gains])
    ge = np.array([g[2] for g in gains])
    C = plants[0].C
    v = np.zeros((N, len(index)))
    st = [index[s] for s in p.states]
    nx = [index[p.next_of(s)] for s in p.states]
    ins = [index[i] for i in p.inputs]
    hs, he = index[p.hold[0]], index[p.hold[1]]
    u_idx = index[dict(p.outputs)["u"]]
    clamps = {index[a.target]: a.clamp for a in p.assigns if a.clamp is not None}
    x = np.zeros((N, 4))
    y = np.zeros((N, K, 2))
    u = np.zeros((N, K))
    for k in range(K):
        yk = x @ C.T
        y[:, k] = yk
        meas = yk + noise[k]
        v[:, ins[0]] = r[k]
        if measure_both:
            v[:, ins[1]], v[:, ins[2]] = meas[:, 0], meas[:, 1]
        else:
            v[:, ins[1]] = meas[:, 1]
        for target, idx, c in ops:
            acc = v[:, idx] @ c
            if target in clamps:
                lo, hi = clamps[target]
                np.minimum(np.maximum(acc, lo, out=acc), hi, out=acc)
            v[:, target] = acc
        u[:, k] = v[:, u_idx]
        x = np.einsum("nij,nj->ni", Phi, x) + gs * v[:, hs : hs + 1] + ge * v[:, he : he + 1] + w[:, k]
        v[:, st] = v[:, nx]
    return y, u


def batch_bittrue(plan: Plan, ins: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Replay recorded integer inputs ins (N x K x inputs) through the plan's integer program.

    Returns (outs N x K x outputs, states N x K x states after each step, saturations N,
    limit engagements N), with BitTrue's semantics and counting.
    """
    bt = BitTrue(plan)  # its tables of the program: one reading of the plan for both replays
    ops = [
        (target, np.array([j for _, j in terms], dtype=int), np.array([c for c, _ in terms], dtype=np.int64), *rest)
        for target, terms, *rest in bt.ops
    ]
    entry = [(k, *e) for k, e in enumerate(bt.entry) if e is not None]  # [io]: (input, ADC words, frac)
    N, K, _ = ins.shape
    lo_w, hi_w = -(1 << (plan.word - 1)), (1 << (plan.word - 1)) - 1
    v = np.zeros((N, len(bt.names)), dtype=np.int64)
    ii, st, nx, oo = bt.inputs, bt.states, bt.nexts, list(bt.outputs.values())
    outs = np.zeros((N, K, len(oo)), dtype=np.int64)
    states = np.zeros((N, K, len(st)), dtype=np.int64)
    sats = np.zeros(N, dtype=np.int64)
    clamps = np.zeros(N, dtype=np.int64)
    for k in range(K):
        v[:, ii] = ins[:, k]
        for j, (lo_c, hi_c), frac in entry:
            v[:, ii[j]] = np.minimum(np.maximum(ins[:, k, j], lo_c), hi_c) << frac
        for target, idx, c, shift, clamp, residue, offset in ops:
            acc = v[:, idx] @ c
            if residue is not None:  # rounding-error feedback, as in BitTrue
                acc = acc + v[:, residue[0]]
                before = acc
            acc = acc + offset  # [io]: the converters' zero counts (0 otherwise)
            if shift > 0:
                acc = (acc + (1 << (shift - 1))) >> shift
            elif shift < 0:
                acc = acc << -shift
            mn, mx = acc.min(), acc.max()  # most steps saturate nothing: test once
            sat = None
            if mn < lo_w or mx > hi_w:
                sat = (acc < lo_w) | (acc > hi_w)
                acc = np.minimum(np.maximum(acc, lo_w), hi_w)
                mn, mx = acc.min(), acc.max()
            if clamp is not None:
                if mn < clamp[0] or mx > clamp[1]:
                    clamps += (acc < clamp[0]) | (acc > clamp[1])
                    acc = np.minimum(np.maximum(acc, clamp[0]), clamp[1])
            elif sat is not None:
                sats += sat
            v[:, target] = acc
            if residue is not None:
                v[:, residue[1]] = np.minimum(np.maximum(before - acc * (1 << shift), lo_w), hi_w)
        outs[:, k] = v[:, oo]
        v[:, st] = v[:, nx]
        states[:, k] = v[:, st]
    return outs, states, sats, clamps
