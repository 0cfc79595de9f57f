"""Generated C as HTML: Pygments highlighting, one anchor per line, each line linked to the
plan assignment it belongs to, each integer coefficient linked to its plan term with its real
and ideal value on hover. The text of the ``<pre>`` is the file, character for character."""

from __future__ import annotations

import html
import re
from dataclasses import dataclass

from pygments.lexers import CLexer
from pygments.token import STANDARD_TYPES, Token

_DEF = re.compile(r"^\s*(?:const\s+)?u?int(?:8|16|32|64)_t\s+(\w+)\s*=")
# INT16_C(c) * v, or CTRLGEN_MUL_I32((int64_t)INT32_C(c), v): the coefficient and its operand
_COEF = re.compile(r"INT(?:8|16|32)_C\((-?\d+)\)(?:\s*(?:\*|,)\s*(?:st->|in->)?(\w+))?")


@dataclass(frozen=True)
class Link:
    href: str
    title: str


def line_targets(lines: list[str], targets: set[str]) -> dict[int, str]:
    """Line number (1-based) -> the plan assignment it belongs to.

    A block is a run of non-blank lines; each of its lines belongs to the next assignment
    defined at or after it in the block (``const int32_t v = ...``)."""
    out: dict[int, str] = {}
    block: list[int] = []

    def flush():
        pending = []
        for n in block:
            pending.append(n)
            m = _DEF.match(lines[n - 1])
            if m and m.group(1) in targets:
                for k in pending:
                    out[k] = m.group(1)
                pending = []
        block.clear()

    for n, text in enumerate(lines, 1):
        if text.strip():
            block.append(n)
        else:
            flush()
    flush()
    return out


def coefficient_links(plan, lines: list[str], owner: dict[int, str]) -> dict[int, dict[int, Link]]:
    """Line -> {integer value -> link to its term}; the term is looked up in the line's
    assignment first, then among all terms (a unique match only)."""
    by_target = {a.target: a for a in plan.assigns}
    everywhere: dict[int, list[tuple[str, int]]] = {}
    for a in plan.assigns:
        for j, t in enumerate(a.terms):
            everywhere.setdefault(t.coef, []).append((a.target, j))
    out: dict[int, dict[int, Link]] = {}
    for n, text in enumerate(lines, 1):
        for m in _COEF.finditer(text):
            value, var = int(m.group(1)), m.group(2)
            hit = None
            a = by_target.get(owner.get(n, ""))
            if a is not None:  # the term of this assignment with this integer (and operand)
                hits = [(a.target, j) for j, t in enumerate(a.terms) if t.coef == value]
                hit = next((h for h in hits if a.terms[h[1]].var == var), hits[0] if hits else None)
            if hit is None and len(everywhere.get(value, [])) == 1:
                hit = everywhere[value][0]
            if hit is None:
                continue
            t = by_target[hit[0]].terms[hit[1]]
            title = f"{t.source} = {t.real:.12g} (integer {t.coef} / 2^{t.frac}); ideal {t.ideal:.12g}; relative error {t.rel_error:.2g}"
            out.setdefault(n, {})[abs(value)] = Link(f"#t-{hit[0]}-{hit[1]}", title)
    return out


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
            link = links.get(abs(int(part))) if part.lstrip("-").isdigit() else None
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
