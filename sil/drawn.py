"""Figures and pages made once: each is a pure function of its data and of the code that makes
it, so its bytes are stored in the cache (:mod:`ctrlgen.cache`) and written again when the same
one is asked for. Drawing was most of a main job whose plans and runs were stored.
"""

from __future__ import annotations

import importlib.metadata
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from ctrlgen import cache
from ctrlgen.pool import ordered_map
from ctrlgen.sil.evidence import EVIDENCE_CODE

T = TypeVar("T")

SITE_CODE = EVIDENCE_CODE + ("ctrlgen.sil.review",)


def _plain(v: Any) -> Any:
    """A path by its name: the same figure drawn into another folder is the same figure."""
    return v.name if isinstance(v, Path) else v


def key_of(kind: str, fn: Callable, *args: Any) -> str:
    tools = [f"{dist} {importlib.metadata.version(dist)}" for dist in ("matplotlib", "pygments", "jinja2")]
    return cache.entry_key(kind, SITE_CODE, f"{fn.__module__}.{fn.__qualname__}", [_plain(a) for a in args], tools)


def write_atomic(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def drawn(path: Path, fn: Callable[..., Any], *args: Any) -> None:
    """``fn(*args)``, which writes the file ``path`` (one of ``args``), or its stored bytes."""
    key = key_of("figure", fn, *args)
    data = cache.load("figure", key)
    if data is not None:
        write_atomic(path, data)
        return
    fn(*args)
    cache.store("figure", key, path.read_bytes())


def once(fn: Callable[..., T], *args: Any) -> T:
    """``fn(*args)`` of a pure function, or its stored value."""
    return cache.cached("value", key_of("value", fn, *args), lambda: fn(*args))


_CALLS: list = []
"""The calls the forked workers make (set before they fork)."""


def _call(i: int) -> Any:
    fn, args = _CALLS[i]
    return fn(*args)


def _draw(i: int) -> None:
    drawn(*_CALLS[i])


def drawn_all(calls: list[tuple[Path, Callable[..., Any], tuple]]) -> None:
    """:func:`drawn` of each (path, fn, args), the figures that are not stored drawn in
    parallel."""
    todo = []
    for path, fn, args in calls:
        data = cache.load("figure", key_of("figure", fn, *args))
        if data is None:
            todo.append((path, fn, *args))
        else:
            write_atomic(path, data)
    _CALLS[:] = todo
    try:
        for _ in ordered_map(_draw, range(len(todo))):
            pass
    finally:
        _CALLS.clear()


def once_all(calls: list[tuple[Callable[..., T], tuple]]) -> list[T]:
    """:func:`once` of each (fn, args), in order, the values that are not stored computed in
    parallel."""
    keys = [key_of("value", fn, *args) for fn, args in calls]
    values = [cache.load("value", k) for k in keys]
    todo = [i for i, v in enumerate(values) if v is None]
    _CALLS[:] = [calls[i] for i in todo]
    try:
        for i, value in zip(todo, ordered_map(_call, range(len(todo)))):
            cache.store("value", keys[i], value)
            values[i] = value
    finally:
        _CALLS.clear()
    return values


def stored_files(key: str, folder: Path) -> Any | None:
    """The value stored by :func:`store_files` under ``key``, its files written again into
    ``folder``; None if there is none."""
    entry = cache.load("files", key)
    if entry is None:
        return None
    value, files = entry
    for name, data in files.items():
        write_atomic(folder / name, data)
    return value


def store_files(key: str, value: Any, folder: Path, names: list[str]) -> None:
    """Store ``value`` with the files ``names`` of ``folder`` that came with it."""
    try:
        files = {n: (folder / n).read_bytes() for n in names}
    except OSError:  # (removed meanwhile: nothing to store)
        return
    cache.store("files", key, (value, files))
