"""A campaign's summary: per controller and word the fraction of plant variants passing each
criterion, medians of the metrics, the worst runs (with their ids, to replay), and plots."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ctrlgen.jsonio import dumps
from ctrlgen.sil.campaign_spec import Campaign

METRICS = ("rho", "overshoot", "settling_time", "load_peak", "peak_u", "max_error", "err_u_vs_float")
# the metric that ranks the failures of each criterion (larger is worse)
RANK = {
    "stable": "rho",
    "overshoot": "overshoot",
    "settling_time": "settling_time",
    "load_peak": "load_peak",
    "u_within_limits": "peak_u",
    "no_saturation": "saturations",
    "bittrue": "bittrue_diff",
    "within_bound": "err_u_vs_float",
}


def summarise(c: Campaign, records: list[dict]) -> dict:
    groups: dict = {}
    for rec in records:
        groups.setdefault(rec["controller"], {}).setdefault(str(rec["word"]), []).append(rec)
    out = {
        "name": c.name,
        "digest": c.digest,
        "runs": len(records),
        "variants": c.n_variants,
        "scenarios": list(c.scenarios),
        "groups": {},
    }
    for name in c.controllers:
        out["groups"][name] = {}
        for word in map(str, c.words):
            recs = groups.get(name, {}).get(word, [])
            out["groups"][name][word] = _group(c, recs)
    return out


def _group(c: Campaign, recs: list[dict]) -> dict:
    crits = sorted({k for r in recs for k in r["pass"]})
    g: dict = {"runs": len(recs), "pass": {}, "fail_count": {}, "median": {}, "worst": {}}
    for k in crits:
        app = [r for r in recs if k in r["pass"]]
        ok = sum(r["pass"][k] for r in app)
        g["pass"][k] = ok / len(app)
        g["fail_count"][k] = len(app) - ok
        bad = sorted((r for r in app if not r["pass"][k]), key=lambda r: -r.get(RANK[k], 0.0))
        g["worst"][k] = [{"id": r["id"], "params": r["params"], RANK[k]: r.get(RANK[k])} for r in bad[:3]]
    for m in METRICS:
        vals = [r[m] for r in recs if m in r and math.isfinite(r[m])]
        if vals:
            g["median"][m] = float(np.median(vals))
    return g


def format_summary(s: dict) -> str:
    crits = sorted({k for ws in s["groups"].values() for g in ws.values() for k in g["pass"]})
    lines = [
        f"campaign {s['name']}: {s['runs']} runs, {s['variants']} plant variants (0 = nominal), scenarios {', '.join(s['scenarios'])}",
        "",
    ]
    head = (
        f"{'controller':<10} {'word':>5}  "
        + "  ".join(f"{k:>14}" for k in crits)
        + f"  {'med load_peak':>13}  {'med overshoot':>13}"
    )
    lines.append(head)
    for name, ws in s["groups"].items():
        for word, g in ws.items():
            cells = []
            for k in crits:
                cells.append(f"{100 * g['pass'][k]:>13.1f}%" if k in g["pass"] else f"{'-':>14}")
            med = g["median"]
            lines.append(
                f"{name:<10} {word:>5}  "
                + "  ".join(cells)
                + f"  {med.get('load_peak', float('nan')):>13.4g}  {med.get('overshoot', float('nan')):>13.4g}"
            )
    lines += ["", "worst runs (replay: ctrlgen campaign FILE --replay ID):"]
    for ws in s["groups"].values():
        for g in ws.values():
            for k, runs in g["worst"].items():
                for r in runs[:1]:
                    params = ", ".join(f"{p} {100 * v:+.1f}%" for p, v in r["params"].items()) or "nominal"
                    val = r[RANK[k]]
                    lines.append(f"  {k:<15} {r['id']:<32} {RANK[k]} {val:.4g}  ({params}); {g['fail_count'][k]} failing")
    return "\n".join(lines) + "\n"


def write_summary(c: Campaign, s: dict, out: Path, claim=lambda rel: None) -> None:
    """summary.json, summary.txt and plots/ in ``out``; ``claim(rel)`` hears of each file
    before it is written."""
    from ctrlgen.sil.plots import _save  # one way to write a PNG atomically

    for rel, text in (("summary.json", dumps(s)), ("summary.txt", format_summary(s))):
        claim(rel)
        (out / rel).write_text(text)
    import matplotlib.pyplot as plt

    plots = out / "plots"
    plots.mkdir(exist_ok=True)
    recs_by = _records(out)
    for m in ("rho", "load_peak", "overshoot", "peak_u"):
        fig, axes = plt.subplots(1, len(c.controllers), figsize=(4 * len(c.controllers), 3.2), squeeze=False)
        for ax, name in zip(axes[0], c.controllers):
            per_word = {
                w: [r[m] for r in recs_by if r["controller"] == name and r["word"] == w and m in r and math.isfinite(r[m])]
                for w in c.words
            }
            every = [v for vals in per_word.values() for v in vals]
            bins = 40
            if every and min(every) > 0 and max(every) > 50 * min(every):  # decades apart: log axis
                bins = np.geomspace(min(every), max(every), 41)
                ax.set_xscale("log")
            for word, vals in per_word.items():
                if vals:
                    ax.hist(vals, bins=bins, histtype="step", label=str(word))
            ax.set_title(name, fontsize=9)
            ax.set_xlabel(m)
            ax.legend(fontsize=7)
        fig.tight_layout()
        claim(f"plots/dist_{m}.png")
        _save(fig, plots / f"dist_{m}.png")
    from ctrlgen.sil.campaign_replay import plot_run_of

    for name in c.controllers:  # the worst run of each controller: largest |y2 - r|
        runs = [r for r in recs_by if r["controller"] == name]
        if runs:
            w = max(runs, key=lambda r: (r["max_error"], r["id"]))
            path = plots / f"worst_{w['id'].replace('/', '_')}.png"
            claim(f"plots/{path.name}")
            if not path.exists():  # a finished campaign's worst run does not change
                plot_run_of(c, name, w["word"], w["scenario"], w["variant"], path)


def _records(out: Path) -> list[dict]:
    import json

    return [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
