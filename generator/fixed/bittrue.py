"""Bit-true model: the plan's integer program run exactly on Python integers.

Every partial sum is checked against the accumulator's range (Python integers do not
overflow, so an out-of-range value is a bug in the plan, and raises
:class:`AccumulatorOverflow`). Saturations to a word and engagements of the output limits are
counted per variable (for a limited target, a value beyond the limits counts as the latter,
even if it also left the word). Semantics: :mod:`ctrlgen.fixed.arith`.
"""

from __future__ import annotations

import numpy as np

from ctrlgen.fixed.arith import Format, raw_count, saturate
from ctrlgen.fixed.plan import Plan


class AccumulatorOverflow(ArithmeticError):
    """A partial sum left the accumulator's range: the plan's proof is wrong."""


class BitTrue:
    """The integer controller of ``plan``.

    ``step_int(inputs)`` takes and returns integers; ``step(r, y)`` converts real inputs with
    :meth:`Format.to_int` (nearest, halves up, saturated) and returns the real value of the
    output "u", like the C wrapper of the SIL.
    """

    def __init__(self, plan: Plan):
        self.plan = plan
        p = plan.program
        self.names = list(p.variables)
        index = {v: k for k, v in enumerate(self.names)}
        self.inputs = [index[v] for v in p.inputs]
        self.states = [index[s] for s in p.states]
        self.nexts = [index[p.next_of(s)] for s in p.states]
        a = plan.arith
        self.word, self.acc_lo, self.acc_hi = a.word, -(1 << (a.acc - 1)), (1 << (a.acc - 1)) - 1
        self.ops = [
            (
                index[pa.target],
                tuple((t.coef, index[t.var]) for t in pa.terms),
                pa.shift,
                pa.clamp,
                (index[pa.residue], index[p.next_of(pa.residue)]) if pa.residue else None,
                pa.offset,
            )
            for pa in plan.assigns
        ]
        self.in_formats = [plan.formats[v] for v in p.inputs]
        # [io]: an ADC count is clamped to the converter's words and shifted into its format
        raw = p.raw_words
        self.entry = [(raw[v].words, plan.formats[v].frac) if v in raw else None for v in p.inputs]
        self.outputs = {f: index[v] for f, v in p.outputs}
        self.u_frac = plan.formats[plan.u_var].frac
        self.saturations = {v: 0 for v in self.names}
        self.clamps = {v: 0 for v in self.names}
        self.peak = np.zeros(len(self.names), dtype=np.int64)
        # [io]: a converter word's peak is its distance from the zero count (at most half a
        # code more than the real value's, for a real zero code)
        self.zeros = np.array([int(plan.formats[v].zero) for v in self.names], dtype=np.int64)
        self.reset()

    def reset(self) -> None:
        self.v = [0] * len(self.names)

    def state_ints(self) -> list[int]:
        return [self.v[k] for k in self.states]

    def step_int(self, inputs: list[int]) -> list[int]:
        """One step; returns all variable values (states already advanced)."""
        v = self.v
        w = self.word
        for k, x, entry in zip(self.inputs, inputs, self.entry):
            v[k] = x if entry is None else max(entry[0][0], min(entry[0][1], x)) << entry[1]
        lo, hi = self.acc_lo, self.acc_hi
        for target, terms, shift, clamp, residue, offset in self.ops:
            acc = 0
            for c, j in terms:
                acc += c * v[j]
                if acc < lo or acc > hi:
                    raise AccumulatorOverflow(f"{self.names[target]}: partial sum {acc} outside int{self.plan.arith.acc}")
            if residue is not None:
                # rounding-error feedback: add the last step's residue before rounding
                acc += v[residue[0]]
                if acc < lo or acc > hi:
                    raise AccumulatorOverflow(f"{self.names[target]}: residue overflows the accumulator")
                before = acc
            acc += offset  # [io]: the converters' zero counts (0 otherwise)
            if shift > 0:
                acc += 1 << (shift - 1)
                if acc < lo or acc > hi:
                    raise AccumulatorOverflow(f"{self.names[target]}: rounding constant overflows")
                acc >>= shift
            elif shift < 0:
                acc <<= -shift
                if acc < lo or acc > hi:
                    raise AccumulatorOverflow(f"{self.names[target]}: left shift overflows")
            acc, sat = saturate(acc, w)
            if clamp is not None:
                # the limits lie inside the word, so saturating first changes nothing: a value
                # beyond them counts as an engagement of the limits, not as a saturation
                if acc < clamp[0]:
                    acc = clamp[0]
                    self.clamps[self.names[target]] += 1
                elif acc > clamp[1]:
                    acc = clamp[1]
                    self.clamps[self.names[target]] += 1
            elif sat:
                self.saturations[self.names[target]] += 1
            v[target] = acc
            if residue is not None:
                # what the rounding dropped, saturated to the word: before - acc 2^shift
                v[residue[1]] = saturate(before - acc * (1 << shift), w)[0]
        values = list(v)
        np.maximum(self.peak, np.abs(np.array(values, dtype=np.int64) - self.zeros), out=self.peak)
        for s, n in zip(self.states, self.nexts):
            v[s] = v[n]
        return values

    def step(self, r: float, y) -> float:
        meas = np.atleast_1d(np.asarray(y, dtype=float))
        ints = [struct_int(f, x) for f, x in zip(self.in_formats, [float(r), *meas])]
        self.last = self.step_int(ints)
        return self.plan.formats[self.plan.u_var].to_real(self.last[self.outputs["u"]])

    def peaks_real(self) -> dict[str, float]:
        """Largest |value| seen per variable, in real units."""
        return {v: float(self.peak[k]) * self.plan.formats[v].lsb for k, v in enumerate(self.names)}


def struct_int(f: Format, x: float) -> int:
    """The integer of the in struct for the real input x: its format's, or the ADC count of a
    raw word (before the entry shift), as the SIL harness converts."""
    return raw_count(x, f.scale, f.zero * 2.0**-f.frac, f.word) if f.raw else f.to_int(x)


def ramp_value(u_start: int, du: int, j: int, dac_updates: int, word: int, limits: tuple[int, int]) -> int:
    """The PFOH's <prefix>_ramp(out, j), bit-true: the midpoint staircase
    clamp(sat(u_start + floor((2 min(j, M - 1) + 1) du / 2)), u_min, u_max)."""
    slot = min(j, dac_updates - 1)
    v = saturate(u_start + (((2 * slot + 1) * du) >> 1), word)[0]
    return max(limits[0], min(limits[1], v))
