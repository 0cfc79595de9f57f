"""Generated C as HTML: Pygments highlighting, one anchor per line, each line linked to the
plan assignment it belongs to, each integer coefficient linked to its plan term with its real
and ideal value on hover. The text of the ``<pre>`` is the file, character for character."""

from __future__ import annotations

import functools
import html
import re

from pygments.lexers import CLexer
from pygments.token import STANDARD_TYPES, Token

from ctrlgen.codegen.trace import coefficient_links, line_targets


def _css_class(ttype) -> str:
    while ttype not in STANDARD_TYPES:
        ttype = ttype.parent
    return STANDARD_TYPES[ttype]


def highlight(
    text: str, plan=None, page_id: str = "c", name: str = "", marks: dict[int, list[str]] | None = None
) -> tuple[str, dict[str, list[int]]]:
    """HTML of ``text`` (the file ``name``; its lines ``#<page_id>-L<n>``) and, per assignment
    target, the lines that belong to it. ``marks``: the analyses' findings of each line, shown
    on it (a mark in the gutter, the findings on hover)."""
    marks = marks or {}
    lines = text.split("\n")
    owner = line_targets(lines, {a.target for a in plan.assigns}) if plan is not None else {}
    coefs = coefficient_links(plan, lines, owner) if plan is not None else {}
    # tokens split at newlines so that each line can be wrapped on its own
    per_line: list[list[tuple[str, str]]] = [[]]
    for ttype, value in CLexer(stripnl=False, stripall=False, ensurenl=False).get_tokens(text):
        parts = value.split("\n")
        for k, part in enumerate(parts):
            if k:
                per_line.append([])
            if part:
                per_line[-1].append((_css_class(ttype) if ttype is not Token.Text else "", part))
    rows = []
    for n, toks in enumerate(per_line, 1):
        links = coefs.get(n, {})
        toks = _merged(toks)
        whole = {c for c, part in toks if part.strip()}
        cls_of_line = []
        if len(whole) == 1 and "" not in whole and not links:  # a line of one kind (a comment's): one span
            cls_of_line.append(whole.pop())
            toks = [("", "".join(part for _, part in toks))]
        if n in marks:
            cls_of_line.append("mark")
        line_cls = f' class="{" ".join(cls_of_line)}"' if cls_of_line else ""
        if n in marks:
            line_cls += f' title="{html.escape(chr(10).join(marks[n]))}"'
        body = []
        for cls, part in toks:
            esc = html.escape(part, quote=False)
            span = f'<span class="{cls}">{esc}</span>' if cls else esc
            # (an exponent token links once: the first "30u" of ctrlgen_pow2_half_i64(x, 30u, 30u))
            link = links.get(abs(int(part))) if part.lstrip("-").isdigit() else links.pop(part, None)
            if link is not None:
                span = f'<a class="coef" href="{link.href}" title="{html.escape(link.title)}">{span}</a>'
            body.append(span)
        target = owner.get(n)
        # the line number is the CSS counter of the gutter (no text: the <pre> stays the file)
        assign = f'<a class="as" href="#a-{target}"></a>' if target else ""
        rows.append(f'<span id="{page_id}-L{n}"{line_cls}>{assign}{"".join(body)}</span>')
    lines_of: dict[str, list[int]] = {}
    for n, t in sorted(owner.items()):
        lines_of.setdefault(t, []).append(n)
    # newlines between the lines: the <pre>'s text is the file's text exactly
    return f'<pre class="code" data-file="{html.escape(name or page_id)}">' + "\n".join(rows) + "</pre>", lines_of


def _merged(toks: list[tuple[str, str]]) -> list[tuple[str, str]]:
    """Tokens the style does not colour (whitespace, names, punctuation) as plain text, and
    neighbouring tokens of one class as one span: a page's weight is mostly spans. Numbers stay
    tokens of their own: each may be a coefficient."""
    out: list[tuple[str, str]] = []
    for cls, part in toks:
        cls = cls if cls in _STYLED else ""
        if out and out[-1][0] == cls and not cls.startswith("m") and not part.lstrip("-").isdigit():
            out[-1] = (cls, out[-1][1] + part)
        else:
            out.append((cls, part))
    return out


@functools.cache
def pygments_css() -> str:
    from pygments.formatters import HtmlFormatter

    return HtmlFormatter(style="default").get_style_defs(".code")


# the classes the style colours, less whitespace and operators (grey on grey: not worth a span each)
_STYLED = frozenset(re.findall(r"\.code \.(\w+) \{", pygments_css())) - {"w", "o"}
