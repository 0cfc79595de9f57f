"""HTML building blocks of the report: one page layout with inline CSS, tables, escaping."""

from __future__ import annotations

import html
import math

from ctrlgen.design.plant import Signals

CSS = """
body{font:14px/1.4 system-ui,sans-serif;margin:0 auto;max-width:1200px;padding:0 16px 40px;color:#222}
nav{padding:8px 0;border-bottom:1px solid #ccc;margin-bottom:12px}nav a{margin-right:14px}
table{border-collapse:collapse;margin:8px 0 16px}td,th{border:1px solid #ddd;padding:2px 6px;text-align:right;vertical-align:top}
th{background:#f3f3f3}td.l,th.l{text-align:left}tr:target,pre.code>span:target{background:#fff3b0}
.ok{color:#060;font-weight:600}.bad{color:#b00;font-weight:600}.muted{color:#777}
pre.code{font:12px/1.35 ui-monospace,monospace;background:#fafafa;border:1px solid #ddd;padding:6px;overflow-x:auto}
pre.code{counter-reset:ln}pre.code>span{counter-increment:ln;padding-left:4.6em;position:relative}
pre.code>span::before{content:counter(ln);position:absolute;left:0;width:3.2em;color:#999;text-align:right;font-style:normal}
pre.code a.as{position:absolute;left:3.5em;width:1.1em}pre.code a.as::before{content:"\\2192";color:#36c}
pre.code>span.mark{background:#fff1d6}pre.code>span.mark::before{color:#b60;font-weight:700}
pre.code a.coef{text-decoration:underline dotted}pre.code a{text-decoration:none}
img{max-width:100%;border:1px solid #eee}code{font-size:12px}
figure{margin:8px 0 16px}figcaption{color:#555;max-width:900px}details>summary{cursor:pointer;color:#36c}
.grids{display:flex;flex-wrap:wrap;gap:6px 14px;align-items:flex-start}.grids figure{margin:0;max-width:560px}
.diff .add{color:#060}.diff .del{color:#b00}
"""

# the units of the controller's signals on the thesis plant, which the review is made for
# (a plan's own are plan.spec.plant.unit(sig))
SIGNAL_UNITS = {s: Signals().unit(s, 1) for s in ("r", "y", "y1", "y2", "u", "u_start", "du")}


def esc(x) -> str:
    return html.escape(str(x))


def num(x, spec: str = ".4g") -> str:
    if x is None:
        return "—"
    if isinstance(x, float) and not math.isfinite(x):
        return esc(x)
    try:
        return format(x, spec)
    except (TypeError, ValueError):
        return esc(x)


def verdict(ok: bool | None, yes: str = "pass", no: str = "FAIL") -> str:
    if ok is None:
        return '<span class="muted">—</span>'
    return f'<span class="ok">{yes}</span>' if ok else f'<span class="bad">{no}</span>'


_L = ' class="l"'


def table(head: list[str], rows: list[list[str]], left: int = 1, ids: list[str] | None = None) -> str:
    """Cells are HTML already; the first ``left`` columns are left-aligned."""
    h = "".join(f"<th{_L if i < left else ''}>{c}</th>" for i, c in enumerate(head))
    body = []
    for k, r in enumerate(rows):
        rid = f' id="{ids[k]}"' if ids and ids[k] else ""
        body.append(f"<tr{rid}>" + "".join(f"<td{_L if i < left else ''}>{c}</td>" for i, c in enumerate(r)) + "</tr>")
    return f"<table><tr>{h}</tr>{''.join(body)}</table>"


def page(title: str, body: str, nav: list[tuple[str, str]], extra_css: str = "") -> str:
    links = "".join(f'<a href="{esc(href)}">{esc(label)}</a>' for label, href in nav)
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f'<title>{esc(title)}</title><link rel="icon" href="data:,"><style>{CSS}{extra_css}</style></head>'
        f"<body><nav>{links}</nav><h1>{esc(title)}</h1>\n{body}\n</body></html>\n"
    )
