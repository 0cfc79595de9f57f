"""Results of the longer analyses, shown in the report when given: Frama-C Eva
(``python -m ctrlgen.sil.checks.eva --json FILE``), Frama-C WP (``python -m ctrlgen.sil.checks.wp --json
FILE``), the MISRA check (``python -m ctrlgen.sil.checks.misra
--json FILE``) and a campaign folder (``ctrlgen campaign FILE --out DIR``).

Each analysis file records the sha256 of the manifest of the tree it analysed; a result about
another tree is shown as stale, never as evidence for this C.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ctrlgen.errors import ConfigError
from ctrlgen.sil.review.html import esc, num, table, verdict
from ctrlgen.validate import integer, items, number, read_bytes, read_json, show, text
from ctrlgen.validate import table as known_table


@dataclass
class Analyses:
    eva: dict[str, list[dict]] = field(default_factory=dict)  # prefix -> one row per machine model
    misra: dict[str, dict] = field(default_factory=dict)  # prefix -> {"required": n, "advisory": n, ...}
    wp: dict[str, dict] = field(default_factory=dict)  # prefix (or "ctrlgen_fixed.h (int32)") -> its row
    campaign: dict | None = None  # the campaign's summary.json
    campaign_plots: list[str] = field(default_factory=list)  # paths relative to the site
    notes: list[str] = field(default_factory=list)  # stale or failed analyses, one line each
    inputs: dict[str, Path] = field(default_factory=dict)  # label -> file, for the digests


MAX_ROWS = 10_000


def _read(path: Path, flag: str) -> dict:
    doc = read_json(path, f"{flag} {path}")
    if not isinstance(doc, dict) or not isinstance(doc.get("rows"), list):
        raise ConfigError(f"{flag} {path}: no 'rows' list (expected the --json output of the analysis)")
    items(f"{flag} {path}", "rows", doc["rows"], MAX_ROWS)
    return doc


_COUNT = (0, 10**9)


def _eva_row(where: str, i: int, row: Any) -> dict:
    f = f"rows[{i}]"
    known_table(where, f, row)
    text(where, f"{f}.controller", row.get("controller"), 64)
    text(where, f"{f}.machdep", row.get("machdep"), 64)
    for k in ("alarms", "reached", "statements"):
        integer(where, f"{f}.{k}", row.get(k), *_COUNT)
    for k, n in known_table(where, f"{f}.broken_copies", row.get("broken_copies", {})).items():
        integer(where, f"{f}.broken_copies.{k}", n, *_COUNT)
    for j, at in enumerate(items(where, f"{f}.alarm_lines", row.get("alarm_lines", []), MAX_ROWS)):
        _line(where, f"{f}.alarm_lines[{j}]", at)
        text(where, f"{f}.alarm_lines[{j}].text", at.get("text") or "-", 512)
    return row


def _line(where: str, f: str, at: Any) -> None:
    """A {file, line} of a finding."""
    known_table(where, f, at)
    text(where, f"{f}.file", at.get("file"), 256)
    integer(where, f"{f}.line", at.get("line"), 1, 10**7)


def _misra_row(where: str, i: int, row: Any) -> dict:
    f = f"rows[{i}]"
    known_table(where, f, row)
    text(where, f"{f}.controller", row.get("controller"), 64)
    for k in ("mandatory", "required", "advisory", "unjustified"):
        integer(where, f"{f}.{k}", row.get(k), *_COUNT)
    for j, x in enumerate(items(where, f"{f}.findings", row.get("findings", []), MAX_ROWS)):
        known_table(where, f"{f}.findings[{j}]", x)
        for k in ("rule", "category", "justification"):
            if not isinstance(x.get(k, ""), str):
                raise ConfigError(f"{where}: {f}.findings[{j}].{k} must be a string, got {show(x.get(k))}")
        integer(where, f"{f}.findings[{j}].count", x.get("count", 1), *_COUNT)
        for i, at in enumerate(items(where, f"{f}.findings[{j}].lines", x.get("lines", []), MAX_ROWS)):
            _line(where, f"{f}.findings[{j}].lines[{i}]", at)
    return row


def _wp_row(where: str, i: int, row: Any) -> dict:
    f = f"rows[{i}]"
    known_table(where, f, row)
    text(where, f"{f}.controller", row.get("controller"), 64)
    integer(where, f"{f}.word", row.get("word"), 8, 64)
    for k in ("proved", "goals"):
        integer(where, f"{f}.{k}", row.get(k), *_COUNT)
    number(where, f"{f}.seconds", row.get("seconds"), 0.0, 1e7)
    for fn, pair in known_table(where, f"{f}.functions", row.get("functions", {})).items():
        pair = items(where, f"{f}.functions.{fn}", pair, 2)
        if len(pair) != 2:
            raise ConfigError(f"{where}: {f}.functions.{fn} must be [proved, goals], got {show(pair)}")
        for j, n in enumerate(pair):
            integer(where, f"{f}.functions.{fn}[{j}]", n, *_COUNT)
    for j, g in enumerate(items(where, f"{f}.unproved", row.get("unproved", []), MAX_ROWS)):
        text(where, f"{f}.unproved[{j}]", g, 512)
    for k, n in known_table(where, f"{f}.broken_copies", row.get("broken_copies", {})).items():
        integer(where, f"{f}.broken_copies.{k}", n, *_COUNT)
    return row


def load_analyses(
    manifest_sha: str,
    eva_json: Path | None = None,
    misra_json: Path | None = None,
    campaign: Path | None = None,
    wp_json: Path | None = None,
) -> Analyses:
    """Read what was given; bad files are refused (ConfigError) before anything is written."""
    a = Analyses()
    checks = (
        ("Eva", "--eva-json", eva_json, _eva_row),
        ("MISRA", "--misra-json", misra_json, _misra_row),
        ("WP", "--wp-json", wp_json, _wp_row),
    )
    for tool, flag, path, check in checks:
        if path is None:
            continue
        doc = _read(path, flag)
        rows = [check(f"{flag} {path}", i, r) for i, r in enumerate(doc["rows"])]
        a.inputs[f"{tool} results {path}"] = path
        if doc.get("generated") != manifest_sha:
            a.notes.append(f"{tool} results {path} are about another tree (its manifest digest differs): not shown as evidence")
            continue
        for row in rows:
            if tool == "Eva":
                a.eva.setdefault(row["controller"], []).append(row)
            elif tool == "WP":
                a.wp[row["controller"]] = row
            else:
                a.misra[row["controller"]] = row
    if campaign is not None:
        a.campaign = campaign_summary(campaign)
        a.inputs[f"campaign summary {campaign / 'summary.json'}"] = campaign / "summary.json"
    return a


def campaign_summary(campaign: Path) -> dict:
    """The summary.json of a campaign folder, checked field by field."""
    where = f"--campaign {campaign / 'summary.json'}"
    doc = read_json(campaign / "summary.json", where)
    if not isinstance(doc, dict) or not isinstance(doc.get("groups"), dict):
        raise ConfigError(f"{where}: has no 'groups' (expected a ctrlgen campaign folder)")
    for k in ("name", "digest"):
        if not isinstance(doc.get(k, ""), str):
            raise ConfigError(f"{where}: {k} must be a string, got {show(doc.get(k))}")
    for k in ("runs", "variants"):
        integer(where, k, doc.get(k, 0), 0, 10**12)
    if not all(isinstance(x, str) for x in items(where, "scenarios", doc.get("scenarios", []), 1000)):
        raise ConfigError(f"{where}: scenarios must be a list of names")
    for name, ws in items(where, "groups", list(doc["groups"].items()), 1000):
        for word, g in known_table(where, f"groups.{name}", ws).items():
            _group(where, f"groups.{name}.{word}", g)
    return doc


def _group(where: str, f: str, g: Any) -> None:
    known_table(where, f, g)
    integer(where, f"{f}.runs", g.get("runs", 0), 0, 10**12)
    for k, v in known_table(where, f"{f}.pass", g.get("pass", {})).items():
        number(where, f"{f}.pass.{k}", v, 0.0, 1.0)
    for k, v in known_table(where, f"{f}.fail_count", g.get("fail_count", {})).items():
        integer(where, f"{f}.fail_count.{k}", v, 0, 10**12)
    for k, v in known_table(where, f"{f}.median", g.get("median", {})).items():
        number(where, f"{f}.median.{k}", v)
    for k, runs in known_table(where, f"{f}.worst", g.get("worst", {})).items():
        for i, r in enumerate(items(where, f"{f}.worst.{k}", runs, 100)):
            if not (isinstance(r, dict) and isinstance(r.get("id"), str)):
                raise ConfigError(f"{where}: {f}.worst.{k}[{i}] must be a table with an id")
    if set(g.get("fail_count", {})) - set(g.get("pass", {})):
        raise ConfigError(f"{where}: {f}.fail_count names a criterion missing from {f}.pass")


def copy_campaign_plots(a: Analyses, campaign: Path | None, out: Path) -> None:
    """The campaign's PNGs beside the site (the site stays self-contained)."""
    if campaign is None or a.campaign is None:
        return
    dest = out / "campaign"
    dest.mkdir(parents=True, exist_ok=True)
    for png in sorted((campaign / "plots").glob("*.png"))[:100]:
        (dest / png.name).write_bytes(read_bytes(png, f"--campaign {png}", 16 << 20))
        a.campaign_plots.append(f"campaign/{png.name}")


def index_cell(a: Analyses, prefix: str) -> str:
    """The static-analysis cell of the index row."""
    parts = []
    rows = a.eva.get(prefix)
    if rows:
        alarms = sum(r["alarms"] for r in rows)
        parts.append(verdict(alarms == 0, f"Eva 0 alarms ({len(rows)} models)", f"Eva {alarms} alarms"))
    w = a.wp.get(prefix)
    if w:
        parts.append(
            verdict(
                w["proved"] == w["goals"],
                f"WP {w['proved']}/{w['goals']} goals proved",
                f"WP {w['proved']}/{w['goals']} goals proved",
            )
        )
    m = a.misra.get(prefix)
    if m:
        ok = m.get("mandatory", 1) == 0 and m.get("unjustified", 1) == 0
        counts = f"required {m.get('required')}, advisory {m.get('advisory')}"
        parts.append(
            verdict(ok, f"MISRA: every finding justified ({counts})", f"MISRA: {m.get('unjustified')} unjustified ({counts})")
        )
    return "<br>".join(parts) or '<span class="muted">not run</span>'


def campaign_cell(a: Analyses, name: str, word: int) -> str:
    g = (a.campaign or {}).get("groups", {}).get(name, {}).get(str(word))
    if not g or not g.get("pass"):
        return '<span class="muted">—</span>'
    worst = min(g["pass"].values())
    return verdict(worst == 1.0, f"{g['runs']} runs, all pass", f"{g['runs']} runs, worst criterion {100 * worst:.1f} %")


def controller_section(a: Analyses, prefix: str, name: str, word: int) -> str:
    """Static analysis and campaign results of one controller (empty when none were given)."""
    out = []
    rows = a.eva.get(prefix, [])
    if rows:
        body = [
            [
                esc(r["machdep"]),
                str(r["alarms"]),
                f"{r['reached']}/{r['statements']}",
                ", ".join(f"{esc(k)} {'caught' if n > 0 else 'MISSED'} ({n})" for k, n in r.get("broken_copies", {}).items()),
            ]
            for r in rows
        ]
        out.append(
            "<h3>Frama-C Eva</h3><p>Every input and state arbitrary; alarms also for signed downcasts and right shifts of negative values. "
            "The broken copies show the analysis can fail.</p>"
            + table(["machine model", "alarms", "statements reached", "broken copies"], body, left=1)
        )
    w = a.wp.get(prefix)
    if w:
        out.append(_wp_section(a, w))
    m = a.misra.get(prefix)
    if m:
        body = [
            [esc(f["rule"]), esc(f.get("category", "")), str(f.get("count", 1)), esc(f.get("justification", ""))]
            for f in m.get("findings", [])
        ]
        out.append(
            f"<h3>MISRA C:2012 (cppcheck addon)</h3><p>mandatory: {m.get('mandatory')}, required: {m.get('required')}, "
            f"advisory: {m.get('advisory')}; without a written justification: {m.get('unjustified')}.</p>"
            + (table(["rule", "category", "findings", "justification"], body, left=4) if body else "")
        )
    g = (a.campaign or {}).get("groups", {}).get(name, {}).get(str(word))
    if g:
        crit = sorted(g["pass"])
        body = [
            [
                esc(k),
                num(100 * g["pass"][k], ".1f") + " %",
                str(g["fail_count"][k]),
                esc(", ".join(w["id"] for w in g["worst"].get(k, [])) or "—"),
            ]
            for k in crit
        ]
        out.append(
            f"<h3>Campaign {esc(a.campaign.get('name', ''))}</h3><p>{g['runs']} runs over {a.campaign.get('variants')} plant variants; "
            f"replay a run with <code>ctrlgen campaign FILE --replay ID</code>.</p>"
            + table(["criterion", "pass", "failing", "worst runs"], body, left=1)
            + "".join(f"<p>median {esc(k)}: {num(v, '.4g')}</p>" for k, v in sorted(g.get("median", {}).items()))
        )
    return ("<h2>Static analysis and campaign</h2>" + "".join(out)) if out else ""


def _wp_section(a: Analyses, w: dict) -> str:
    """The WP proof of one controller: goals per function, the helpers it rests on, the broken copies."""
    body = [[esc(fn), f"{p}/{t}"] for fn, (p, t) in w.get("functions", {}).items()]
    helpers = a.wp.get(f"ctrlgen_fixed.h (int{w.get('word')})")
    rests = f"The helpers of ctrlgen_fixed.h: {helpers['proved']}/{helpers['goals']} goals proved. " if helpers else ""
    caught = ", ".join(f"{esc(k)} {'caught' if n > 0 else 'MISSED'} ({n})" for k, n in w.get("broken_copies", {}).items())
    return ("<h3>Frama-C WP</h3><p>Each output and next state equals the plan's integer function of the old state and the inputs "
            f"(the ACSL contracts), under the axioms of ctrlgen_acsl.h; runtime errors are Eva's. {rests}"
            f"{w['seconds']} s.{(' Broken copies: ' + caught + '.') if caught else ''}</p>"
            + table(["function", "goals proved"], body, left=1)
            + "".join(f"<p>not proven: <code>{esc(g)}</code></p>" for g in w.get("unproved", [])))  # fmt: skip
