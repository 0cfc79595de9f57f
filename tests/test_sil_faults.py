"""A SIL run survives its C: tampered controllers (endless loop, wild pointer, exit(0),
printf in the step) each give one line naming the controller and the step reached, exit 1,
within the run's time limit; --json stays JSON; no build folder is left behind."""

import hashlib
import json
import shutil
import tempfile
from pathlib import Path

import pytest

from ctrlgen.cli import main
from ctrlgen.sil.build import BuildError, build, sweep_stale_folders
from ctrlgen.sil.child import time_limit

ROOT = Path(__file__).resolve().parent.parent
STEPS = 2191  # thesis scenario, 60 s at h = 0.0274 s

# injected at the top of pi32_step; the count makes the fault happen at step 100
FAULTS = {
    "loop": ("", "for (;;) {\n        }", "did not finish within"),
    # an address in kernel space: a null page can be mapped (some sandboxes), this one never is
    "bad_pointer": ("", "int *volatile p = (int *)(UINTPTR_MAX - 65535u);\n        *p = 1;", "crashed (SIGSEGV)"),
    "exit": ("#include <stdlib.h>\n", "exit(0);", "exited (status 0)"),
    "printf": ("#include <stdio.h>\n", 'printf("step\\n");', "bytes to stdout"),
}


def _tampered(tmp_path: Path, fault: str) -> Path:
    include, body, _ = FAULTS[fault]
    d = tmp_path / "g"
    shutil.copytree(ROOT / "generated", d)
    c = d / "int32" / "pi32.c"
    text = c.read_text()
    anchor = "    int64_t acc;\n"
    assert anchor in text
    inject = f"    static int calls = 0;\n    if (++calls == 100) {{\n        {body}\n    }}\n"
    c.write_text(include + text.replace(anchor, anchor + inject, 1))
    m = json.loads((d / "manifest.json").read_text())
    m["files"]["int32/pi32.c"] = hashlib.sha256(c.read_bytes()).hexdigest()  # the manifest updated to match
    (d / "manifest.json").write_text(json.dumps(m))
    return d


@pytest.fixture
def private_tmp(tmp_path, monkeypatch):
    t = tmp_path / "tmpdir"
    t.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(t))
    return t


@pytest.mark.slow
@pytest.mark.parametrize("fault", list(FAULTS))
def test_tampered_c_is_one_line_naming_controller_and_step(tmp_path, private_tmp, capsys, fault):
    d = _tampered(tmp_path, fault)
    assert main(["sil", "--from", str(d), "--controller", "pi", "--word", "32", "--json"]) == 1
    cap = capsys.readouterr()
    assert cap.err.count("\n") == 1 and "pi32" in cap.err and FAULTS[fault][2] in cap.err, cap.err
    if fault != "printf":  # the printf run completes; the others stop in the faulty step
        assert f"in step 100 of {STEPS}" in cap.err, cap.err
    if fault == "loop":
        assert f"{time_limit(STEPS):.3g} s" in cap.err
    out = json.loads(cap.out)  # stdout is still JSON, and says what went wrong
    assert out["pi"]["within_bounds"] is False and "pi32" in out["pi"]["error"]
    assert list(private_tmp.iterdir()) == []  # no build folder left


def test_a_failed_compile_leaves_no_build_folder(tmp_path, private_tmp, capsys):
    d = _tampered(tmp_path, "loop")
    c = d / "int32" / "pi32.c"
    c.write_text(c.read_text() + "int unused_and_wrong(void) { return 1.5; }\n")
    m = json.loads((d / "manifest.json").read_text())
    m["files"]["int32/pi32.c"] = hashlib.sha256(c.read_bytes()).hexdigest()
    (d / "manifest.json").write_text(json.dumps(m))
    assert main(["sil", "--from", str(d), "--controller", "pi", "--word", "32"]) == 1
    assert "-Werror" in capsys.readouterr().err
    assert list(private_tmp.iterdir()) == []


def test_missing_compiler_is_one_line_and_leaves_nothing(private_tmp, monkeypatch, nominal, plans32_16):
    monkeypatch.setattr(shutil, "which", lambda name: None)
    with pytest.raises(BuildError, match="gcc not found"):
        build(plans32_16[("pi", 32)])
    assert list(private_tmp.iterdir()) == []


def test_folders_of_a_killed_build_are_swept(private_tmp):
    import os

    dead = _dead_pid()
    stale = private_tmp / f"ctrlgen-{dead}-pi32-abc"
    stale.mkdir()
    (stale / "pi32.c").write_text("")
    (stale / "sil_harness.c").write_text("")
    foreign = private_tmp / f"ctrlgen-{dead}-pi32-xyz"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("mine")  # not a build file: kept
    live = private_tmp / f"ctrlgen-{os.getpid()}-pi32-def"
    live.mkdir()
    sweep_stale_folders()
    assert sorted(p.name for p in private_tmp.iterdir()) == sorted([foreign.name, live.name])


def _dead_pid() -> int:
    import subprocess

    p = subprocess.Popen(["true"])
    p.wait()
    return p.pid


@pytest.mark.slow
def test_ctrl_c_stops_the_run_and_its_child_cleanly(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    exe = Path(sys.executable).with_name("ctrlgen")
    if not exe.exists():
        pytest.skip("console script not installed")
    d = _tampered(tmp_path, "loop")
    tmp = tmp_path / "tmpdir"
    tmp.mkdir()
    proc = subprocess.Popen(
        [exe, "sil", "--from", str(d), "--controller", "pi", "--word", "32"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=os.environ | {"TMPDIR": str(tmp)},
    )
    # wait until the worker runs the endless loop: the build folder is gone by then
    for _ in range(600):
        time.sleep(0.1)
        kids = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True, text=True).stdout.split()
        if kids and not list(tmp.iterdir()):
            break
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and err == "ctrlgen: error: interrupted\n", err
    assert list(tmp.iterdir()) == []
    for pid in kids:
        assert not Path(f"/proc/{pid}").exists() or "Z" in Path(f"/proc/{pid}/stat").read_text().split(")")[1].split()[0]
