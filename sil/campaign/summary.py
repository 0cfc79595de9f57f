"""A campaign's summary: per controller and word the fraction of plant variants passing each
criterion, medians of the metrics, the worst runs (with their ids, to replay), and plots."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ctrlgen.jsonio import dumps
from ctrlgen.numbers import number_text
from ctrlgen.sil.campaign.replay import plot_run_of
from ctrlgen.sil.campaign.spec import Campaign, params_text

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


AXIS = {
    "rho": "rho: spectral radius of the closed loop",
    "load_peak": "load_peak: peak |y2 - r| after the load (output unit)",
    "overshoot": "overshoot (%)",
    "peak_u": "peak |u| (input unit)",
}
# criterion -> (its metric, the [criteria] key of its threshold (None: 1), the test)
THRESHOLDS = {
    "stable": ("rho", None, "<"),
    "overshoot": ("overshoot", "overshoot_max", "<="),
    "settling_time": ("settling_time", "settling_time_max", "<="),
    "load_peak": ("load_peak", "load_peak_max", "<="),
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
        "criteria": dict(c.criteria),
        "groups": {},
    }
    for name in c.controllers:
        out["groups"][name] = {}
        for word in map(str, c.words):
            recs = groups.get(name, {}).get(word, [])
            out["groups"][name][word] = _group(c, recs)
    out["plots"] = worst_runs(c, out, records)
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
                    params = params_text(r["params"], "nominal")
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
            limit = _limit(c, m)
            if limit is not None and every:
                ax.axvline(limit, color="tab:red", lw=1.0, ls="--", label=f"threshold {limit:g}")
            ax.set_title(name, fontsize=9)
            ax.set_xlabel(AXIS.get(m, m))
            ax.set_ylabel("runs")
            ax.legend(fontsize=7)
        fig.tight_layout()
        claim(f"plots/dist_{m}.png")
        _save(fig, plots / f"dist_{m}.png")
    for shown in s["plots"]:
        rec = shown["run"]
        path = out / shown["file"]
        claim(shown["file"])
        if not path.exists():  # a finished campaign's worst run does not change
            plot_run_of(c, rec["controller"], rec["word"], rec["scenario"], rec["variant"], path)


def worst_runs(c: Campaign, s: dict, records: list[dict]) -> list[dict]:
    """The runs the summary plots, each with its caption: per controller and failed criterion
    the worst failing run (a C word's before the float program's; its plot shows the float
    program on the same plant too), and for a controller none of whose runs fails, its run of
    largest |y2 - r|."""
    by_id = {r["id"]: r for r in records}
    out = []
    for name in c.controllers:
        ws = s["groups"].get(name, {})
        crits = sorted({k for g in ws.values() for k in g["worst"] if g["worst"][k]})
        for k in crits:
            fails = [(w, g["worst"][k][0], g["fail_count"][k], g["runs"]) for w, g in ws.items() if g["worst"].get(k)]
            w, first, n, runs = sorted(fails, key=lambda f: (f[0] == "float", -(f[1].get(RANK[k]) or 0.0)))[0]
            who = "the float program" if w == "float" else f"the {w}-bit C"
            also = [x[0] for x in fails if x[0] != w]
            caption = (
                f"{name}: the worst of the {n} of {runs} runs of {who} that fail '{k}'{_threshold(c, k)}: run {first['id']}, "
                f"{RANK[k]} {_g(first.get(RANK[k]))} ({params_text(first['params'])})"
                + (f"; also failing '{k}': {', '.join('float' if x == 'float' else x + '-bit C' for x in also)}" if also else "")
            )
            _add(out, _shown(by_id[first["id"]], k, caption))
        runs = [r for r in records if r["controller"] == name]
        if not crits and runs:
            r = max(runs, key=lambda r: (r["max_error"], r["id"]))
            caption = f"{name}: no run fails; the run of largest |y2 - r|, {r['id']} ({_g(r['max_error'])})"
            _add(out, _shown(r, "max_error", caption))
    return out


def _add(shown: list[dict], entry: dict) -> None:
    """One plot per run: a run that is the worst of two criteria gets both captions."""
    for e in shown:
        if e["file"] == entry["file"]:
            e["criteria"] += entry["criteria"]
            e["caption"] += "; " + entry["caption"].split(": ", 1)[1]
            return
    shown.append(entry)


def _shown(rec: dict, criterion: str, caption: str) -> dict:
    run = {k: rec[k] for k in ("id", "controller", "word", "scenario", "variant")}
    return {"file": f"plots/worst_{rec['id'].replace('/', '_')}.png", "criteria": [criterion], "caption": caption, "run": run}


def _limit(c: Campaign, metric: str) -> float | None:
    """The threshold a histogram's metric is held to, if a criterion holds it to one."""
    for m, key, _ in THRESHOLDS.values():
        if m == metric:
            return c.criteria.get(key) if key else 1.0
    return None


def _threshold(c: Campaign, k: str) -> str:
    t = THRESHOLDS.get(k)
    if t is None:
        return ""
    metric, key, text = t
    v = c.criteria.get(key) if key else 1.0
    return f" ({metric} {text} {v:g})" if v is not None else ""


def _g(x) -> str:
    return number_text(x, 4) if isinstance(x, (int, float)) else str(x)


def _records(out: Path) -> list[dict]:
    import json

    return [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
