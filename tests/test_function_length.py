"""Every function of generator/ and sil/ fits on a screen: at most 60 lines, decorators aside,
from its ``def`` to its last line (its docstring included)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MAX_LINES = 60

# Functions over the limit, by file (relative to the checkout) and name: none. A new entry
# needs a reason stronger than convenience; one that fits is to leave (tested below).
ALLOWED: set[tuple[str, str]] = set()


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


def test_a_long_function_is_found(tmp_path, monkeypatch):
    """The measure itself: a 61-line function is over the limit, a 60-line one is not."""
    body = "\n".join(f"    x{i} = {i}" for i in range(59))
    (tmp_path / "generator").mkdir()
    (tmp_path / "sil").mkdir()
    (tmp_path / "generator" / "m.py").write_text(f"def fits():\n{body}\n\n\ndef long():\n{body}\n    return x0\n")
    monkeypatch.setattr(__import__(__name__), "ROOT", tmp_path)
    assert {k: n for k, n in _lengths().items()} == {("generator/m.py", "fits"): 60, ("generator/m.py", "long"): 61}
