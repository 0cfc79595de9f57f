"""The analyses' findings on the lines of the listings they concern: each MISRA finding and each
Eva alarm on its line, Eva's result on the line that defines the step, WP's goals on each
function's line."""

from __future__ import annotations

import re

from ctrlgen.sil.review.analyses import Analyses
from ctrlgen.sil.review.html import esc, table


def _definition_line(text: str, function: str) -> int | None:
    m = re.search(rf"^[A-Za-z_][^\n;]*\b{re.escape(function)}\(", text, re.M)
    return None if m is None else text.count("\n", 0, m.start()) + 1


def code_marks(a: Analyses, prefix: str, texts: dict[str, str]) -> dict[str, dict[int, list[str]]]:
    """File name -> line -> the findings shown on it, for the files in ``texts``."""
    marks: dict[str, dict[int, list[str]]] = {name: {} for name in texts}

    def mark(name: str, line: int | None, what: str) -> None:
        if name in marks and line is not None:
            marks[name].setdefault(line, []).append(what)

    m = a.misra.get(prefix)
    for f in (m or {}).get("findings", []):
        why = f.get("justification") or "NO JUSTIFICATION"
        for at in f.get("lines", []):
            mark(at["file"], at["line"], f"MISRA C:2012 rule {f['rule']} ({f.get('category', '')}): {why}")
    source = f"{prefix}.c"
    step = _definition_line(texts.get(source, ""), f"{prefix}_step")
    for r in a.eva.get(prefix, []):
        mark(
            source,
            step,
            f"Frama-C Eva ({r['machdep']}): {r['alarms']} alarms, {r['reached']}/{r['statements']} statements reached",
        )
        for at in r.get("alarm_lines", []):
            mark(at["file"], at["line"], f"Frama-C Eva alarm ({r['machdep']}): {at.get('text', '')}")
    w = a.wp.get(prefix)
    for fn, (proved, goals) in (w or {}).get("functions", {}).items():
        mark(source, _definition_line(texts.get(source, ""), fn), f"Frama-C WP: {proved}/{goals} goals of {fn} proved")
    return marks


def findings_table(marks: dict[str, dict[int, list[str]]], ids: dict[str, str]) -> str:
    """The findings with links to their lines (``ids``: file name -> the listing's line id prefix)."""
    rows = [
        [f'<a href="#{ids[name]}-L{n}">{esc(name)}:{n}</a>', esc(w)]
        for name, lines in marks.items()
        for n in sorted(lines)
        for w in lines[n]
    ]
    if not rows:
        return ""
    return '<h3 id="findings">Findings on the code</h3><p>Marked on their lines in the listings below.</p>' + table(
        ["line", "finding"], rows, left=2
    )
