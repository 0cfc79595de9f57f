"""Every function of generator/ and sil/ fits on a screen: at most 60 lines, decorators aside,
from its ``def`` to its last line (its docstring included)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MAX_LINES = 60

# Functions still over the limit, by file (relative to the checkout) and name: they are being
# split. The list is to be emptied, and a function that fits is to leave it (tested below).
ALLOWED = {
    ("generator/design/designs.py", "design_to_json"),
    ("generator/fixed/plan.py", "_plan_once"),
    ("generator/realization/program.py", "_pid_program"),
    ("generator/realization/program.py", "_pfoh_lqg_program"),
}


def _lengths() -> dict[tuple[str, str], int]:
    """(file, function name) -> lines, of every function and method (nested ones too)."""
    out = {}
    for folder in ("generator", "sil"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), rel)):
                if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                    key = (rel, node.name)
                    out[key] = max(out.get(key, 0), node.end_lineno - node.lineno + 1)
    return out


def test_no_function_over_60_lines():
    long = {key: n for key, n in _lengths().items() if n > MAX_LINES and key not in ALLOWED}
    assert not long, "split by what each part decides: " + ", ".join(
        f"{f}:{name} ({n} lines)" for (f, name), n in sorted(long.items())
    )


def test_the_allowed_list_holds_only_long_functions():
    lengths = _lengths()
    fit = sorted(key for key in ALLOWED if lengths.get(key, 0) <= MAX_LINES)
    assert not fit, f"these fit now (or are gone): take them off ALLOWED: {fit}"
