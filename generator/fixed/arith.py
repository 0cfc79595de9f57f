"""The fixed-point arithmetic of the generated controllers, written down once.

Signals are words of ``word`` bits (int32, or int16 for 16-bit MCUs); each variable v has its
own binary point: real value = V / 2^f_v. Qm.n names a format with n = f_v fraction bits and
m = word - 1 - n integer bits besides the sign (m may be negative, n may exceed word - 1).

One assignment target := clamp?(sum_j c_j v_j) is computed as

1. integer coefficients C_j = round(c_j 2^(F - f_j)): each product C_j V_j is exact and lands on
   the common accumulator binary point F;
2. acc = sum_j C_j V_j, exact in the accumulator (int64; int32 for 16-bit words): the plan proves
   sum_j |C_j| 2^(word-1) + rounding constant fits, so no partial sum can overflow whatever the
   word values are;
3. one rounding: with s = F - f_target > 0, acc = (acc + 2^(s-1)) >> s (add half an LSB of the
   target, arithmetic shift right, i.e. floor: exact halves round up, towards +inf);
   s = 0 leaves acc; s < 0 multiplies by 2^-s, proven not to overflow;
4. saturate to the target's word, then, for a clamped target (the controller output), to its
   integer limits.

Nothing else rounds. The bit-true model (:mod:`ctrlgen.fixed.bittrue`) runs exactly these steps on
Python integers; the C templates print them with the plan's integers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction


@dataclass(frozen=True)
class Arith:
    """Word, accumulator and coefficient widths of one word-length option."""

    word: int
    acc: int
    coef: int

    @property
    def ctype(self) -> str:
        return f"int{self.word}_t"

    @property
    def acctype(self) -> str:
        return f"int{self.acc}_t"

    @property
    def coeftype(self) -> str:
        return f"int{self.coef}_t"

    @property
    def word_min(self) -> int:
        return -(1 << (self.word - 1))

    @property
    def word_max(self) -> int:
        return (1 << (self.word - 1)) - 1

    @property
    def acc_max(self) -> int:
        return (1 << (self.acc - 1)) - 1

    @property
    def coef_max(self) -> int:
        """Largest coefficient magnitude (symmetric range: -coef_max .. coef_max)."""
        return (1 << (self.coef - 1)) - 1


ARITH = {32: Arith(word=32, acc=64, coef=32), 16: Arith(word=16, acc=32, coef=16)}
WORDS = range(12, 33)
"""Word lengths the planner analyses; the generated C exists for 16 and 32 (``ARITH``)."""


def arith_for(word: int) -> Arith:
    """The arithmetic of ``word``-bit words: a double-width accumulator, word-width coefficients
    (for 16 and 32 exactly the generated C's int32/int64 and int16/int32)."""
    if word in ARITH:
        return ARITH[word]
    if word not in WORDS:
        raise ValueError(f"word length {word} outside {WORDS.start}..{WORDS.stop - 1}")
    return Arith(word=word, acc=2 * word, coef=word)


@dataclass(frozen=True)
class Format:
    """A signal format: ``word`` bits, ``frac`` fraction bits. A raw converter word ([io]) has
    a ``scale`` (counts per unit) and a ``zero`` (the integer of 0): real = (integer - zero) /
    (scale 2^frac). An ADC word is the converter's count times 2^frac (an exact left shift on
    entry, so that it spans the word), ``span`` its largest magnitude; a DAC code has frac 0."""

    word: int
    frac: int
    scale: float = 1.0
    zero: float = 0.0
    span: int = 0
    """Largest |integer| the variable takes (an ADC's words, clamped on entry); 0: any word."""

    @property
    def raw(self) -> bool:
        return self.scale != 1.0 or self.zero != 0

    @property
    def int_bits(self) -> int:
        return self.word - 1 - self.frac

    @property
    def q(self) -> str:
        return f"Q{self.int_bits}.{self.frac}"

    @property
    def lsb(self) -> float:
        return 2.0**-self.frac / self.scale

    @property
    def quantum(self) -> float:
        """The step of the values the variable takes: one count of a raw word, else the LSB."""
        return 1.0 / self.scale if self.raw else self.lsb

    @property
    def max_real(self) -> float:
        return ((1 << (self.word - 1)) - 1 - math.ceil(abs(self.zero))) * self.lsb

    def to_int(self, x: float) -> int:
        """Nearest integer (halves up), saturated to the word: the conversion into the format.

        x 2^frac is exact in binary floating point, and so is its fractional part below 2^52
        (floor(y + 0.5) would not be: 0.49999999999999994 + 0.5 rounds to 1); beyond 2^52
        the value saturates anyway. A raw word: the converter's count (:func:`raw_count`)
        times 2^frac.
        """
        if self.raw:
            return saturate(raw_count(x, self.scale, self.zero * 2.0**-self.frac, self.word) << self.frac, self.word)[0]
        if math.isnan(x):
            raise ValueError("cannot convert NaN to fixed point")
        if abs(x) >= math.ldexp(1.0, 52 - self.frac):  # before ldexp, which could overflow
            return saturate(1 << 62 if x > 0 else -(1 << 62), self.word)[0]
        y = math.ldexp(x, self.frac)
        if abs(y) >= 2.0**52:
            return saturate(1 << 62 if y > 0 else -(1 << 62), self.word)[0]
        f = math.floor(y)
        return saturate(f + (1 if y - f >= 0.5 else 0), self.word)[0]

    def to_real(self, v: int) -> float:
        return math.ldexp((v - self.zero) / self.scale, -self.frac) if self.raw else v * 2.0**-self.frac


def raw_count(x: float, scale: float, zero: float, word: int) -> int:
    """A converter's count of the real x: x scale + zero (two float operations, as the SIL
    harness forms them), nearest with halves up, saturated to the word."""
    if math.isnan(x):
        raise ValueError("cannot convert NaN to fixed point")
    y = x * scale + zero
    if not abs(y) < 2.0**52:
        return saturate(1 << 62 if y > 0 else -(1 << 62), word)[0]
    f = math.floor(y)
    return saturate(f + (1 if y - f >= 0.5 else 0), word)[0]


def round_half_up(x: Fraction | float) -> int:
    """floor(x + 1/2)."""
    q = Fraction(x) + Fraction(1, 2)
    return q.numerator // q.denominator


def saturate(v: int, word: int) -> tuple[int, bool]:
    """(v limited to the signed ``word``-bit range, whether it was limited)."""
    lo, hi = -(1 << (word - 1)), (1 << (word - 1)) - 1
    if v < lo:
        return lo, True
    if v > hi:
        return hi, True
    return v, False


def rescale(acc: int, shift: int) -> int:
    """Step 3: round-half-up right shift for shift > 0, exact left shift for shift < 0."""
    if shift > 0:
        return (acc + (1 << (shift - 1))) >> shift
    return acc << -shift


def quantize_coefficient(c: float, frac: int) -> int:
    """round(c 2^frac), halves away from zero (coefficients are symmetric in sign)."""
    x = Fraction(c) * (1 << frac) if frac >= 0 else Fraction(c) / (1 << -frac)
    n = round_half_up(abs(x))
    return n if c >= 0 else -n
