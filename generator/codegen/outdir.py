"""The output folder of ``ctrlgen generate``: what in it is ctrlgen's, and replacing it safely.

An entry is ctrlgen's if it is ``manifest.json`` (a ctrlgen manifest), a regular file the
manifest lists whose bytes still have the listed sha256, or a real folder on the path of such a
file. A folder is replaced only if every entry in it is ctrlgen's; anything else (a user's
file, an edited file, an empty folder, a symbolic link) is refused by name. Symbolic links are
never followed.

The swap, under an exclusive ``flock`` on the parent folder (concurrent generates take turns):

1. write the new tree into a fresh sibling ``.NAME.ctrlgen-new-TOKEN`` (each file written to
   ``.ctrlgen-part`` and renamed into place, so a killed write leaves no half file under a
   listed name);
2. rename ``NAME`` to ``.NAME.ctrlgen-old-TOKEN``, then the new tree to ``NAME``;
3. remove the old tree: the listed files whose hash still matches, their folders, the
   manifest last.

Killed at any step, ``NAME`` is the complete old tree or the complete new one, or is missing
while the old tree waits complete in its backup; the next run first restores such a backup and
removes the leftovers it can verify as its own (anything else it leaves alone).
"""

from __future__ import annotations

import errno
import fcntl
import hashlib
import json
import os
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from ctrlgen.errors import ConfigError

NEW, OLD = ".ctrlgen-new-", ".ctrlgen-old-"
PART = ".ctrlgen-part"
MANIFEST = "manifest.json"


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def read_nofollow(path: Path) -> bytes:
    """The bytes of a regular file; OSError (ELOOP) if ``path`` is a symbolic link, (EINVAL)
    if it is a named pipe or a device (opened without blocking, never read)."""
    fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    with os.fdopen(fd, "rb") as f:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise OSError(errno.EINVAL, "not a regular file", str(path))
        return f.read()


def walk(folder: Path) -> Iterator[tuple[str, str]]:
    """(relative path, kind) of every entry below ``folder``, kind one of file, dir, link,
    other; symbolic links are reported, never followed."""
    stack = [""]
    while stack:
        rel_dir = stack.pop()
        with os.scandir(folder / rel_dir if rel_dir else folder) as it:
            entries = sorted(it, key=lambda e: e.name)
        for e in entries:
            rel = f"{rel_dir}/{e.name}" if rel_dir else e.name
            mode = e.stat(follow_symlinks=False).st_mode
            if stat.S_ISLNK(mode):
                yield rel, "link"
            elif stat.S_ISDIR(mode):
                yield rel, "dir"
                stack.append(rel)
            elif stat.S_ISREG(mode):
                yield rel, "file"
            else:
                yield rel, "other"


def parent_dirs(paths) -> set[str]:
    """Every folder on the path of the given relative file paths."""
    out = set()
    for p in paths:
        parts = p.split("/")[:-1]
        out.update("/".join(parts[: i + 1]) for i in range(len(parts)))
    return out


def listed_hashes(folder: Path, name: str = MANIFEST) -> dict[str, str] | None:
    """The files (path -> sha256) of the ctrlgen manifest ``name`` in ``folder``; None
    without one."""
    try:
        data = json.loads(read_nofollow(folder / name).decode("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return None
    if not isinstance(data, dict) or not str(data.get("generator", "")).startswith("ctrlgen "):
        return None
    files = data.get("files")
    if not isinstance(files, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in files.items()):
        return None
    return files


_KIND = {"link": "a symbolic link", "dir": "a folder", "other": "not a regular file"}


def foreign_entries(
    folder: Path, allow_part: bool = False, listed: dict[str, str] | None = None, own: tuple[str, ...] = ()
) -> list[str]:
    """Entries of ``folder`` that are not ctrlgen's, each as 'path (why)'. ``allow_part``
    accepts the part file of an interrupted write (inside ctrlgen's own new tree). ``listed``:
    the files ctrlgen wrote with their sha256 (default: its manifest.json's; a hash of None
    accepts any bytes), ``own``: files that are ctrlgen's whatever their bytes (a log it
    appends to, its lock)."""
    manifest = listed is None
    listed = (listed_hashes(folder) or {}) if manifest else listed
    dirs = parent_dirs(listed)
    problems = []
    for rel, kind in walk(folder):
        if (allow_part and rel == PART and kind == "file") or (rel in own and kind == "file"):
            continue
        if manifest and rel == MANIFEST and kind == "file" and listed:
            continue
        if kind == "dir" and rel in dirs:
            continue
        if kind == "file" and rel in listed:
            if listed[rel] is not None and sha256_bytes(read_nofollow(folder / rel)) != listed[rel]:
                problems.append(f"{rel} (edited since ctrlgen wrote it)")
            continue
        if kind == "dir":
            problems.append(f"{rel} (a folder ctrlgen did not write)")
        elif kind == "file":
            problems.append(
                f"{rel} (not written by ctrlgen: " + ("not in its manifest)" if listed or own else "no ctrlgen manifest)")
            )
        else:
            problems.append(f"{rel} ({_KIND[kind]})")
    return _drop_nested(problems)


def refuse_foreign(flag: str, out: Path, problems: list[str]) -> None:
    """ConfigError naming the first entry of ``out`` that is not ctrlgen's to replace."""
    if problems:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise ConfigError(
            f"{flag} {out}: {problems[0]}{more}; ctrlgen replaces only what it wrote: move it away or choose another folder"
        )


def check_folder(flag: str, out: Path) -> None:
    """Refuse an ``out`` that is a symbolic link, not a folder, or a mount point."""
    if os.path.islink(out):
        raise ConfigError(f"{flag} {out}: is a symbolic link (not followed); pass the folder itself")
    if os.path.lexists(out) and not out.is_dir():
        raise ConfigError(f"{flag} {out}: exists and is not a folder")
    if os.path.lexists(out) and os.path.ismount(out):
        raise ConfigError(f"{flag} {out}: is a mount point, which cannot be swapped as a whole; use a folder inside it")


def _drop_nested(problems: list[str]) -> list[str]:
    """Keep a foreign folder, not every entry inside it."""
    folders = [p.split(" (")[0] + "/" for p in problems if "(a folder" in p]
    return [p for p in problems if not any(p.startswith(f) for f in folders)]


def stale_entries(files: dict[str, str], out: Path) -> list[str]:
    """What differs between ``out`` and ``files`` (missing, changed or extra), byte for byte,
    symbolic links and empty folders included."""
    if os.path.lexists(out) and not out.is_dir():
        return [f"{out} is not a folder"]
    found = dict(walk(out)) if out.is_dir() else {}
    dirs = parent_dirs(files)
    problems = []
    for rel, text in sorted(files.items()):
        kind = found.get(rel)
        if kind is None:
            problems.append(f"missing {rel}")
        elif kind != "file":
            problems.append(f"changed {rel} ({_KIND[kind]})")
        elif read_nofollow(out / rel) != text.encode("utf-8"):
            problems.append(f"changed {rel}")
    for rel, kind in found.items():
        if rel not in files and not (kind == "dir" and rel in dirs):
            problems.append(f"extra {rel}" + (f" ({_KIND[kind]})" if kind != "file" else ""))
    if not os.path.lexists(out) and out.parent.is_dir():
        for p in _leftovers(Path(os.path.abspath(out)), OLD):
            problems.append(f"interrupted: the previous tree waits in {p}; ctrlgen generate restores it")
    return problems


# ---------------------------------------------------------------------------------------
# Writing


@contextmanager
def _locked(folder: Path):
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


def _write_files(files: dict[str, str | bytes], tmp: Path) -> None:
    for rel in [MANIFEST, *sorted(set(files) - {MANIFEST})]:
        target = tmp / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        try:
            with open(tmp / PART, "wb") as f:
                data = files[rel]
                f.write(data if isinstance(data, bytes) else data.encode("utf-8"))
        except OSError as exc:  # a full disk: name the file (write and close do not)
            raise OSError(exc.errno, exc.strerror, str(target)) from None
        os.rename(tmp / PART, target)


def _remove_ours(folder: Path) -> None:
    """Remove what ctrlgen wrote in ``folder``: listed files whose hash matches, then their
    folders, the manifest last, then ``folder`` (only if nothing else is left in it)."""
    listed = listed_hashes(folder) or {}
    if (folder / PART).is_file() and not (folder / PART).is_symlink():
        os.unlink(folder / PART)
    for rel, digest in sorted(listed.items()):
        p = folder / rel
        if rel != MANIFEST and p.is_file() and not p.is_symlink() and sha256_bytes(read_nofollow(p)) == digest:
            os.unlink(p)
    for rel in sorted(parent_dirs(listed), key=lambda r: -r.count("/")):
        p = folder / rel
        if p.is_dir() and not p.is_symlink() and not any(p.iterdir()):
            os.rmdir(p)
    if listed:
        os.unlink(folder / MANIFEST)
    os.rmdir(folder)


def _leftovers(out: Path, tag: str) -> list[Path]:
    prefix = f".{out.name}{tag}"
    return sorted(p for p in out.parent.iterdir() if p.name.startswith(prefix) and p.is_dir() and not p.is_symlink())


def recover(out: Path) -> None:
    """Undo what an interrupted run left beside ``out``: restore the old tree if ``out`` is
    missing, then remove the verified leftovers (a leftover that does not verify is kept)."""
    olds = [p for p in _leftovers(out, OLD) if not foreign_entries(p)]
    if not os.path.lexists(out) and olds:
        newest = max(olds, key=lambda p: p.stat().st_mtime_ns)
        os.rename(newest, out)
        olds.remove(newest)
    for p in olds + [p for p in _leftovers(out, NEW) if not foreign_entries(p, allow_part=True)]:
        try:
            _remove_ours(p)
        except OSError as exc:
            raise ConfigError(
                f"--out {out}: cannot remove {p}, left by an interrupted ctrlgen generate: {exc.strerror}"
            ) from None


def check_replaceable(out: Path, flag: str = "--out") -> None:
    """Refuse (one line naming the entry) an ``out`` that is not ctrlgen's to replace."""
    check_folder(flag, out)
    if not os.path.lexists(out):
        return
    refuse_foreign(flag, out, foreign_entries(out))
    for rel, kind in [(".", "dir"), *walk(out)]:
        if kind == "dir" and not os.access(out / rel, os.W_OK | os.X_OK):
            raise ConfigError(f"{flag} {out}: folder {rel} is not writable, so the files ctrlgen wrote there cannot be replaced")


def write_tree(files: dict[str, str | bytes], out: Path, flag: str = "--out") -> None:
    """Write ``files`` (relative path -> text or bytes; ``manifest.json`` among them) as the
    folder ``out``, all or nothing. ``flag``: the option that named ``out``, for messages.

    Raises
    ------
    ConfigError
        ``out`` holds an entry ctrlgen did not write (named), is a symbolic link, a file, a
        mount point, or not writable.
    OSError
        Writing failed (the folder is left as it was).
    """
    out = Path(os.path.abspath(out))
    out.parent.mkdir(parents=True, exist_ok=True)
    with _locked(out.parent):
        recover(out)
        check_replaceable(out, flag)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}{NEW}", dir=out.parent))
        old = out.with_name(f".{out.name}{OLD}{tmp.name.rsplit(NEW, 1)[1]}")
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes it 0700
        moved = False
        try:
            _write_files(files, tmp)
            if os.path.lexists(out):
                os.rename(out, old)
                moved = True
            os.rename(tmp, out)
        except BaseException:
            if moved and not os.path.lexists(out):
                os.rename(old, out)
            if tmp.is_dir():
                _remove_ours(tmp)
            raise
        if moved:
            try:
                _remove_ours(old)
            except OSError as exc:
                raise ConfigError(
                    f"--out {out}: written, but the previous tree in {old} could not be removed: {exc.strerror}"
                ) from None
