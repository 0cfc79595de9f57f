"""Error bounds of a planned loop: what each rounding and each coefficient's quantization can
move u and the plant outputs by.

The rounding errors (half an LSB of each rounded target, the quantization of each input) are
bounded inputs of the quantized closed loop; its l1 gains from them bound |integer controller -
float controller with the same coefficients|. The coefficients' quantization is bounded by the
l1 norm of the difference between the quantized and the ideal closed loops, from the declared
signals. Both are per output, and the rounding bound splits into its sources.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass

import numpy as np

from ctrlgen.config_sections import SignalsConfig
from ctrlgen.fixed.arith import Format
from ctrlgen.fixed.l1 import l1_gains
from ctrlgen.fixed.linear import LoopModel, error_inputs
from ctrlgen.fixed.scaling import PlannedAssign
from ctrlgen.realization.program import Program


@dataclass(frozen=True)
class ErrorBound(Mapping):
    """A bound (real units) on the difference of two closed loops on u and on every plant
    output y1 .. yp; read by name too (``b["u"]``, ``b["y2"]``)."""

    u: float
    y: tuple[float, ...]

    def _names(self) -> tuple[str, ...]:
        return ("u",) + tuple(f"y{i + 1}" for i in range(len(self.y)))

    def __getitem__(self, name: str) -> float:
        if name == "u":
            return self.u
        if name in self._names():
            return self.y[int(name[1:]) - 1]
        raise KeyError(name)

    def __iter__(self) -> Iterator[str]:
        return iter(self._names())

    def __len__(self) -> int:
        return 1 + len(self.y)

    def to_json(self) -> dict[str, float]:
        return dict(self.items())


def signal_weights(model: LoopModel, bounds: SignalsConfig) -> np.ndarray:
    w = np.zeros(len(model.inputs))
    for k, name in enumerate(model.inputs):
        if name == "r":
            w[k] = bounds.r_max
        elif name == "d":
            w[k] = bounds.d_max
        elif name.startswith("n_"):
            w[k] = bounds.n_max
    return w


def error_weights(p: Program, model: LoopModel, formats: dict[str, Format], assigns: tuple[PlannedAssign, ...]) -> np.ndarray:
    e = np.zeros(len(model.inputs))
    exact = {a.target: a.exact for a in assigns}
    # (a converter zero count rounded on the accumulator adds a constant below 2^-shift LSB)
    extra = {a.target: a.offset_error for a in assigns}
    for name in error_inputs(p):
        var = name[2:]
        if name.startswith("q_"):
            e[model.inp(name)] = 0.5 * formats[var].quantum
        elif not exact[var]:
            e[model.inp(name)] = (0.5 + extra.get(var, 0.0)) * formats[var].lsb
    return e


def difference_l1(q: LoopModel, i: LoopModel) -> np.ndarray:
    """l1 gains of (quantized loop - ideal loop) from every input (same input order)."""
    nq, ni = q.A.shape[0], i.A.shape[0]
    A = np.zeros((nq + ni, nq + ni))
    A[:nq, :nq], A[nq:, nq:] = q.A, i.A
    B = np.vstack([q.B, i.B])
    C = np.hstack([q.C, -i.C])
    return l1_gains(A, B, C, q.D - i.D)


def error_bounds(
    q: LoopModel, ideal: LoopModel, Gq: np.ndarray, E: np.ndarray, W: np.ndarray, u_var: str, outputs: list[str]
) -> tuple[ErrorBound, ErrorBound]:
    """(rounding bound, coefficient-quantization bound) on u and every plant output (y1, y2,
    ...): the l1 gains of the quantized loop ``q`` (``Gq``) from the rounding errors ``E``, and
    those of q - ideal from the declared signals ``W``."""
    rows = [q.out(u_var)] + [q.out(y) for y in outputs]
    Gd = difference_l1(q, ideal)
    rounding = [float(Gq[k] @ E) for k in rows]
    coefficient = [float(Gd[k] @ W) for k in rows]
    return ErrorBound(rounding[0], tuple(rounding[1:])), ErrorBound(coefficient[0], tuple(coefficient[1:]))


def bound_sources(q: LoopModel, Gq: np.ndarray, E: np.ndarray, tracked: str) -> tuple[tuple[str, float], ...]:
    """Each rounding source's part of the rounding bound on the tracked output (its l1 gain
    times its half LSB), nonzero parts only, largest first."""
    row = Gq[q.out(f"plant_{tracked}")] * E
    return tuple(sorted(((q.inputs[k], float(row[k])) for k in np.flatnonzero(row > 0)), key=lambda kv: -kv[1]))
