"""What changed between two generated trees: files, lines, integers and formats, and what the
changed integers do to the error bounds (recomputed from the plan with those integers).

``ctrlgen generate --check`` prints :func:`format_diff`; the report's diff page shows the same
:class:`TreeDiff`."""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

from ctrlgen.codegen.trace import INT_CONST, coefficient_links, int_value, line_targets
from ctrlgen.errors import ConfigError
from ctrlgen.validate import read_text

_COEF = re.compile(INT_CONST)
_FMT = re.compile(r"^\s*\*\s+(input|output|state|temp)\s+(\w+)\s+(Q-?\d+\.\d+)\s+\|x\| <= (\S+)")


@dataclass
class IntegerChange:
    file: str
    line: int
    target: str | None
    source: str | None
    var: str | None
    old: int
    new: int
    lsbs: int | None = None
    """Change in units of the integer's last place (new - old)."""


@dataclass
class FileDiff:
    path: str
    status: str  # changed, missing (only in the reference), extra (only in the other tree)
    unified: list[str] = field(default_factory=list)
    integers: list[IntegerChange] = field(default_factory=list)
    formats: list[tuple[str, str, str]] = field(default_factory=list)
    """(variable, reference format, other format)"""
    comments_only: bool = False
    """Both texts are C and equal with their comments removed."""


_COMMENT = re.compile(r"/\*.*?\*/|//[^\n]*", re.S)


def _code(text: str) -> str:
    """C text without comments and trailing blanks (what the compiler reads)."""
    return "\n".join(line.rstrip() for line in _COMMENT.sub("", text).split("\n"))


@dataclass
class BoundChange:
    prefix: str
    reference: dict[str, float]
    other: dict[str, float]


@dataclass
class TreeDiff:
    reference: str
    other: str
    files: list[FileDiff]
    bounds: list[BoundChange]

    @property
    def clean(self) -> bool:
        return not self.files

    def summary(self) -> str:
        """One line: whether only comments differ, and how many integers and formats do."""
        ints = sum(len(f.integers) for f in self.files)
        fmts = sum(len(f.formats) for f in self.files)
        code = [f.path for f in self.files if not f.comments_only and f.path != "manifest.json"]
        n = len(self.files)
        if not code:
            return f"comments only: {ints} integers, {fmts} formats ({n} file(s) differ in comments and hashes)"
        return f"code differs in {len(code)} file(s): {ints} integers, {fmts} formats ({n} file(s) differ in all)"


def _formats(text: str) -> dict[str, str]:
    return {m.group(2): m.group(3) for m in map(_FMT.match, text.splitlines()) if m}


def _integer_changes(path: str, ref: list[str], other: list[str], plan) -> list[IntegerChange]:
    if len(ref) != len(other):
        pairs = []
        sm = difflib.SequenceMatcher(a=ref, b=other, autojunk=False)
        for tag, i1, i2, j1, j2 in sm.get_opcodes():
            if tag == "replace" and i2 - i1 == j2 - j1:
                pairs += list(zip(range(i1, i2), range(j1, j2)))
    else:
        pairs = [(i, i) for i in range(len(ref)) if ref[i] != other[i]]
    owner = line_targets(ref, {a.target for a in plan.assigns}) if plan is not None else {}
    links = coefficient_links(plan, ref, owner) if plan is not None else {}
    out = []
    for i, j in pairs:
        a, b = [int_value(m) for m in _COEF.finditer(ref[i])], [int_value(m) for m in _COEF.finditer(other[j])]
        if len(a) != len(b):
            continue
        for x, y in zip(a, b):
            if x == y:
                continue
            link = links.get(i + 1, {}).get(abs(x))
            target, source, var = None, None, None
            if link is not None:
                target, jdx = link.href[3:].rsplit("-", 1)
                term = plan.assign(target).terms[int(jdx)]
                source, var = term.source, term.var
            out.append(IntegerChange(path, i + 1, target, source, var, x, y, y - x))
    return out


def bounds_with(design, plan, changes: list[IntegerChange]) -> dict[str, float] | None:
    """The plan's error bounds recomputed with some coefficient integers replaced."""
    try:
        from ctrlgen.fixed.plan import bounds_with as plan_bounds_with

        new = {(c.target, c.old): c.new for c in changes if c.target}
        assigns = tuple(
            replace(a, terms=tuple(replace(t, coef=new.get((a.target, t.coef), t.coef)) for t in a.terms)) for a in plan.assigns
        )
        both = plan_bounds_with(plan, assigns)
        if both is None:
            return {"unstable": 1.0}
        out = {f"error_bound_{z}": v for z, v in both[0].items()}
        out |= {f"coefficient_error_bound_{z}": v for z, v in both[1].items()}
        return out
    except Exception:  # a numeric failure of the recomputation: show the integers without the bounds
        return None


def plan_bounds(plan) -> dict[str, float]:
    return {f"error_bound_{z}": plan.error_bound[z] for z in ("u", "y1", "y2")} | {
        f"coefficient_error_bound_{z}": plan.coefficient_error_bound[z] for z in ("u", "y1", "y2")
    }


def diff_trees(reference: dict[str, str], other: Path, design=None, plans: dict | None = None, label: str = "") -> TreeDiff:
    """``reference`` (relative path -> text, what the config generates) against folder ``other``.

    ``plans`` maps a file's prefix (pi32, ...) to its plan, for naming changed integers and
    recomputing the bounds."""
    plans = plans or {}
    files: list[FileDiff] = []
    on_disk = {p.relative_to(other).as_posix() for p in other.rglob("*") if p.is_file()} if other.is_dir() else set()
    for rel in sorted(set(reference) | on_disk):
        if rel not in on_disk:
            files.append(FileDiff(rel, "missing"))
            continue
        if rel not in reference:
            files.append(FileDiff(rel, "extra"))
            continue
        try:
            text = read_text(other / rel, rel, 16 << 20)
        except ConfigError:
            files.append(FileDiff(rel, "changed", ["(not readable as UTF-8 text of at most 16 MiB)"]))
            continue
        ref = reference[rel]
        if text == ref:
            continue
        a, b = ref.split("\n"), text.split("\n")
        fd = FileDiff(
            rel, "changed", list(difflib.unified_diff(a, b, f"(this config)/{rel}", f"{label or other}/{rel}", n=1, lineterm=""))
        )
        stem = Path(rel).stem
        fd.integers = _integer_changes(rel, a, b, plans.get(stem))
        fa, fb = _formats(ref), _formats(text)
        fd.formats = [(v, fa.get(v, "-"), fb.get(v, "-")) for v in sorted(set(fa) | set(fb)) if fa.get(v) != fb.get(v)]
        fd.comments_only = rel.endswith((".c", ".h")) and _code(ref) == _code(text)
        files.append(fd)
    bounds = []
    for stem, plan in plans.items():
        ch = [c for f in files for c in f.integers if Path(f.path).stem == stem]
        if ch and design is not None:
            other_b = bounds_with(design, plan, ch)
            if other_b is not None:
                bounds.append(BoundChange(stem, plan_bounds(plan), other_b))
    return TreeDiff("generated by this config", str(label or other), files, bounds)


def format_diff(d: TreeDiff, max_lines: int = 40) -> str:
    """The diff as terminal text."""
    if d.clean:
        return f"{d.other}: identical to what the config generates\n"
    out = [d.summary()]
    for f in d.files:
        out.append(f"{f.status} {f.path}")
        for c in f.integers:
            where = f"{c.target} := ... + ({c.source}) * {c.var} + ..." if c.target else "unattributed constant"
            out.append(f"  line {c.line}: integer {c.old} -> {c.new} ({c.lsbs:+d} LSB), {where}")
        for v, a, b in f.formats:
            out.append(f"  format of {v}: {a} -> {b}")
        shown = f.unified[:max_lines]
        out += ["  " + line for line in shown]
        if len(f.unified) > max_lines:
            out.append(f"  ... {len(f.unified) - max_lines} more diff lines")
    for b in d.bounds:
        if "unstable" in b.other:
            out.append(f"{b.prefix}: with these integers the closed loop is UNSTABLE")
            continue
        for k in ("error_bound_u", "error_bound_y2", "coefficient_error_bound_u", "coefficient_error_bound_y2"):
            if abs(b.reference[k] - b.other[k]) > 1e-9 * abs(b.reference[k]):
                out.append(f"{b.prefix}: {k} {b.reference[k]:.6g} -> {b.other[k]:.6g}")
    return "\n".join(out) + "\n"
