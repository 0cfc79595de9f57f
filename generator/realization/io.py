"""Converter words at the controller's boundary ([io]): ADC counts in, DAC codes out.

The program stays in real units; its measured inputs become raw words (real = (counts -
zero) / counts_per_unit), and each output that is a value of u, or its ramp increment,
gets one more assignment, ``<field>_code := 1.0 * <var>``, a raw word of the DAC (real =
(code - zero) / codes_per_unit). The plan gives these words frac 0 and their scale, so the
scaling is absorbed by the integer coefficients of the terms that read the counts, and the
DAC code is one more rounding inside the proven arithmetic (and its error bound); the plant
input of the loop model is the real value of the code.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from ctrlgen.realization.program import Assign, Program, Term

HELD_U = ("u", "u_start")  # output fields that are values of u (limited to the DAC's codes)


@dataclass(frozen=True)
class RawWord:
    """A variable that is a converter word: real = (integer - zero) / scale; ``limits``: the
    codes it is clamped to (the DAC's), None for an ADC word or the ramp increment."""

    var: str
    scale: float
    zero: float
    words: tuple[int, int] | None
    """The converter's lowest and highest word (None: a difference of codes, any word)."""
    limits: tuple[int, int] | None = None
    key: str = "io"
    """The config key of this word's converter (for messages)."""


def with_io(p: Program, io, tracked: int, where: str = "io") -> Program:
    """``p`` with its measured inputs read as ADC counts and its u outputs written as DAC codes
    (``io``: a :class:`ctrlgen.config.IOConfig`; ``tracked``: the plant row that ``y`` reads)."""
    counts = io.counts(max(tracked + 1, len(p.measures)))
    lo, hi, zero = io.adc_range()
    raw = []
    for m in p.measures:
        row = tracked if m == "y" else int(m[1:]) - 1
        raw.append(RawWord(m, counts[row], zero, (lo, hi), None, f"{where}.counts_per_unit"))
    gain, dzero = io.dac_gain(), io.dac_zero()
    codes = io.dac_range()
    assigns, outputs, desc, to_code = list(p.assigns), [], dict(p.describe), {}
    for field, var in p.outputs:
        code = f"{field}_code"
        held = field in HELD_U
        assigns.append(Assign(code, (Term(1.0, var, "DAC codes per unit"),), comment=f"{code} = {field} as the DAC code"))
        raw.append(
            RawWord(code, gain, dzero if held else 0.0, codes if held else None, codes if held else None, f"{where}.dac_bits")
        )
        desc[code] = f"{field} as the DAC code" if held else f"{field} in DAC codes"
        outputs.append((field, code))
        to_code[var] = code
    hold = tuple(to_code.get(v, v) for v in p.hold)
    measured = set(p.measures)
    same = tuple(x for x in p.same_format if not set(x) & measured)
    return replace(p, assigns=tuple(assigns), outputs=tuple(outputs), hold=hold, describe=desc, same_format=same, raw=tuple(raw))
