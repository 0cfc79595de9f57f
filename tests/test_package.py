"""The wheel: built from the checkout, installed (not editable) into a fresh venv, and run from an
empty folder, so that nothing can come from the checkout: the templates travel inside it."""

from __future__ import annotations

import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _run(*cmd, cwd, ok=True):
    proc = subprocess.run([str(c) for c in cmd], cwd=cwd, capture_output=True, text=True, timeout=600)
    if ok and proc.returncode != 0:
        raise AssertionError(f"{cmd}: exit {proc.returncode}\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    return proc


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    """A venv with only the wheel installed; its dependencies (numpy, scipy, ...) are borrowed from
    the test's own environment by a .pth line, so the test needs no download."""
    base = tmp_path_factory.mktemp("wheel")
    _run(sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", base / "dist", ROOT, cwd=base)
    (wheel,) = (base / "dist").glob("ctrlgen-*.whl")
    venv = base / "venv"
    _run(sys.executable, "-m", "venv", "--without-pip", venv, cwd=base)
    python = venv / "bin" / "python"
    _run(sys.executable, "-m", "pip", "--python", python, "install", "-q", "--no-deps", "--no-index", wheel, cwd=base)
    purelib = Path(_run(python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])", cwd=base).stdout.strip())
    deps = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (purelib / "zz_test_dependencies.pth").write_text("".join(f"{p}\n" for p in sorted(deps)))
    work = base / "empty"
    work.mkdir()
    return venv, purelib, work


def _c_files(folder: Path) -> set[str]:
    """The templates and the static C files below ``folder``."""
    return {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.suffix in (".j2", ".h", ".c")}


@pytest.mark.slow
@pytest.mark.xdist_group("package-wheel")
def test_wheel_carries_the_templates_and_one_package(fresh):
    venv, purelib, work = fresh
    assert sorted(p.name for p in purelib.iterdir() if p.is_dir() and not p.name.endswith(".dist-info")) == ["ctrlgen"]
    shipped = _c_files(purelib / "ctrlgen" / "templates")
    in_checkout = _c_files(ROOT / "templates")
    assert "static/ctrlgen_fixed.h" in shipped and "static/f64.h" in shipped
    assert shipped == in_checkout
    assert (purelib / "ctrlgen" / "design" / "thesis_table.toml").is_file()  # the data of `ctrlgen thesis`
    where = _run(
        venv / "bin" / "python", "-c", "import ctrlgen, ctrlgen.sil; print(ctrlgen.__file__, ctrlgen.sil.__file__)", cwd=work
    ).stdout
    assert str(ROOT) not in where and where.count(str(purelib)) == 2


@pytest.mark.slow
@pytest.mark.xdist_group("package-wheel")
def test_generate_and_sil_from_an_empty_folder(fresh):
    venv, _purelib, work = fresh
    ctrlgen = venv / "bin" / "ctrlgen"
    assert _run(ctrlgen, "--version", cwd=work).stdout.startswith("ctrlgen ")
    _run(ctrlgen, "generate", "--out", "x", cwd=work)
    # the wheel renders the committed C byte for byte
    for path in (ROOT / "generated").rglob("*"):
        if path.is_file():
            assert (work / "x" / path.relative_to(ROOT / "generated")).read_bytes() == path.read_bytes(), path
    for word in (32, 16):
        out = _run(ctrlgen, "sil", "--from", "x", "--controller", "pid", "--word", word, cwd=work).stdout
        assert out.startswith(f"pid{word} thesis: ") and "bit-true diff 0," in out and out.endswith(": ok\n"), out


@pytest.mark.slow
@pytest.mark.xdist_group("package-wheel")
def test_missing_template_is_an_internal_error(fresh, tmp_path):
    venv, purelib, work = fresh
    template = purelib / "ctrlgen" / "templates" / "pi.h.j2"
    saved = template.read_bytes()
    template.unlink()
    try:
        proc = _run(venv / "bin" / "ctrlgen", "generate", "--out", tmp_path / "y", cwd=work, ok=False)
    finally:
        template.write_bytes(saved)
    assert proc.returncode == 1
    assert proc.stderr.strip().splitlines() == [
        f"ctrlgen: error: internal error: template {template} is missing (a broken installation)"
    ]
    assert not (tmp_path / "y").exists()
