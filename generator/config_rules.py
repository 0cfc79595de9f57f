"""The rules that check one value of a config: numbers in stated ranges, integers, choices,
matrices and the converter words of an [io] table. Each returns the normalised value or raises
:class:`ConfigError` naming ``section.key`` (wording of :mod:`ctrlgen.validate`)."""

from __future__ import annotations

import math
import re
from typing import Any

from ctrlgen.config_sections import IOConfig, SignalsConfig
from ctrlgen.errors import ConfigError
from ctrlgen.validate import as_float, choice, flag, integer, items, number, problem, refuse, table, unknown_key


def in_range(lo: float, hi: float, *, zero: bool = False, inf: bool = False, signed: bool = False):
    """A rule: a finite number in [lo, hi]; ``zero`` also accepts 0, ``inf`` +inf, and
    ``signed`` -x for every accepted x. The ranges are where the designs and the fixed-point
    plan are computed reliably in double precision; the message states them."""
    span = f"[{lo:g}, {hi:g}]"
    if signed:
        span = f"[{-hi:g}, {-lo:g}] or {span}"
    span += " or 0" if zero else ""
    span += " or inf" if inf else ""

    def rule(key: str, value: Any) -> float:
        x = as_float("config", key, value)
        ok = lo <= (abs(x) if signed else x) <= hi or (zero and x == 0.0) or (inf and x == math.inf)
        if not ok:
            raise refuse("config", key, value, f"in {span}")
        return x

    return rule


PERIOD = in_range(1e-5, 10.0)
"""A sampling period (s): 10 us (a 100 kHz loop) to 10 s."""


def integer_rule(key: str, value: Any, lo: int, hi: int) -> int:
    return integer("config", key, value, lo, hi)


def one_of(key: str, value: Any, choices: tuple[str, ...]) -> str:
    return choice("config", key, value, choices)


# C99 keeps 31 significant characters of an external name; the longest suffix ctrlgen adds to
# the base is the word length (up to 3 characters) and "_init_at" (8).
def _bits(key: str, value: Any) -> int:
    return integer_rule(key, value, 2, 31)


def _flag(key: str, value: Any) -> bool:
    return flag("config", key, value)


_COUNTS = in_range(1e-6, 1e12)


def _counts(key: str, value: Any) -> tuple[float, ...]:
    if isinstance(value, list):
        if not value:
            raise ConfigError(f"config: {key} must be a number or a list of numbers (one per measured output)")
        return tuple(_COUNTS(f"{key}[{i}]", x) for i, x in enumerate(value))
    return (_COUNTS(key, value),)


_IO_RULES: dict[str, Any] = {
    "counts_per_unit": _counts,
    "adc_bits": _bits,
    "adc_signed": _flag,
    "dac_bits": _bits,
    "dac_signed": _flag,
    "dac_min": in_range(1e-6, 1e6, zero=True, signed=True),
    "dac_max": in_range(1e-6, 1e6, zero=True, signed=True),
}
_IO_REQUIRED = ("counts_per_unit", "adc_bits", "dac_bits", "dac_min", "dac_max")


def io_config(where: str, body: Any, signals: SignalsConfig, outputs: int) -> IOConfig:
    """Validate an [io] table (``where``: "io" or "controller.NAME.io") against the output
    limits and the plant's measured outputs."""
    if not isinstance(body, dict):
        raise ConfigError(f"config: {where} must be a table")
    values = {}
    for key, value in body.items():
        rule = _IO_RULES.get(key)
        if rule is None:
            raise unknown_key("config", where, key, _IO_RULES)
        values[key] = rule(f"{where}.{key}", value)
    for key in _IO_REQUIRED:
        if key not in values:
            raise ConfigError(f"config: {where}.{key} is required in [{where}] (its keys go together)")
    n = len(values["counts_per_unit"])
    if n not in (1, outputs):
        raise ConfigError(f"config: {where}.counts_per_unit has {n} entries: give one, or one per measured output ({outputs})")
    io = IOConfig(**values)
    if io.dac_min >= io.dac_max:
        raise ConfigError(f"config: {where}.dac_min ({io.dac_min!r}) must be < {where}.dac_max ({io.dac_max!r})")
    if io.dac_min > signals.u_min:
        raise ConfigError(f"config: {where}.dac_min = {io.dac_min!r}: the DAC must cover signals.u_min = {signals.u_min!r}")
    if io.dac_max < signals.u_max:
        raise ConfigError(f"config: {where}.dac_max = {io.dac_max!r}: the DAC must cover signals.u_max = {signals.u_max!r}")
    return io


def _matrix_entry(key: str, value: Any) -> float:
    """A finite number of magnitude at most 1e9 (one far below its matrix's largest is rounding
    noise: the design takes it as 0 and says so, :func:`ctrlgen.design.plant.round_off`)."""
    return number("config", key, value, -1e9, 1e9)


_MATRIX_ENTRY = _matrix_entry


def matrix(key: str, value: Any, *, column: bool = False) -> tuple[tuple[float, ...], ...]:
    """A real matrix: a list of equally long rows of finite numbers (|x| <= 1e9).
    A flat list is one row, or with ``column`` one column."""
    if not isinstance(value, list) or not value:
        raise ConfigError(f"config: {key} must be a non-empty list of rows (a matrix)")
    if not any(isinstance(r, list) for r in value):
        value = [[x] for x in value] if column else [value]
    if not all(isinstance(r, list) and r for r in value):
        raise ConfigError(f"config: {key} must be a list of rows, each a non-empty list of numbers")
    if any(len(r) != len(value[0]) for r in value):
        raise ConfigError(f"config: {key}: rows of different lengths ({', '.join(str(len(r)) for r in value)})")
    return tuple(tuple(_MATRIX_ENTRY(f"{key}[{i}][{j}]", x) for j, x in enumerate(r)) for i, r in enumerate(value))


def shape_of(m: tuple[tuple[float, ...], ...] | None) -> tuple[int, int]:
    return (len(m), len(m[0])) if m else (0, 0)


_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_.-]{0,31}")
_UNIT = re.compile(r"[A-Za-z0-9 ()^./*%+-]{0,24}")


def signal(key: str, value: Any) -> tuple[str, str]:
    """A signal's ``{name = "...", unit = "..."}``: a name of a letter and up to 31 letters,
    digits or ``_.-``; a unit of up to 24 ASCII letters, digits, spaces and ``()^./*%+-``, not
    opening or closing a C comment (both are printed into the C header)."""
    body = table("config", key, value, ("name", "unit"))
    if "name" not in body:
        raise problem("config", key, 'needs a name (and may give a unit): {name = "...", unit = "..."}')
    name, unit = body["name"], body.get("unit", "")
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise refuse("config", f"{key}.name", name, "a letter, then up to 31 letters, digits or _.-")
    if not isinstance(unit, str) or not _UNIT.fullmatch(unit) or "/*" in unit or "*/" in unit:
        raise refuse("config", f"{key}.unit", unit, "up to 24 ASCII letters, digits, spaces or ()^./*%+- (no /* or */)")
    return (name, unit)


def signals(key: str, value: Any) -> tuple[tuple[str, str], ...]:
    """A list of signals (one per measured output)."""
    return tuple(signal(f"{key}[{i}]", v) for i, v in enumerate(items("config", key, value, 64)))
