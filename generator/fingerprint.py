"""Digests of values and of source code, the same in every process.

:func:`fingerprint` encodes a value by its content: dataclasses and plain objects field by
field, arrays by dtype, shape and bytes, floats exactly (``float.hex``), sets sorted. It does
not use pickle: pickling a set of strings follows the per-process string hash order, and the
same plan would get another digest in every process.
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import importlib.util
import math
import struct
from fractions import Fraction
from pathlib import Path, PurePath
from typing import Any

import numpy as np

_MAX_DEPTH = 64


def fingerprint(value: Any) -> bytes:
    """sha256 of the content of ``value`` (raises TypeError for a type it cannot encode)."""
    h = hashlib.sha256()
    _encode(value, h.update, 0)
    return h.digest()


def _tag(out, tag: str, text: str = "") -> None:
    out(f"{tag}{len(text)}:{text}".encode())


def _encode(v: Any, out, depth: int) -> None:
    if depth > _MAX_DEPTH:
        raise TypeError("fingerprint: nested too deeply (a cycle?)")
    d = depth + 1
    if v is None or isinstance(v, bool):
        _tag(out, "c", repr(v))
    elif isinstance(v, int | np.integer) and not isinstance(v, np.bool_):
        _tag(out, "i", str(int(v)))
    elif isinstance(v, float | np.floating):
        _tag(out, "f", float(v).hex() if math.isfinite(v) else repr(float(v)))
    elif isinstance(v, complex | np.complexfloating):
        _tag(out, "z", f"{v.real.hex()},{v.imag.hex()}")
    elif isinstance(v, str):
        _tag(out, "s", v)
    elif isinstance(v, bytes):
        out(b"b" + struct.pack("<Q", len(v)) + v)
    elif isinstance(v, PurePath):
        _tag(out, "p", str(v))
    elif isinstance(v, Fraction):
        _tag(out, "q", f"{v.numerator}/{v.denominator}")
    elif isinstance(v, np.ndarray | np.bool_):
        _array(np.asarray(v), out, d)
    elif isinstance(v, enum.Enum):
        _tag(out, "e", f"{type(v).__module__}.{type(v).__qualname__}.{v.name}")
    elif isinstance(v, list | tuple):
        _tag(out, "l" if isinstance(v, list) else "t", str(len(v)))
        for x in v:
            _encode(x, out, d)
    elif isinstance(v, dict):  # in its order: the order of a plan's dicts is part of the C
        _tag(out, "d", str(len(v)))
        for k, x in v.items():
            _encode(k, out, d)
            _encode(x, out, d)
    elif isinstance(v, set | frozenset):
        parts = sorted(fingerprint(x) for x in v)
        _tag(out, "S", str(len(parts)))
        for p in parts:
            out(p)
    elif isinstance(v, type) or _is_function(v):
        _function(v, out)
    else:
        _object(v, out, d)


def _is_function(v: Any) -> bool:
    return type(v).__name__ in ("function", "builtin_function_or_method", "method")


def _function(v: Any, out) -> None:
    """A class or a module-level function by its name (its code is in :func:`code_digest`). A
    closure or a lambda cannot be named so: two of them with the same name may differ."""
    name = getattr(v, "__qualname__", "")
    if "<" in name or getattr(v, "__closure__", None):
        raise TypeError(f"fingerprint: cannot encode the local function {name}")
    _tag(out, "F", f"{getattr(v, '__module__', '')}.{name}")


def _array(a: np.ndarray, out, depth: int) -> None:
    if a.dtype == object:
        _tag(out, "O", str(a.shape))
        for x in a.ravel():
            _encode(x, out, depth)
        return
    _tag(out, "a", f"{a.dtype.str}{a.shape}")
    data = np.ascontiguousarray(a).tobytes()
    out(struct.pack("<Q", len(data)) + data)


def _object(v: Any, out, depth: int) -> None:
    """A dataclass by its fields, another object by its attributes (``__dict__`` and slots)."""
    cls = type(v)
    _tag(out, "o", f"{cls.__module__}.{cls.__qualname__}")
    if dataclasses.is_dataclass(v):
        items = [(f.name, getattr(v, f.name)) for f in dataclasses.fields(v)]
    else:
        state = dict(getattr(v, "__dict__", {}))
        for klass in cls.__mro__:
            for s in getattr(klass, "__slots__", ()):
                if hasattr(v, s):
                    state[s] = getattr(v, s)
        if not state and not hasattr(v, "__dict__"):
            raise TypeError(f"fingerprint: cannot encode a {cls.__qualname__}")
        items = sorted(state.items())
    _tag(out, "n", str(len(items)))
    for k, x in items:
        _tag(out, "k", k)
        _encode(x, out, depth)


_CODE: dict[tuple[str, ...], str] = {}
_SOURCE = (".py", ".j2", ".h", ".c")  # modules, C templates, static C files (templates/static)


def code_digest(packages: tuple[str | Path, ...]) -> str:
    """sha256 of the source of ``packages``: the modules (and C templates and static C files) in
    each package's own folder (or in a folder given as a path), not those of its subpackages,
    which are listed when they count. Computed once per process: the code does not change under a running
    program."""
    if packages not in _CODE:
        h = hashlib.sha256()
        for name in packages:
            folder = name if isinstance(name, Path) else _package_folder(name)
            label = name.name if isinstance(name, Path) else name
            for path in sorted(p for p in folder.iterdir() if p.suffix in _SOURCE and p.is_file()):
                h.update(f"{label}/{path.name}\0".encode())
                h.update(hashlib.sha256(path.read_bytes()).digest())
        _CODE[packages] = h.hexdigest()
    return _CODE[packages]


def _package_folder(name: str) -> Path:
    spec = importlib.util.find_spec(name)
    if spec is None or not spec.submodule_search_locations:
        raise ImportError(f"code_digest: {name} is not a package")
    return Path(next(iter(spec.submodule_search_locations)))
