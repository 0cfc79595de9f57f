"""CLI hygiene: --version, usage on a bare call, conflicting flags, any locale and encoding,
a closed or full stdout, a full disk; each a clean exit, errors in one line."""

import errno
import os
import subprocess
import sys
from pathlib import Path

import pytest

import ctrlgen.codegen.outdir as outdir
from ctrlgen.cli import main
from ctrlgen.codegen.render import ctrlgen_version

EXE = Path(sys.executable).with_name("ctrlgen")
needs_exe = pytest.mark.skipif(not EXE.exists(), reason="console script not installed")


def test_version_and_bare_call(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out == f"ctrlgen {ctrlgen_version()}\n"
    assert main([]) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err.startswith("usage: ctrlgen") and "generate" in cap.err and "sil" in cap.err


def test_conflicting_flags_are_refused_before_any_work(capsys):
    assert main(["plan", "--max-error-u", "1e-3", "--word", "16"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--word" in err and "--max-error-u" in err


@pytest.mark.slow
@needs_exe
@pytest.mark.parametrize(
    "env", [{"LC_ALL": "C", "PYTHONUTF8": "0"}, {"PYTHONIOENCODING": "ascii"}, {"PYTHONIOENCODING": "latin-1"}]
)
def test_thesis_table_in_any_encoding(env):
    res = subprocess.run([EXE, "thesis"], capture_output=True, env=os.environ | env)
    assert res.returncode == 0 and res.stderr == b""
    text = res.stdout.decode("latin-1")
    assert "-0.6511+/-11.4119i" in text or "-0.6511\xb111.4119i" in text


@pytest.mark.slow
@needs_exe
def test_closed_and_full_stdout_are_one_line():
    closed = subprocess.run(f"'{EXE}' thesis >&-", shell=True, capture_output=True, text=True)
    assert closed.returncode == 2 and closed.stderr.count("\n") == 1 and "stdout is closed" in closed.stderr
    full = subprocess.run(f"'{EXE}' design --json > /dev/full", shell=True, capture_output=True, text=True)
    assert full.returncode == 2 and full.stderr == "ctrlgen: error: <stdout>: No space left on device\n"
    pipe = subprocess.Popen([EXE, "design", "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    pipe.stdout.close()  # the reader went away
    assert pipe.wait() == 1 and pipe.stderr.read() == b""


@pytest.mark.slow
def test_full_disk_while_generating_names_the_file_and_keeps_the_tree(tmp_path, monkeypatch, capsys):
    out = tmp_path / "g"
    assert main(["generate", "--out", str(out)]) == 0
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    capsys.readouterr()
    calls = {"n": 0}

    class Full:
        def __init__(self, *a, **k):
            calls["n"] += 1
            self.f = open(*a, **k)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.f.close()

        def write(self, data):
            if calls["n"] >= 5:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            return self.f.write(data)

    monkeypatch.setattr(outdir, "open", Full, raising=False)
    assert main(["generate", "--out", str(out), "--config", str(_changed(tmp_path))]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "No space left on device" in err and str(tmp_path) in err
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def _changed(tmp_path: Path) -> Path:
    cfg = tmp_path / "c.toml"
    cfg.write_text("[signals]\nr_max = 2.0\n")
    return cfg
