"""Findings on the code: each MISRA finding on its line, Eva's result on the step's line, WP's
goals on each function's line, shown in the listing and listed with links."""

from __future__ import annotations

import re
from pathlib import Path

from ctrlgen.sil.review.analyses import Analyses
from ctrlgen.sil.review.ccode import highlight
from ctrlgen.sil.review.findings import code_marks, findings_table

GENERATED = Path(__file__).resolve().parent.parent / "generated"


def _texts(prefix: str, word: int) -> dict[str, str]:
    return {n: (GENERATED / f"int{word}" / n).read_text() for n in (f"{prefix}.h", f"{prefix}.c")}


def _line_of(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


def test_each_finding_is_on_its_line():
    texts = _texts("pi32", 32)
    src = texts["pi32.c"]
    a = Analyses(
        misra={
            "pi32": {
                "findings": [
                    {
                        "rule": "10.8",
                        "category": "required",
                        "justification": "why",
                        "lines": [{"file": "pi32.c", "line": 12}, {"file": "ctrlgen_fixed.h", "line": 3}],
                    }
                ]
            }
        },
        eva={
            "pi32": [
                {"machdep": "x86_32", "alarms": 0, "reached": 40, "statements": 40},
                {
                    "machdep": "x86_16",
                    "alarms": 1,
                    "reached": 40,
                    "statements": 40,
                    "alarm_lines": [{"file": "pi32.c", "line": 20, "text": "signed overflow"}],
                },
            ]
        },
        wp={"pi32": {"functions": {"pi32_step": [9, 9], "pi32_init": [2, 3]}}},
    )
    marks = code_marks(a, "pi32", texts)
    step, init = _line_of(src, "void pi32_step("), _line_of(src, "void pi32_init(")
    assert marks["pi32.c"][12] == ["MISRA C:2012 rule 10.8 (required): why"]
    assert marks["pi32.c"][step] == [
        "Frama-C Eva (x86_32): 0 alarms, 40/40 statements reached",
        "Frama-C Eva (x86_16): 1 alarms, 40/40 statements reached",
        "Frama-C WP: 9/9 goals of pi32_step proved",
    ]
    assert marks["pi32.c"][20] == ["Frama-C Eva alarm (x86_16): signed overflow"]
    assert marks["pi32.c"][init] == ["Frama-C WP: 2/3 goals of pi32_init proved"]
    assert marks["pi32.h"] == {} and "ctrlgen_fixed.h" not in marks  # a helper header's finding is on its own listing
    html, _ = highlight(src, None, "c", "pi32.c", marks["pi32.c"])
    line = re.search(rf'<span id="c-L{init}"[^>]*>', html).group(0)
    assert 'class="mark"' in line or "mark" in re.search(r'class="([^"]*)"', line).group(1)
    assert 'title="Frama-C WP: 2/3 goals of pi32_init proved"' in line
    table = findings_table(marks, {"pi32.c": "c", "pi32.h": "h"})
    assert f'<a href="#c-L{step}">pi32.c:{step}</a>' in table and table.count("<tr>") == 1 + 6


def test_no_findings_no_table():
    assert findings_table(code_marks(Analyses(), "pi32", _texts("pi32", 32)), {}) == ""
