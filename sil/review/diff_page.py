"""The diff page: what changed between the config's C and a generated tree."""

from __future__ import annotations

from ctrlgen.codegen.diff import TreeDiff
from ctrlgen.sil.review.html import esc, table


def diff_page(d: TreeDiff) -> str:
    if d.clean:
        return f'<p class="ok">{esc(d.other)} holds exactly what this config generates: no file, integer, format or line differs.</p>'
    parts = [f"<p>Reference: {esc(d.reference)}; other: {esc(d.other)}.</p>"]
    for b in d.bounds:
        if "unstable" in b.other:
            parts.append(f'<p class="bad">{esc(b.prefix)}: with the other integers the closed loop is unstable.</p>')
            continue
        rows = [
            [esc(k), f"{b.reference[k]:.6g}", f"{b.other[k]:.6g}", f"{b.other[k] - b.reference[k]:+.3g}"]
            for k in b.reference
            if k in b.other
        ]
        parts.append(
            f'<h2 id="bounds-{esc(b.prefix)}">{esc(b.prefix)}: bounds with the other integers</h2>'
            + table(["bound", "reference", "other", "change"], rows)
        )
    for f in d.files:
        parts.append(f'<h2 id="f-{esc(f.path)}">{esc(f.status)} {esc(f.path)}</h2>')
        if f.integers:
            rows = [
                [str(c.line), esc(c.target or "—"), esc(c.source or "—"), str(c.old), str(c.new), f"{c.lsbs:+d}"]
                for c in f.integers
            ]
            parts.append(
                "<h3>Integers</h3>" + table(["line", "assignment", "coefficient", "reference", "other", "LSB"], rows, left=3)
            )
        if f.formats:
            parts.append(
                "<h3>Formats</h3>"
                + table(["variable", "reference", "other"], [[esc(v), esc(a), esc(b)] for v, a, b in f.formats], left=1)
            )
        if f.unified:
            lines = []
            for line in f.unified:
                cls = "add" if line.startswith("+") else "del" if line.startswith("-") else ""
                lines.append(f'<span class="{cls}">{esc(line)}</span>')
            parts.append('<pre class="diff">' + "\n".join(lines) + "</pre>")
    return "\n".join(parts)
