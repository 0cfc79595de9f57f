"""Compile a rendered controller and load it with cffi (API mode, out of line).

Every build gets its own temporary folder and a unique module name. The controller source is
compiled on its own with the strict flags (``-std=c99 -pedantic -Wall -Wextra -Wconversion
-Werror``) by gcc, and checked by clang when it is installed; the cffi wrapper (which includes
Python.h) is compiled separately with ordinary flags and linked with it. The cdef comes from the
same plan as the header. The folder is removed after loading and on failure.
"""

from __future__ import annotations

import functools
import importlib.machinery
import importlib.util
import os
import shutil
import subprocess
import sysconfig
import tempfile
import uuid
from dataclasses import dataclass
from pathlib import Path

from cffi import FFI

from ctrlgen.codegen.render import HELPER_HEADER, Rendered, helper_header, render, render_harness
from ctrlgen.config_sections import THESIS_CONTROLLERS
from ctrlgen.fixed.plan import Plan

STRICT = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Wconversion", "-Werror"]
SANITIZE = ["-fsanitize=undefined", "-fno-sanitize-recover=all", "-fno-wrapv"]


class BuildError(RuntimeError):
    """A compiler failed; the message names the command, its output and the build folder."""


@dataclass
class Built:
    ffi: FFI
    lib: object
    prefix: str
    folder: Path
    plan: Plan
    module: str


def _run(cmd: list[str], folder: Path) -> None:
    try:
        res = subprocess.run(cmd, cwd=folder, capture_output=True, text=True)
    except FileNotFoundError:
        raise BuildError(f"{cmd[0]} not found on PATH: the SIL build needs it") from None
    if res.returncode != 0:
        raise BuildError(f"{' '.join(cmd)} failed:\n{res.stdout}{res.stderr}")


# Warnings newer clangs know and that do not apply to generated C (array indexing is the
# point of the estimator rows); each is passed only where the compiler accepts it.
CLANG_OPTIONAL = ["-Wno-unsafe-buffer-usage"]


@functools.cache
def clang_optional_flags(cc: str) -> tuple[str, ...]:
    """The flags of CLANG_OPTIONAL that ``cc`` accepts (probed once per compiler)."""
    ok = []
    for flag in CLANG_OPTIONAL:
        res = subprocess.run([cc, "-Werror", flag, "-x", "c", "-fsyntax-only", "-"], input="", capture_output=True, text=True)
        if res.returncode == 0:
            ok.append(flag)
    return tuple(ok)


def compilers() -> list[str]:
    """C compilers the strict build uses: gcc, and clang when present."""
    return [cc for cc in ("gcc", "clang") if shutil.which(cc)]


def write_sources(plan: Plan, folder: Path, source_dir: Path | None = None) -> Rendered:
    """Write the controller's files into ``folder`` (rendered now, or copied from
    ``source_dir`` such as generated/int32)."""
    r = render(plan)
    names = [HELPER_HEADER, *r.files]
    if source_dir is not None:
        for n in names:
            shutil.copyfile(source_dir / n, folder / n)
    else:
        (folder / HELPER_HEADER).write_text(helper_header())
        for n, text in r.files.items():
            (folder / n).write_text(text)
    return r


def build(plan: Plan, *, source_dir: Path | None = None, sanitize: bool = False, keep: bool = False) -> Built:
    """Compile ``plan``'s controller (and the SIL harness) and import it.

    The build folder is removed when the module is loaded, and on any failure (unless
    ``keep``); folders left by a ctrlgen process that was killed are removed by the next build.

    Parameters
    ----------
    source_dir : Path, optional
        Take the controller's .h/.c from here (e.g. generated/int32) instead of rendering.
    sanitize : bool
        Build controller and harness with UBSan (-fsanitize=undefined -fno-sanitize-recover=all
        -fno-wrapv); a report aborts the process, so run such builds in a subprocess.
    """
    if shutil.which("gcc") is None:
        raise BuildError("gcc not found on PATH: the SIL build needs it")
    sweep_stale_folders()
    folder = Path(tempfile.mkdtemp(prefix=f"{FOLDER_PREFIX}{os.getpid()}-{plan.controller}{plan.word}-"))
    try:
        built = _build_in(folder, plan, source_dir, sanitize)
    except BaseException:
        if not keep:
            shutil.rmtree(folder, ignore_errors=True)
        raise
    if not keep:
        shutil.rmtree(folder, ignore_errors=True)
    return built


FOLDER_PREFIX = "ctrlgen-"


def sweep_stale_folders() -> None:
    """Remove build folders whose ctrlgen process no longer exists (killed mid-build). Only
    folders of this user, named ctrlgen-PID-..., holding nothing but build files."""
    root = Path(tempfile.gettempdir())
    for p in root.glob(f"{FOLDER_PREFIX}*-*"):
        pid = p.name[len(FOLDER_PREFIX) :].split("-", 1)[0]
        if not pid.isdigit() or _alive(int(pid)) or p.is_symlink() or not p.is_dir():
            continue
        try:
            if p.stat().st_uid != os.getuid() or any(
                not f.is_file() or f.is_symlink() or not _build_file(f.name) for f in p.iterdir()
            ):
                continue
            shutil.rmtree(p)
        except OSError:
            continue


def _build_file(name: str) -> bool:
    stem = name.split(".", 1)[0]
    return (
        name.startswith(("_ctrlgen_", "sil_harness.", HELPER_HEADER))
        or stem.rstrip("0123456789") in THESIS_CONTROLLERS
        or stem.endswith("_check")
    )


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _build_in(folder: Path, plan: Plan, source_dir: Path | None, sanitize: bool) -> Built:
    rendered = write_sources(plan, folder, source_dir)
    prefix = rendered.prefix
    harness, harness_cdef = render_harness(rendered)
    (folder / "sil_harness.c").write_text(harness)
    module = f"_ctrlgen_{prefix}_{uuid.uuid4().hex[:10]}"
    extra = SANITIZE if sanitize else []
    for cc in compilers():
        out = f"{prefix}.{cc}.o"
        _run([cc, *STRICT, "-O2", "-fPIC", *extra, "-c", f"{prefix}.c", "-o", out], folder)
    _run(
        ["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", "-fPIC", *extra, "-c", "sil_harness.c", "-o", "sil_harness.o"],
        folder,
    )
    ffi = FFI()
    ffi.cdef(rendered.cdef + harness_cdef)
    ffi.set_source(module, f'#include "{prefix}.h"', compiler_verbose=False)
    ffi.emit_c_code(str(folder / f"{module}.c"))
    include = sysconfig.get_paths()["include"]
    # the glue between Python and the C (cffi): compiled without optimization, as it only converts
    # arguments; the controller and the harness are compiled with -O2 above
    _run(["gcc", "-O0", "-fPIC", f"-I{include}", "-I.", *extra, "-c", f"{module}.c", "-o", f"{module}.o"], folder)
    so = folder / f"{module}{sysconfig.get_config_var('EXT_SUFFIX')}"
    _run(["gcc", "-shared", *extra, f"{module}.o", f"{prefix}.gcc.o", "sil_harness.o", "-lm", "-o", so.name], folder)
    spec = importlib.util.spec_from_file_location(module, so, loader=importlib.machinery.ExtensionFileLoader(module, str(so)))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return Built(ffi=mod.ffi, lib=mod.lib, prefix=prefix, folder=folder, plan=plan, module=module)


def compile_cxx(folder: Path, prefix: str) -> None:
    """Check that the header compiles as C++ (g++ -std=c++11, warnings as errors)."""
    src = folder / f"{prefix}_check.cpp"
    src.write_text(f'#include "{prefix}.h"\nint main() {{ {prefix}_state st; {prefix}_init(&st); return 0; }}\n')
    _run(["g++", "-std=c++11", "-pedantic", "-Wall", "-Wextra", "-Werror", "-fsyntax-only", src.name], folder)
