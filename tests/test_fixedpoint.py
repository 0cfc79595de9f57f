from fractions import Fraction

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ctrlgen.fixed.arith import Format, quantize_coefficient, rescale, round_half_up, saturate

SETTINGS = settings(max_examples=300, deadline=None, derandomize=True)


@SETTINGS
@given(st.integers(-(2**62), 2**62), st.integers(1, 40))
def test_rescale_is_round_half_up(acc, s):
    assert rescale(acc, s) == round_half_up(Fraction(acc, 2**s))


@SETTINGS
@given(st.integers(-(2**20), 2**20), st.integers(1, 30))
def test_exact_halves_round_towards_plus_infinity(k, s):
    half = 2 ** (s - 1)
    assert rescale(k * 2**s + half, s) == k + 1
    assert rescale(k * 2**s - half, s) == k  # e.g. -2.5 -> -2, 2.5 -> 3
    assert rescale(k * 2**s, s) == k


@SETTINGS
@given(st.integers(-(2**40), 2**40), st.integers(-20, 0))
def test_left_shift_is_exact(acc, s):
    assert rescale(acc, s) == acc * 2 ** (-s)


def test_saturation_at_both_limits_and_the_most_negative_integer():
    for word in (16, 32):
        lo, hi = -(2 ** (word - 1)), 2 ** (word - 1) - 1
        assert saturate(hi + 1, word) == (hi, True)
        assert saturate(lo - 1, word) == (lo, True)
        assert saturate(lo, word) == (lo, False)
        assert saturate(hi, word) == (hi, False)
        assert saturate(-(2**63), word) == (lo, True)


def test_format_conversion():
    f = Format(word=16, frac=13)  # Q2.13
    assert f.q == "Q2.13" and f.max_real == pytest.approx(4 - 2**-13)
    assert f.to_int(0.5 * 2**-13) == 1  # half an LSB rounds up
    assert f.to_int(-0.5 * 2**-13) == 0
    assert f.to_int(-1.5 * 2**-13) == -1
    assert f.to_int(1e9) == 2**15 - 1 and f.to_int(-1e9) == -(2**15)
    assert f.to_int(-4.0) == -(2**15)
    assert Format(32, -3).to_int(20.0) == 3  # a format with LSB 8
    with pytest.raises(ValueError):
        f.to_int(float("nan"))


@SETTINGS
@given(st.floats(-1e3, 1e3, allow_nan=False), st.integers(0, 40))
def test_coefficient_quantization_is_nearest_and_symmetric(c, frac):
    q = quantize_coefficient(c, frac)
    assert abs(Fraction(q, 2**frac) - Fraction(c)) <= Fraction(1, 2 ** (frac + 1))
    assert quantize_coefficient(-c, frac) == -q


def test_conversion_just_below_a_half_rounds_down():
    """floor(x + 0.5) would give 1 here (0.49999999999999994 + 0.5 rounds to 1.0)."""
    f = Format(word=32, frac=0)
    assert f.to_int(0.49999999999999994) == 0
    assert f.to_int(0.5) == 1 and f.to_int(-0.5) == 0 and f.to_int(-0.50000000000000011) == -1


def test_conversion_of_huge_and_infinite_values_saturates():
    f = Format(word=32, frac=29)
    assert f.to_int(1e300) == 2**31 - 1 and f.to_int(-1e300) == -(2**31)
    assert f.to_int(float("inf")) == 2**31 - 1 and f.to_int(float("-inf")) == -(2**31)
