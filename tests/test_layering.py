"""The import graph follows the data flow: config -> design -> realization -> fixed-point plan
-> the kind registry -> code generation -> the pipeline -> the command line -> SIL (its core,
then its rooms: targets, checks, campaigns, the review, and the commands on top). A module may
import its own stage, the stages before it and the shared modules (config and the
[[controller]] tables, errors, exact arithmetic, jsonio, validate); never a later stage. The
registry (``ctrlgen.kinds``) is consulted from above: the stages before it are handed what they
need of a kind. And no module imports itself back through others: the graph has no circle,
counting the imports inside functions."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
# generator/ is the package ctrlgen, sil/ is ctrlgen.sil
FOLDERS = {"generator": "ctrlgen", "sil": "ctrlgen.sil"}
ORDER = [
    "shared",
    "design",
    "realization",
    "fixed",
    "kinds",
    "codegen",
    "pipeline",
    "cli",
    "sil",
    "sil.target",
    "sil.checks",
    "sil.campaign",
    "sil.review",
    "sil.top",
]
# the rooms of the SIL stage, above its core (sil/*.py): each may use the core and the rooms before it
SIL_ROOMS = {"target", "checks", "campaign", "review"}
SIL_TOP = {
    "ctrlgen.sil.commands",
    "ctrlgen.sil.api",
    "ctrlgen.sil.docs_tables",
}  # the commands, the Python API, the docs tables, sil/bench/
SHARED = {
    "ctrlgen",
    "ctrlgen.config",
    "ctrlgen.controller_config",
    "ctrlgen.config_rules",
    "ctrlgen.config_sections",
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
PIPELINE = "ctrlgen.pipeline"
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
        return "kinds"
    if module == PIPELINE:
        return "pipeline"
    parts = module.split(".")
    if module in SIL_TOP or parts[:3] == ["ctrlgen", "sil", "bench"]:
        return "sil.top"
    if parts[1] == "sil" and len(parts) > 2 and parts[2] in SIL_ROOMS:
        return f"sil.{parts[2]}"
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
    late = sorted(m for m in _own(_imports(MODULES[name])) if ORDER.index(_stage(m)) > mine)
    assert not late, f"{name} ({_stage(name)}) imports later stages: {late}"


@pytest.mark.slow
def test_nothing_imports_the_folder_names():
    """generator/ and sil/ are folders, not packages: an import of them works only by accident
    (from the checkout's root) and never from an installed wheel."""
    for path in [*MODULES.values(), *(ROOT / "tests").glob("*.py")]:
        wrong = sorted(m for m in _imports(path) if m.split(".")[0] in FOLDERS)
        assert not wrong, f"{path.name}: {wrong}"


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iteratively)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        x = stack.pop()
                        on.discard(x)
                        comp.append(x)
                        if x == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
            elif w not in index:
                index[w] = low[w] = len(index)
                stack.append(w)
                on.add(w)
                work.append((w, iter(sorted(graph.get(w, ())))))
            elif w in on:
                low[v] = min(low[v], index[w])
    return out


def _graph(modules: dict[str, Path]) -> dict[str, set[str]]:
    """module -> the project modules it imports (``from pkg import mod`` names the module)."""
    graph = {}
    for name, path in modules.items():
        deps = set()
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.ImportFrom) and node.module:
                for alias in node.names:
                    full = f"{node.module}.{alias.name}"
                    deps.add(full if full in modules else node.module)
            elif isinstance(node, ast.Import):
                deps.update(alias.name for alias in node.names)
        graph[name] = {d for d in deps if d in modules and d != name}
    return graph


def test_no_import_circle():
    assert _circles(_graph(MODULES)) == []


def test_a_circle_is_found(tmp_path):
    """Two modules that import each other, one of them inside a function, are one circle."""
    (tmp_path / "a.py").write_text("import ctrlgen.b\n")
    (tmp_path / "b.py").write_text("def f():\n    from ctrlgen.a import x\n")
    (tmp_path / "c.py").write_text("import ctrlgen.a\n")
    modules = {f"ctrlgen.{n}": tmp_path / f"{n}.py" for n in "abc"}
    assert _circles(_graph(modules)) == [["ctrlgen.a", "ctrlgen.b"]]
    real = _graph(MODULES)
    real["ctrlgen.errors"].add("ctrlgen.sil.commands")  # the commands reach the errors
    assert ["ctrlgen.errors", "ctrlgen.sil.commands"] == [
        m for m in max(_circles(real), key=len) if m in ("ctrlgen.errors", "ctrlgen.sil.commands")
    ]


READERS = {"config.py", "config_sections.py", "config_rules.py", "controller_config.py", "kinds.py"}


def test_the_registry_answers_nobody_asks_strings():
    """The plant model and the thesis controller names are spelled only by the config reader
    and the registry; everywhere else a typed field answers (``Plant.thesis``,
    ``ControllerSpec.ramp``, ``THESIS_CONTROLLERS``)."""
    asked = [
        f"{path.relative_to(ROOT)}:{n}"
        for path in MODULES.values()
        if path.name not in READERS or path.parent != ROOT / "generator"
        for n, line in enumerate(path.read_text().splitlines(), 1)
        if '"two_mass"' in line or '"pfoh_lqg"' in line
    ]
    assert asked == []
