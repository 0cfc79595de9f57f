"""MISRA C:2012 check of the generated C with cppcheck's MISRA addon.

``python -m ctrlgen.sil.checks.misra [DIR]`` runs ``cppcheck --addon=misra`` on every controller of DIR
(default generated/; its int32/ and int16/ folders, each source with the headers it includes)
and prints one row per rule found: its category, the number of findings, the files, and the
written justification of the deviation. No rule texts are needed (cppcheck names the rule).

Exit status 0 when no mandatory rule is violated and every finding has its justification in
:data:`DEVIATIONS` (a required rule only where its deviation says); 1 otherwise; 2 for a folder
without generated C.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ctrlgen.sil.checks.results import analysis_parser, write_results

GENERATED = Path(__file__).resolve().parents[2] / "generated"
WORD_DIRS = ("int32", "int16")

# MISRA C:2012 (with amendments 1 and 2): the mandatory and the advisory rules; all others are required
MANDATORY = frozenset("9.1 13.6 17.3 17.4 17.6 19.1 21.13 21.17 21.18 21.19 21.20 22.2 22.4 22.5 22.6".split())
ADVISORY = frozenset(
    "1.2 2.3 2.4 2.5 2.6 2.7 4.2 5.9 8.7 8.9 8.11 8.13 10.5 11.4 11.5 12.1 12.3 12.4 13.3 13.4 "
    "15.1 15.4 15.5 17.5 17.8 18.4 18.5 19.2 20.1 20.5 20.10 21.12".split()
)


@dataclass(frozen=True)
class Deviation:
    why: str
    files: frozenset[str] | None = None  # where it may occur (None: anywhere)
    line: str | None = None  # text the offending line must contain (None: any line)


DEVIATIONS = {
    "10.1": Deviation(
        "required; ctrlgen_asr_i64/_i32 only: floor(x / 2^s) as x >> s for x >= 0 and ~(~x >> s) for x < 0 shifts "
        "a signed but never negative operand, so C99 defines it, and gcc and clang emit one arithmetic shift for it. "
        "The forms on unsigned words (x with its sign bit flipped, shifted, less 2^(63-s)) cost 15 % (Cortex-M4, "
        "pfoh_lqg32 942 against 821 instructions per step at -Os) to 30 % (Cortex-M0+, 5530 against 4204) more "
        "with gcc, measured by python -m ctrlgen.sil.target --cost.",
        frozenset({"ctrlgen_fixed.h"}),
        "~(~x >> s)",
    ),
    "8.7": Deviation(
        "<prefix>_init, _reset and _step are the controller's interface: the application calls them from its "
        "own translation units, which the check of the controller alone does not see."
    ),
    "2.5": Deviation(
        "ctrlgen_fixed.h serves every controller of a word length: a macro one controller does not use "
        "(CTRLGEN_MUL_I32 in the 16-bit code, the form of a product another core selects) is used by another."
    ),
    "12.1": Deviation(
        "in the PFOH header's ramp (<prefix>_ramp): the slot choice j < N ? j : N - 1 and 2 slot + 1 rely on "
        "C's precedence of a comparison and a product; the arithmetic of the steps is fully parenthesised.",
        frozenset({"pfoh_lqg32.h", "pfoh_lqg16.h"}),
    ),
}
"""Findings accepted, each with its written justification (and where it may occur)."""

_LINE = re.compile(r"^(?P<file>[^:]+):(?P<line>\d+):misra-c2012-(?P<rule>\d+\.\d+)$")


class MisraError(RuntimeError):
    """cppcheck or its MISRA addon is missing, or the folder holds no generated C."""


@dataclass(frozen=True)
class Finding:
    word_dir: str  # int32 or int16
    file: str
    line: int
    rule: str
    text: str = ""  # the source line

    @property
    def category(self) -> str:
        return category(self.rule)


def category(rule: str) -> str:
    return "mandatory" if rule in MANDATORY else "advisory" if rule in ADVISORY else "required"


def cppcheck() -> str | None:
    return shutil.which("cppcheck")


def check_file(folder: Path, source: str) -> list[tuple[str, int, str]]:
    """(file, line, rule) of every MISRA finding of one source and the headers it includes."""
    exe = cppcheck()
    if exe is None:
        raise MisraError("cppcheck is not installed (make target-setup installs it)")
    cmd = [exe, "--addon=misra", "--std=c99", "-q", "--template={file}:{line}:{id}", source]
    proc = subprocess.run(cmd, cwd=folder, capture_output=True, text=True)
    lines = (proc.stdout + proc.stderr).splitlines()
    if proc.returncode != 0 or any("misra" in x and "fail" in x.lower() for x in lines):
        raise MisraError(f"cppcheck --addon=misra failed on {source}: {' '.join(lines)[:300]}")
    out = []
    for x in lines:
        m = _LINE.match(x.strip())
        if m:
            out.append((Path(m["file"]).name, int(m["line"]), m["rule"]))
    return out


def findings(generated: Path = GENERATED) -> list[Finding]:
    """Every distinct finding over the controllers of ``generated`` (a copy is checked)."""
    found: set[Finding] = set()
    n = 0
    with tempfile.TemporaryDirectory(prefix="ctrlgen-misra-") as tmp:
        for sub in WORD_DIRS:
            src = generated / sub
            if not src.is_dir():
                continue
            dest = Path(tmp) / sub
            shutil.copytree(src, dest)
            for c in sorted(dest.glob("*.c")):
                n += 1
                for f, line, rule in check_file(dest, c.name):
                    lines = (dest / f).read_text().splitlines()
                    found.add(Finding(sub, f, line, rule, lines[line - 1].strip() if 0 < line <= len(lines) else ""))
    if n == 0:
        raise MisraError(f"{generated}: no generated C in {' or '.join(WORD_DIRS)}")
    return sorted(found, key=lambda f: (tuple(int(x) for x in f.rule.split(".")), f.word_dir, f.file, f.line))


def justified(f: Finding) -> bool:
    dev = DEVIATIONS.get(f.rule)
    return (
        dev is not None
        and f.category != "mandatory"
        and (dev.files is None or f.file in dev.files)
        and (dev.line is None or dev.line in f.text)
    )


def problems(found: list[Finding]) -> list[str]:
    """The findings that fail the check: a mandatory rule, or any other without its justification
    (a required rule only in the one place its deviation names)."""
    return [f"{f.word_dir}/{f.file}:{f.line}: rule {f.rule} ({f.category}, no justification)" for f in found if not justified(f)]


def format_table(found: list[Finding]) -> str:
    rules = list(dict.fromkeys(f.rule for f in found))
    head = ("rule", "category", "findings", "files", "justification")
    body = []
    for r in rules:
        fs = [f for f in found if f.rule == r]
        files = ", ".join(dict.fromkeys(f"{f.word_dir}/{f.file}" for f in fs))
        body.append((r, category(r), str(len(fs)), files, DEVIATIONS[r].why if r in DEVIATIONS else "-"))
    widths = [max(len(x) for x in col) for col in zip(head, *body)]
    rows = [head, tuple("-" * w for w in widths), *body]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in rows)


def per_controller(gen: Path, found: list[Finding]) -> list[dict]:
    """One row per controller of ``gen``: the findings in its own files and in the helper header
    of its word folder, counted by category, each rule with its justification."""
    rows = []
    for sub in WORD_DIRS:
        for c in sorted((gen / sub).glob("*.c")):
            mine = [f for f in found if f.word_dir == sub and f.file in (c.name, f"{c.stem}.h", "ctrlgen_fixed.h")]
            rules = list(dict.fromkeys(f.rule for f in mine))
            rows.append(
                {
                    "controller": c.stem,
                    "word": int(sub[3:]),
                    **{cat: sum(f.category == cat for f in mine) for cat in ("mandatory", "required", "advisory")},
                    "unjustified": sum(not justified(f) for f in mine),
                    "findings": [
                        {
                            "rule": r,
                            "category": category(r),
                            "count": sum(f.rule == r for f in mine),
                            "justification": DEVIATIONS[r].why if r in DEVIATIONS else "",
                            "lines": [{"file": f.file, "line": f.line} for f in mine if f.rule == r],
                        }
                        for r in rules
                    ],
                }
            )
    return rows


def main(argv: list[str] | None = None) -> int:

    args = analysis_parser("misra", "MISRA C:2012 check of generated C (cppcheck's addon)", "--misra-json").parse_args(argv)
    gen = args.dir
    try:
        found = findings(gen)
    except MisraError as e:
        print(f"ctrlgen.sil.checks.misra: {e}", file=sys.stderr)
        return 2 if "no generated C" in str(e) else 1
    print(f"MISRA C:2012 (cppcheck --addon=misra) on {gen}: {len(found)} finding(s)")
    if found:
        print(format_table(found))
    bad = problems(found)
    for p in bad:
        print(f"problem: {p}")
    if not bad:
        print("no mandatory rule violated; every finding has its written justification (the only required one: 10.1)")
    if args.json is not None:
        write_results(args.json, "cppcheck misra", None, gen, not bad, per_controller(gen, found))
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
