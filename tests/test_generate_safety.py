"""``generate --out``: nothing of the user's is deleted, and no interruption loses the tree.

The kill test forks a child that dies (``os._exit``, no cleanup runs) just before its n-th
filesystem mutation, for every n until a run completes; after each death the folder must be the
complete old tree or the complete new one, or be restored by the next run, which must then leave
exactly the new tree and nothing beside it.
"""

import hashlib
import json
import os
import shutil
from pathlib import Path

import pytest

import ctrlgen.codegen.outdir as outdir
from ctrlgen.cli import main
from ctrlgen.codegen.generate import stale_files, write_tree
from ctrlgen.errors import ConfigError

ROOT = Path(__file__).resolve().parent.parent


def tree(tag: str) -> dict[str, str]:
    body = {"int32/a.c": f"a {tag}\n", "int32/b.c": f"b {tag}\n", "int16/c.c": f"c {tag}\n"}
    hashes = {k: hashlib.sha256(v.encode()).hexdigest() for k, v in body.items()}
    manifest = {"generator": "ctrlgen test", "controllers": {}, "files": hashes}
    return body | {"manifest.json": json.dumps(manifest) + "\n"}


def snapshot(folder: Path) -> dict[str, str] | None:
    """Every file below ``folder`` (path -> text), None if it does not exist."""
    if not folder.exists():
        return None
    return {rel: (folder / rel).read_text() for rel, kind in outdir.walk(folder) if kind == "file"}


OLD, NEW = tree("old"), tree("new")
MUTATIONS = ("rename", "unlink", "rmdir", "mkdir")


class Fault(Exception):
    pass


def _instrument(monkeypatch, at: int, action) -> dict:
    """Call ``action`` instead of the at-th filesystem mutation (rename, unlink, rmdir, mkdir,
    opening a file for writing) made by write_tree."""
    count = {"n": 0}

    def hook(real):
        def wrapped(*a, **k):
            count["n"] += 1
            if count["n"] == at:
                action()
            return real(*a, **k)

        return wrapped

    for name in MUTATIONS:
        monkeypatch.setattr(os, name, hook(getattr(os, name)))
    monkeypatch.setattr(outdir, "open", hook(open), raising=False)
    return count


def _die():
    os._exit(9)


def _killed_at(monkeypatch, at: int, out: Path) -> bool:
    """Run write_tree(NEW) in a child killed before mutation ``at``; True if it was killed."""
    pid = os.fork()
    if pid == 0:
        code = 1
        try:
            _instrument(monkeypatch, at, _die)
            write_tree(NEW, out)
            code = 0
        finally:
            os._exit(code)
    _, status = os.waitpid(pid, 0)
    code = os.waitstatus_to_exitcode(status)
    assert code in (0, 9), f"child failed (status {code}) at mutation {at}"
    return code == 9


@pytest.mark.slow
@pytest.mark.parametrize("existing", [True, False], ids=["replace", "create"])
def test_killed_at_every_step_the_tree_is_whole_or_restored(tmp_path, monkeypatch, existing):
    killed_steps = 0
    for at in range(1, 200):
        parent = tmp_path / f"p{at}"
        parent.mkdir()
        (parent / ".out.old").mkdir()  # the user's, with generate's former backup name
        (parent / ".out.old" / "keep.txt").write_text("mine\n")
        out = parent / "out"
        if existing:
            write_tree(OLD, out)
        if not _killed_at(monkeypatch, at, out):
            break
        killed_steps += 1
        state = snapshot(out)
        assert state in (OLD if existing else None, NEW) or (state is None and existing), at
        write_tree(NEW, out)  # the next run recovers, then writes
        assert snapshot(out) == NEW, at
        assert sorted(p.name for p in parent.iterdir()) == [".out.old", "out"], at
        assert (parent / ".out.old" / "keep.txt").read_text() == "mine\n"
    else:
        pytest.fail("write_tree never completed")
    assert killed_steps >= (14 if existing else 8)  # every file write, rename and removal was a kill point


def test_killed_between_the_renames_the_next_run_restores_the_old_tree(tmp_path, monkeypatch):
    out = tmp_path / "out"
    for at in range(1, 200):
        shutil.rmtree(tmp_path)
        tmp_path.mkdir()
        write_tree(OLD, out)
        assert _killed_at(monkeypatch, at, out)
        if not out.exists():
            break
    assert any(p.startswith("interrupted: the previous tree waits in") for p in stale_files(NEW, out))  # --check says so
    outdir.recover(out)  # what every run does first
    assert snapshot(out) == OLD
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_a_failure_at_any_step_leaves_the_old_tree_or_the_new_one(tmp_path, monkeypatch):
    out = tmp_path / "out"
    for at in range(1, 200):
        shutil.rmtree(tmp_path)
        tmp_path.mkdir()
        write_tree(OLD, out)

        def fail():
            raise Fault("injected")

        count = _instrument(monkeypatch, at, fail)
        try:
            write_tree(NEW, out)
            done = True
        except (Fault, ConfigError):
            done = False
        monkeypatch.undo()
        if done:
            assert count["n"] < at
            break
        assert snapshot(out) in (OLD, NEW), at
        write_tree(NEW, out)
        assert snapshot(out) == NEW and [p.name for p in tmp_path.iterdir()] == ["out"], at
    else:
        pytest.fail("write_tree never completed")


def _refused(out: Path, entry: str):
    before = snapshot(out)
    with pytest.raises(ConfigError) as exc:
        write_tree(NEW, out)
    msg = str(exc.value)
    assert "\n" not in msg and entry in msg, msg
    assert snapshot(out) == before
    return msg


def test_foreign_entries_are_refused_by_name_and_kept(tmp_path):
    out = tmp_path / "out"
    write_tree(OLD, out)
    (out / "int32" / "mine").mkdir()
    assert "a folder ctrlgen did not write" in _refused(out, "int32/mine")
    assert (out / "int32" / "mine").is_dir()
    os.rmdir(out / "int32" / "mine")

    target = tmp_path / "elsewhere"
    target.mkdir()
    (target / "data.txt").write_text("precious\n")
    (out / "link").symlink_to(target)
    assert "symbolic link" in _refused(out, "link")
    assert (target / "data.txt").read_text() == "precious\n"
    os.unlink(out / "link")
    (out / "int16" / "c.c").unlink()
    (out / "int16" / "c.c").symlink_to(target / "data.txt")  # a listed name, but a link
    _refused(out, "int16/c.c")
    os.unlink(out / "int16" / "c.c")

    write_tree(OLD, out)
    (out / "int32" / "a.c").write_text("hand edit\n")
    assert "edited" in _refused(out, "int32/a.c")


def test_a_hand_edited_manifest_does_not_make_a_file_ctrlgens(tmp_path):
    out = tmp_path / "out"
    write_tree(OLD, out)
    (out / "notes.txt").write_text("mine\n")
    m = json.loads((out / "manifest.json").read_text())
    m["files"]["notes.txt"] = "0" * 64  # listed, with a hash that is not of its bytes
    (out / "manifest.json").write_text(json.dumps(m))
    _refused(out, "notes.txt")
    assert (out / "notes.txt").read_text() == "mine\n"


def test_out_that_is_a_link_a_file_or_not_writable_is_refused(tmp_path, monkeypatch):
    real = tmp_path / "real"
    write_tree(OLD, real)
    link = tmp_path / "link"
    link.symlink_to(real)
    with pytest.raises(ConfigError, match="symbolic link"):
        write_tree(NEW, link)
    assert link.is_symlink() and snapshot(real) == OLD
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(ConfigError, match="not a folder"):
        write_tree(NEW, f)
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda p, m: not str(p).endswith("int16") and real_access(p, m))
    with pytest.raises(ConfigError, match=r"folder int16 is not writable"):
        write_tree(NEW, real)
    assert snapshot(real) == OLD and sorted(p.name for p in tmp_path.iterdir()) == ["file", "link", "real"]


def test_a_leftover_that_does_not_verify_is_kept(tmp_path):
    out = tmp_path / "out"
    write_tree(OLD, out)
    fake = tmp_path / ".out.ctrlgen-old-abc123"
    fake.mkdir()
    (fake / "thesis.tex").write_text("mine\n")
    write_tree(NEW, out)
    assert snapshot(out) == NEW and (fake / "thesis.tex").read_text() == "mine\n"


def test_racing_writers_leave_one_complete_tree(tmp_path):
    out = tmp_path / "out"
    trees = [tree(str(i)) for i in range(3)]
    pids = []
    for t in trees:
        pid = os.fork()
        if pid == 0:
            code = 1
            try:
                for _ in range(5):
                    write_tree(t, out)
                code = 0
            finally:
                os._exit(code)
        pids.append(pid)
    assert all(os.waitstatus_to_exitcode(os.waitpid(p, 0)[1]) == 0 for p in pids)
    assert snapshot(out) in trees and [p.name for p in tmp_path.iterdir()] == ["out"]


@pytest.mark.slow
def test_check_reports_empty_folders_and_links(tmp_path, capsys):
    copy = tmp_path / "g"
    shutil.copytree(ROOT / "generated", copy)
    (copy / "int32" / "empty").mkdir()
    (copy / "lnk").symlink_to(copy / "int16")
    assert main(["generate", "--check", "--out", str(copy)]) == 1
    err = capsys.readouterr().err
    assert "extra int32/empty (a folder)" in err and "extra lnk (a symbolic link)" in err
    os.unlink(copy / "int16" / "pi16.c")
    (copy / "int16" / "pi16.c").symlink_to(ROOT / "generated" / "int16" / "pi16.c")  # same bytes, but a link
    assert (
        stale_files({"int16/pi16.c": (ROOT / "generated/int16/pi16.c").read_text()}, copy)[0]
        == "changed int16/pi16.c (a symbolic link)"
    )


@pytest.mark.slow
def test_generate_and_run_refuse_a_foreign_entry(tmp_path, capsys):
    out = tmp_path / "g"
    shutil.copytree(ROOT / "generated", out)
    (out / "int16" / "empty").mkdir()
    assert main(["generate", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "int16/empty" in err
    assert main(["run", "--out", str(out), "--report", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "int16/empty" in err
    assert (out / "int16" / "empty").is_dir() and not (tmp_path / "r").exists()
