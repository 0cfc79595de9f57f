"""The converter words of [io] in the plan (:mod:`ctrlgen.realization.io`): their formats (a
DAC code frac 0; an ADC count shifted left exactly until it spans the word), the DAC codes'
clamp, and the proof, with the plan's own integers, that the words stay inside the converters."""

from __future__ import annotations

from dataclasses import replace

from ctrlgen.errors import PlanError
from ctrlgen.fixed.arith import Arith, Format
from ctrlgen.fixed.scaling import PlannedAssign
from ctrlgen.realization.program import Program


def raw_formats(p: Program, arith: Arith, label: str) -> dict[str, Format]:
    """The formats of the converter words ([io]); each converter's words must fit the word."""
    out = {}
    for w in p.raw:
        if w.words is not None and (w.words[0] < arith.word_min or w.words[1] > arith.word_max):
            key = w.key.replace("counts_per_unit", "adc_bits")
            raise PlanError(f"plan {label}: {key}: the converter's words {w.words[0]}..{w.words[1]} do not fit {arith.ctype}")
        if w.words is not None and w.limits is None:  # an ADC word, shifted left to span the word
            k = arith.word - 1 - max(w.words[1].bit_length(), (-w.words[0] - 1).bit_length())
            out[w.var] = Format(
                word=arith.word, frac=k, scale=w.scale, zero=w.zero * 2**k, span=max(-w.words[0], w.words[1]) << k
            )
        else:
            out[w.var] = Format(word=arith.word, frac=0, scale=w.scale, zero=w.zero)
    return out


def raw_limits(p: Program, assigns: tuple[PlannedAssign, ...]) -> tuple[PlannedAssign, ...]:
    """The DAC codes clamped to the converter's codes."""
    limits = {w.var: w.limits for w in p.raw if w.limits is not None}
    return tuple(replace(a, clamp=limits[a.target]) if a.target in limits else a for a in assigns)


def check_raw_ranges(
    p: Program, formats: dict[str, Format], guaranteed: dict[str, float], bounds: dict[str, float], assigns, label: str
) -> None:
    """The converter words inside the converters' ranges: the ADC counts of the declared
    signals, and the DAC codes of u's limits, computed with the plan's integers (so the code
    clamp never engages)."""
    by_target = {a.target: a for a in assigns}
    for w in p.raw:
        if w.words is None:
            continue
        lo, hi = w.words
        if w.limits is None:
            reach = guaranteed[w.var] * w.scale
            if w.zero + reach > hi or w.zero - reach < lo:
                raise PlanError(
                    f"plan {label}: {w.key}: {w.var} reaches +/-{guaranteed[w.var]:.4g} (+/-{reach:.0f} counts), beyond the converter's {lo}..{hi}"
                )
            continue
        a = by_target[w.var]
        (t,) = a.terms
        f = formats[t.var]
        for u in (bounds.u_min, bounds.u_max):
            code = _ints_of(a, [f.to_int(u)])
            if not lo <= code <= hi:
                key = w.key.replace("dac_bits", "dac_min" if u < 0 else "dac_max")
                raise PlanError(f"plan {label}: {key}: u = {u:g} is code {code}, outside the DAC's {lo}..{hi}")


def _ints_of(a: PlannedAssign, values: list[int]) -> int:
    """One assignment on integers (before any clamp), as the C computes it."""
    acc = sum(t.coef * v for t, v in zip(a.terms, values)) + a.offset
    return (acc + a.round_const) >> a.shift if a.shift > 0 else acc << -a.shift
