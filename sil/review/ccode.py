"""Generated C as HTML: Pygments highlighting, one anchor per line, each line linked to the
plan assignment it belongs to, each integer coefficient linked to its plan term with its real
and ideal value on hover. The text of the ``<pre>`` is the file, character for character."""

from __future__ import annotations

import html

from pygments.lexers import CLexer
from pygments.token import STANDARD_TYPES, Token

from ctrlgen.codegen.trace import coefficient_links, line_targets


def _css_class(ttype) -> str:
    while ttype not in STANDARD_TYPES:
        ttype = ttype.parent
    return STANDARD_TYPES[ttype]


def highlight(text: str, plan=None, page_id: str = "c") -> tuple[str, dict[str, list[int]]]:
    """HTML of ``text`` and, per assignment target, the lines that belong to it."""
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
        gutter = f'<a class="ln" href="#{page_id}-L{n}" data-n="{n}"></a>'
        assign = (
            f'<a class="as" href="#a-{target}" title="assignment {html.escape(target)}" data-t="{html.escape(target)}"></a>'
            if target
            else '<span class="as"></span>'
        )
        rows.append(f'<span class="line" id="{page_id}-L{n}">{gutter}{assign}{"".join(body)}</span>')
    lines_of: dict[str, list[int]] = {}
    for n, t in sorted(owner.items()):
        lines_of.setdefault(t, []).append(n)
    # newlines between the lines: the <pre>'s text is the file's text exactly
    return f'<pre class="code" data-file="{page_id}">' + "\n".join(rows) + "</pre>", lines_of


def pygments_css() -> str:
    from pygments.formatters import HtmlFormatter

    return HtmlFormatter(style="default").get_style_defs(".code")
