"""The rules every reader of user input shares: which files are read, and how a value is checked.

A file is read only if it is a regular file (never a named pipe, a device or a folder; a
symbolic link counts as what it points to) of at most a stated size, checked before parsing.
A value is checked by one rule per kind (a finite number in a range, an integer, a choice, a
table of known keys), and a bad one is a :class:`ConfigError` of one line in one wording, the
same from every reader (the config, a scenario file and its ``[effects]``, a campaign):

* a value of the wrong type: ``WHERE: FIELD must be a number, got str 'x'`` (:func:`as_float`);
* a value out of its range: ``WHERE: FIELD = VALUE: must be in [lo, hi]`` (:func:`refuse`);
* a key no rule knows: ``WHERE: FIELD.KEY is not a known key (known: ...)`` (:func:`unknown_key`);
* anything else about a field: ``WHERE: FIELD <what is wrong>`` (:func:`problem`).

``WHERE`` names the file: ``scenario s.toml``, ``campaign c.toml``, ``config``.
"""

from __future__ import annotations

import json
import math
import os
import stat
import tomllib
from pathlib import Path
from typing import Any

from ctrlgen.errors import ConfigError

MAX_INPUT_BYTES = 1 << 20
"""A config, campaign, TOML scenario or analysis result: at most 1 MiB."""
MAX_CSV_BYTES = 64 << 20
"""A CSV scenario: at most 64 MiB (about a million rows)."""


def show(value: Any) -> str:
    """A value for a one-line message (an integer too long to print is described)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**30:
        digits = len(str(abs(value))) if abs(value).bit_length() < 10000 else "over 3000"
        return f"an integer of {digits} digits"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


# ---------------------------------------------------------------------------------------
# Files


def read_bytes(path: str | Path, where: str, limit: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes; ConfigError naming ``where``
    (for example ``campaign c.toml``) otherwise. A named pipe is opened without blocking."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as exc:
        raise ConfigError(f"{where}: cannot read: {exc.strerror}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = (
                "a folder" if stat.S_ISDIR(st.st_mode) else "a named pipe" if stat.S_ISFIFO(st.st_mode) else "a device or socket"
            )
            raise ConfigError(f"{where}: is {kind}, not a regular file")
        if st.st_size > limit:
            raise ConfigError(f"{where}: is {st.st_size} bytes, larger than the limit of {limit} bytes")
        with os.fdopen(fd, "rb", closefd=False) as f:
            data = f.read(limit + 1)
    except OSError as exc:
        raise ConfigError(f"{where}: cannot read: {exc.strerror}") from None
    finally:
        os.close(fd)
    if len(data) > limit:  # grew while read
        raise ConfigError(f"{where}: larger than the limit of {limit} bytes")
    return data


def read_text(path: str | Path, where: str, limit: int = MAX_INPUT_BYTES) -> str:
    data = read_bytes(path, where, limit)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{where}: not UTF-8 text (byte {exc.start})") from None


def parse_toml(text: str, where: str) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{where}: not valid TOML: {str(exc).splitlines()[0]}") from None
    except RecursionError:
        raise ConfigError(f"{where}: arrays or tables nested too deeply") from None
    except ValueError as exc:  # an integer beyond Python's digit limit, say
        raise ConfigError(f"{where}: a number too long to read ({str(exc).split(':')[0]})") from None


def read_toml(path: str | Path, where: str) -> dict:
    return parse_toml(read_text(path, where), where)


def read_json(path: str | Path, where: str, limit: int = MAX_INPUT_BYTES) -> Any:
    text = read_text(path, where, limit)
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{where}: not valid JSON: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{where}: arrays or objects nested too deeply") from None
    except ValueError as exc:  # an integer beyond Python's digit limit
        raise ConfigError(f"{where}: a number too long to read ({str(exc).split(':')[0]})") from None


# ---------------------------------------------------------------------------------------
# Values


def _where(where: str, field: str) -> str:
    if where and field:
        return f"{where}: {field}"
    return f"{where}:" if where else field


def problem(where: str, field: str, what: str) -> ConfigError:
    """The error of a field: ``WHERE: FIELD what`` (``what``: "is missing", "must be a table")."""
    return ConfigError(f"{_where(where, field)} {what}")


def refuse(where: str, field: str, value: Any, must: str) -> ConfigError:
    """The error of a value outside what a field accepts: ``WHERE: FIELD = VALUE: must be MUST``."""
    return ConfigError(f"{_where(where, field)} = {show(value)}: must be {must}")


def unknown_key(where: str, field: str, key: str, known, note: str = "", what: str = "key") -> ConfigError:
    """The error of a key no rule knows: ``WHERE: FIELD.KEY is not a known key (known: ...)``;
    ``note`` qualifies it (" for kind 'pid'"), ``what`` names it if not a key ("section")."""
    name = f"{field}.{key}" if field else key
    return ConfigError(f"{_where(where, name)} is not a known {what}{note} (known: {', '.join(known) or 'none'})")


def number(where: str, field: str, value: Any, lo: float = -math.inf, hi: float = math.inf, *, span: str | None = None) -> float:
    """A finite number in [lo, hi] (``span``: the accepted values in words, if not that)."""
    x = as_float(where, field, value)
    if not (math.isfinite(x) and lo <= x <= hi):
        raise refuse(where, field, value, span or range_text(lo, hi))
    return x


def as_float(where: str, field: str, value: Any) -> float:
    """A TOML or JSON number as a float (an integer beyond the float range is +-inf, NaN stays)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise problem(where, field, f"must be a number, got {type(value).__name__} {show(value)}")
    try:
        return float(value)
    except OverflowError:  # an integer beyond the float range
        return math.inf if value > 0 else -math.inf


def range_text(lo: float, hi: float) -> str:
    if lo == -math.inf and hi == math.inf:
        return "finite"
    if hi == math.inf:
        return f"finite and >= {lo:g}"
    if lo == -math.inf:
        return f"finite and <= {hi:g}"
    return f"in [{lo:g}, {hi:g}]"


def integer(where: str, field: str, value: Any, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise problem(where, field, f"must be an integer, got {type(value).__name__} {show(value)}")
    if not lo <= value <= hi:
        raise refuse(where, field, value, f"in [{lo}, {hi}]")
    return value


def flag(where: str, field: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise problem(where, field, f"must be true or false, got {show(value)}")
    return value


def choice(where: str, field: str, value: Any, choices: tuple) -> Any:
    if isinstance(value, bool) or not any(type(value) is type(c) and value == c for c in choices):
        raise problem(where, field, f"must be one of {', '.join(map(repr, choices))}, got {show(value)}")
    return value


def text(where: str, field: str, value: Any, max_len: int = 200) -> str:
    if not isinstance(value, str) or not value.strip() or len(value) > max_len:
        raise problem(where, field, f"must be a non-empty string of at most {max_len} characters, got {show(value)}")
    return value


def table(where: str, field: str, value: Any, known: tuple[str, ...] | None = None) -> dict:
    """A table (dict) whose keys are among ``known`` (any if None)."""
    if not isinstance(value, dict):
        raise problem(where, field, f"must be a table, got {type(value).__name__}")
    for k in value:
        if known is not None and k not in known:
            raise unknown_key(where, field, k, known)
    return value


def items(where: str, field: str, value: Any, max_len: int) -> list:
    """A list of at most ``max_len`` entries."""
    if not isinstance(value, list):
        raise problem(where, field, f"must be a list, got {type(value).__name__}")
    if len(value) > max_len:
        raise problem(where, field, f"has {len(value)} entries: at most {max_len}")
    return value


def at_most(where: str, what: str, n: int, limit: int) -> None:
    """Refuse a size before any work: ``what`` (for example 'runs') is ``n``, at most ``limit``."""
    if n > limit:
        raise ConfigError(f"{where}: {n:.3g} {what}: at most {limit:.3g}")
