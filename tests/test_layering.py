"""The import graph follows the data flow: config -> design -> realization -> fixed-point plan
-> code generation -> SIL (and its report). A module may import its own stage, the stages
before it and the shared modules (config and the [[controller]] tables, errors, exact arithmetic, jsonio, validate); never a
later stage. The one exception is the controller-kind registry (``ctrlgen.kinds``): each kind
is defined there once, its design, program, float reference and templates together, so every
stage may consult it and it may reach into any stage of the generator (never the SIL)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
# generator/ is the package ctrlgen, sil/ is ctrlgen.sil
FOLDERS = {"generator": "ctrlgen", "sil": "ctrlgen.sil"}
ORDER = ["shared", "design", "realization", "fixed", "codegen", "cli", "sil"]
SHARED = {
    "ctrlgen",
    "ctrlgen.config",
    "ctrlgen.controller_config",
    "ctrlgen.errors",
    "ctrlgen.exact",
    "ctrlgen.jsonio",
    "ctrlgen.numbers",
    "ctrlgen.cache",
    "ctrlgen.fingerprint",
    "ctrlgen.pool",
    "ctrlgen.validate",
}
REGISTRY = "ctrlgen.kinds"
FACADES = {
    "ctrlgen.cli",
    "ctrlgen.cli_options",
    "ctrlgen.api",
    "ctrlgen.threads",
}  # the command line and the Python API: on top of the generator's stages


def _stage(module: str) -> str:
    """The stage a ctrlgen module belongs to."""
    if module in SHARED:
        return "shared"
    if module in FACADES:
        return "cli"
    if module == REGISTRY:
        return "codegen"  # it may use every generator stage
    parts = module.split(".")
    if parts[1] in ORDER:
        return parts[1]
    raise AssertionError(f"{module}: not in a stage folder (generator/<stage>/ or sil/)")


def _modules() -> dict[str, Path]:
    out = {}
    for folder, package in FOLDERS.items():
        for path in (ROOT / folder).rglob("*.py"):
            rel = path.relative_to(ROOT / folder).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            name = ".".join([package, *parts])
            if folder == "generator" and parts and parts[0] == "sil":
                continue
            out[name] = path
    return out


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path}: relative import (use ctrlgen.<stage>.<module>)"
            found.add(node.module or "")
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
    return found


def _own(names: set[str]) -> set[str]:
    return {name for name in names if name == "ctrlgen" or name.startswith("ctrlgen.")}


MODULES = _modules()


def test_every_module_is_in_a_stage():
    for name in MODULES:
        _stage(name)
    assert {_stage(n) for n in MODULES} == set(ORDER)


@pytest.mark.parametrize("name", sorted(MODULES))
def test_imports_follow_the_data_flow(name):
    mine = ORDER.index(_stage(name))
    late = sorted(m for m in _own(_imports(MODULES[name])) if m != REGISTRY and ORDER.index(_stage(m)) > mine)
    assert not late, f"{name} ({_stage(name)}) imports later stages: {late}"


@pytest.mark.slow
def test_nothing_imports_the_folder_names():
    """generator/ and sil/ are folders, not packages: an import of them works only by accident
    (from the checkout's root) and never from an installed wheel."""
    for path in [*MODULES.values(), *(ROOT / "tests").glob("*.py")]:
        wrong = sorted(m for m in _imports(path) if m.split(".")[0] in FOLDERS)
        assert not wrong, f"{path.name}: {wrong}"
