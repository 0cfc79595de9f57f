"""The result cache: plans and evidence computed once, shared by every command and process.

An entry is found by a digest of everything its result depends on: the inputs (the realized
controller, the plan, the design, the word, the scenario), the source of the modules that
compute it, and the versions of Python and of the numeric libraries. A changed input gives
another digest, so an entry is never stale; nothing is ever updated in place.

Where: ``$CTRLGEN_CACHE`` if set, else ``$XDG_CACHE_HOME/ctrlgen``, else ``~/.cache/ctrlgen``.
``CTRLGEN_CACHE=off`` disables it. Deleting the folder is always safe.

Each entry is written to a temporary file and renamed into place, so a reader sees a whole entry
or none. An entry carries an HMAC under a secret kept in the folder (mode 0600), so that an
entry that is truncated, corrupt, moved to another digest or written by anything but ctrlgen
is ignored and recomputed, never unpickled. A cache that cannot be written (a read-only home,
a full disk) only costs the time of the computation.
"""

from __future__ import annotations

import functools
import hashlib
import hmac
import importlib.metadata
import os
import pickle
import sys
import tempfile
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from ctrlgen.fingerprint import code_digest, fingerprint

T = TypeVar("T")

ENV = "CTRLGEN_CACHE"
OFF = ("off", "0", "no", "false")
MAGIC = b"ctrlgen-cache-1\n"
_MAC = 32  # bytes of an HMAC-SHA256

stats: Counter = Counter()
"""Hits, misses and rejected entries per kind (``"plan hit"``, ``"sil miss"``, ``"plan bad"``):
how tests see that a result was recomputed."""


def cache_dir() -> Path | None:
    """The cache folder, or None when the cache is off."""
    env = os.environ.get(ENV)
    if env is not None and env.strip().lower() in OFF:
        return None
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "ctrlgen"


@functools.cache
def _versions() -> str:
    """The interpreter and the libraries whose arithmetic the results depend on (read from
    their metadata: importing python-control takes a second)."""
    parts = [sys.version]
    for dist in ("numpy", "scipy", "control", "cffi", "mpmath"):
        try:
            parts.append(f"{dist} {importlib.metadata.version(dist)}")
        except importlib.metadata.PackageNotFoundError:
            parts.append(f"{dist} -")
    return " ".join(parts)


def entry_key(kind: str, code: tuple[str | Path, ...], *inputs: Any) -> str:
    """The digest that names an entry of ``kind``: ``inputs`` (anything :func:`fingerprint`
    takes), the source of the ``code`` packages and the library versions."""
    h = hashlib.sha256()
    for part in (kind, code_digest(code), _versions()):
        h.update(part.encode() + b"\0")
    h.update(fingerprint(inputs))
    return h.hexdigest()


def _secret(folder: Path) -> bytes:
    """The folder's HMAC key, created on first use (every process then reads the same one)."""
    path = folder / "secret"
    try:
        key = path.read_bytes()
        if len(key) == 32:
            return key
    except FileNotFoundError:
        pass
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".secret-")
    try:
        os.write(fd, os.urandom(32))
        os.close(fd)
        try:
            os.link(tmp, path)  # the first writer wins; the others read its key
        except FileExistsError:
            pass
    finally:
        os.unlink(tmp)
    key = path.read_bytes()
    if len(key) != 32:
        raise OSError(f"{path}: not a cache secret")
    return key


def _path(folder: Path, kind: str, key: str) -> Path:
    return folder / kind / key[:2] / f"{key}.pkl"


def load(kind: str, key: str) -> Any | None:
    """The value stored under ``key``, or None (no entry, cache off, or an entry that fails
    its HMAC or does not unpickle)."""
    folder = cache_dir()
    if folder is None:
        return None
    try:
        blob = _path(folder, kind, key).read_bytes()
        secret = _secret(folder)
    except OSError:
        stats[f"{kind} miss"] += 1
        return None
    head, mac, body = blob[: len(MAGIC)], blob[len(MAGIC) : len(MAGIC) + _MAC], blob[len(MAGIC) + _MAC :]
    good = head == MAGIC and hmac.compare_digest(mac, hmac.digest(secret, key.encode() + body, "sha256"))
    if good:
        try:
            value = pickle.loads(body)
            stats[f"{kind} hit"] += 1
            return value
        except Exception:  # a module renamed since (the key covers the code; this is a guard)
            pass
    stats[f"{kind} bad"] += 1
    return None


def store(kind: str, key: str, value: Any) -> None:
    """Store ``value`` under ``key`` (atomically; silently nothing when the cache cannot be
    written)."""
    folder = cache_dir()
    if folder is None:
        return
    try:
        body = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
        secret = _secret(folder)
        path = _path(folder, kind, key)
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".part-")
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(MAGIC + hmac.digest(secret, key.encode() + body, "sha256") + body)
            os.replace(tmp, path)
        except BaseException:
            os.unlink(tmp)
            raise
    except (OSError, pickle.PicklingError, TypeError, AttributeError):
        pass


def cached(kind: str, key: str, compute: Callable[[], T]) -> T:
    """The stored value of ``key``, or ``compute()`` stored under it."""
    value = load(kind, key)
    if value is None:
        value = compute()
        store(kind, key, value)
    return value
