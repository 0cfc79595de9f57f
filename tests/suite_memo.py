"""The suite's memo of the pure, slow stages: ``make_plan``, ``generate_files`` and the SIL build.

Each is a function of its arguments (and of the code), so within one test run a call with
arguments equal, byte for byte when pickled, to an earlier call's returns that call's result,
unpickled again: every caller gets its own copy, and what a caller does to its copy never reaches
the memo. A build (a loaded C extension, which does not pickle) is keyed by the plan and the bytes
of the sources it compiles, and shared within the process: the compiled controller keeps no
state, and no test may write to its module. Arguments that do not pickle, and every call while the code may have been changed
under the function, call the stage itself:

- a test's ``monkeypatch`` holds a change (see :class:`TrackingMonkeyPatch`), or
- a global of a product module the stages read (``ctrlgen`` outside ``ctrlgen.sil``, and
  ``ctrlgen.sil.build``) is no longer the object it was when the test began (the planner reads
  module constants such as ``FINE_SHARE``).

``bypass()`` turns the memo off for a block (a test that checks the stage itself is
reproducible makes the stage run again).

With ``share(folder)`` the processes of one run (pytest-xdist's workers) share the results: a
result one made is read by the others, and a process that needs one another is making waits for
it (a lock per key) instead of making it twice.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import functools
import hashlib
import importlib
import inspect
import os
import pickle
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import pytest


def _is_watched(module: str) -> bool:
    """A product module the memoized stages may read: the generator's (ctrlgen outside
    ctrlgen.sil, which it never imports) and the SIL build."""
    under = lambda pkg: module == pkg or module.startswith(pkg + ".")  # noqa: E731
    return under("ctrlgen") and (not under("ctrlgen.sil") or under("ctrlgen.sil.build"))


_active_patches: set[TrackingMonkeyPatch] = set()
_snapshots: dict[str, tuple[object, dict[str, object]]] = {}
_lock = threading.RLock()
_bypass_depth = 0
_shared: Path | None = None
current_test = ""  # the node id of the running test (for the record of what was made)


def share(folder: Path | None) -> None:
    """Keep (and look up) every result also in ``folder``, shared by the processes of the run."""
    global _shared
    _shared = folder


class TrackingMonkeyPatch(pytest.MonkeyPatch):
    """``pytest.MonkeyPatch`` that the memo can see: while it holds a change, no memo is used."""

    def __init__(self) -> None:
        super().__init__()
        _active_patches.add(self)

    def holds_changes(self) -> bool:
        """A change the memoized stages could see: anything but an attribute of a product module
        they do not read (the SIL stage's, its build excepted)."""
        return bool(self._setitem) or not all(_unwatched_product(obj) for obj, _name, _old in self._setattr)

    def close(self) -> None:
        self.undo()
        _active_patches.discard(self)


def _unwatched_product(obj: object) -> bool:
    home = obj.__name__ if isinstance(obj, ModuleType) else getattr(obj, "__module__", None)
    return isinstance(home, str) and home.startswith("ctrlgen.") and not _is_watched(home)


def _watched() -> list[tuple[str, object]]:
    return [(name, mod) for name, mod in list(sys.modules.items()) if mod is not None and _is_watched(name)]


def snapshot() -> None:
    """Record the globals of every imported product module as the code the memo stands for
    (called before each test, when no monkeypatch holds a change)."""
    if any(mp.holds_changes() for mp in _active_patches):
        return
    with _lock:
        _snapshots.clear()
        for name, mod in _watched():
            _snapshots[name] = (mod, dict(vars(mod)))


def _code_changed() -> bool:
    if any(mp.holds_changes() for mp in _active_patches):
        return True
    for name, mod in _watched():
        snap = _snapshots.get(name)
        if snap is None:  # imported since the snapshot: it is the code as it is now
            _snapshots[name] = (mod, dict(vars(mod)))
            continue
        if snap[0] is not mod:
            return True
        now = vars(mod)
        if any(now.get(k, _snapshots) is not v for k, v in snap[1].items()):
            return True
        if len(now) != len(snap[1]) and any(k not in snap[1] and not isinstance(v, ModuleType) for k, v in list(now.items())):
            return True  # a name added (a submodule imported since is not a change)
    return False


@contextlib.contextmanager
def bypass():
    """Inside the block every memoized stage runs."""
    global _bypass_depth
    with _lock:
        _bypass_depth += 1
    try:
        yield
    finally:
        with _lock:
            _bypass_depth -= 1


def _bound(fn: Callable) -> Callable[..., object]:
    """The arguments of a call as ``fn`` sees them: ``f(r, 32)`` and ``f(r, word=32)`` are one."""
    sig = inspect.signature(fn)

    def key(*args, **kwargs):
        bound = sig.bind(*args, **kwargs)
        bound.apply_defaults()
        return sorted(bound.arguments.items())

    return key


class Memo:
    """``fn`` memoized on the pickled bytes of ``key(*args, **kwargs)`` (by default the arguments;
    see the module's docstring). With ``share_object`` (results that do not pickle, such as a
    loaded C extension) the memo keeps the result itself, in this process only, and a caller
    gets ``share_object(result)``."""

    def __init__(
        self,
        fn: Callable,
        key: Callable[..., object] | None = None,
        share_object: Callable | None = None,
        label: Callable | None = None,
        shared: bool = False,
    ) -> None:
        self.fn = fn
        self.shared = shared  # kept in the run's shared folder too (the installed stages only)
        self.key = key or _bound(fn)
        self.share_object = share_object
        self.label = label
        self.store: dict[bytes, object] = {}
        self.hits = self.misses = self.bypassed = 0
        self.made: list[tuple[str, str]] = []  # (test, label) of every call that ran the stage, with a label
        functools.update_wrapper(self, fn)

    def __call__(self, *args, **kwargs):
        with _lock:
            use = _bypass_depth == 0 and not _code_changed()
        key = None
        if use:
            try:
                key = hashlib.sha256(pickle.dumps(self.key(*args, **kwargs), protocol=pickle.HIGHEST_PROTOCOL)).digest()
            except Exception:  # an argument that does not pickle (or a call the key refuses): no memo
                key = None
        if key is None:
            self.bypassed += 1
            self._record(args, kwargs)
            return self.fn(*args, **kwargs)
        with _lock:
            hit = self.store.get(key)
        if hit is not None:
            self.hits += 1
            return self._copy(hit)
        folder = _shared if self.shared and self.share_object is None else None
        if folder is None:
            return self._make(key, args, kwargs)
        path = folder / f"{self.fn.__name__}-{key.hex()}"
        with open(path.with_suffix(".lock"), "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # another process making it: wait for it
            try:
                hit = path.with_suffix(".pickle").read_bytes()
            except FileNotFoundError:
                out = self._make(key, args, kwargs)
                data = self.store.get(key)
                if data is not None:
                    tmp = path.with_suffix(f".{os.getpid()}.tmp")
                    tmp.write_bytes(data)
                    os.replace(tmp, path.with_suffix(".pickle"))
                return out
        self.hits += 1
        with _lock:
            self.store[key] = hit
        return self._copy(hit)

    def _copy(self, kept):
        return pickle.loads(kept) if self.share_object is None else self.share_object(kept)

    def _record(self, args, kwargs) -> None:
        if self.label is not None:
            try:
                self.made.append((current_test, self.label(*args, **kwargs)))
            except Exception:
                self.made.append((current_test, "?"))

    def _make(self, key: bytes, args, kwargs):
        self.misses += 1
        self._record(args, kwargs)
        out = self.fn(*args, **kwargs)
        if self.share_object is not None:
            kept = out
        else:
            try:
                kept = pickle.dumps(out, protocol=pickle.HIGHEST_PROTOCOL)
            except Exception:
                return out
        with _lock:
            self.store[key] = kept
        return out


def _generate_key(cfg, design=None, plans=None, progress=None, controllers=None, words=None):
    from ctrlgen.cli_options import progress as cli_progress

    if progress is not None and progress is not cli_progress:  # a caller that listens: it hears every plan
        raise TypeError("not memoized")
    return (
        cfg,
        design,
        plans,
        tuple(controllers) if controllers is not None else None,
        tuple(words) if words is not None else None,
    )


def _build_key(plan, *, source_dir=None, sanitize=False, keep=False):
    if keep:  # the caller reads the build folder: a build of its own
        raise TypeError("not memoized")
    sources = None if source_dir is None else sorted((p.name, p.read_bytes()) for p in Path(source_dir).glob("*.[ch]"))
    return (plan, sources, sanitize)


def _same_module(built):
    """Another ``Built`` around the same loaded module (its fields are the caller's own; the module,
    which holds no state, is shared)."""
    return dataclasses.replace(built)


MEMOS: dict[str, Memo] = {}


def _rebind(module_prefix: str, original: Callable, memo: Memo) -> None:
    for name, mod in list(sys.modules.items()):
        if mod is None or not (name == module_prefix or name.startswith(module_prefix + ".")):
            continue
        for attr, value in list(vars(mod).items()):
            if value is original:
                setattr(mod, attr, memo)


def install() -> None:
    """Replace ``make_plan`` and ``generate_files`` by their memos in every module that holds
    them (modules importing them later get the memo from their home module)."""
    if MEMOS:
        return
    for home, attr, key, share_object, label in (
        ("ctrlgen.fixed.plan", "make_plan", None, None, None),
        ("ctrlgen.pipeline", "generate_files", _generate_key, None, None),
        ("ctrlgen.sil.build", "build", _build_key, _same_module, lambda plan, **kw: f"{plan.controller}{plan.word}"),
    ):
        mod = importlib.import_module(home)
        original = getattr(mod, attr)
        memo = Memo(original, key, share_object, label, shared=True)
        MEMOS[attr] = memo
        setattr(mod, attr, memo)
    importlib.import_module("ctrlgen.cli_options")
    for memo in MEMOS.values():
        _rebind("ctrlgen", memo.fn, memo)
    snapshot()
