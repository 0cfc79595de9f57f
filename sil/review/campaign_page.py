"""The campaign page of the review site: per controller and word the share of runs passing each
criterion (a cell per criterion, "—" where a row has none: the float program has no C checks),
the thresholds in words, and the plots with captions: the distributions with their thresholds
drawn, and the worst failing run of each criterion."""

from __future__ import annotations

from pathlib import Path

from ctrlgen.sil.review.html import esc, num, table

# what each criterion asks, in words (the thresholds of [criteria] are filled in)
MEANS = {
    "stable": "the closed loop on the varied plant is stable (spectral radius rho < 1)",
    "overshoot": "overshoot of y2 after the reference step at most {overshoot_max:g} %",
    "settling_time": "settling time of y2 at most {settling_time_max:g} s",
    "load_peak": "peak |y2 - r| after the load at most {load_peak_max:g}",
    "u_within_limits": "u stays inside its limits",
    "no_saturation": "no variable of the C saturates",
    "bittrue": "the C equals its bit-true model on every step",
    "within_bound": "|u - u_float| within the plan's proven bound",
}


def _means(k: str, criteria: dict) -> str:
    try:
        return MEANS[k].format(**criteria)
    except (KeyError, IndexError, ValueError):
        return MEANS.get(k, k).split(" at most")[0]


def _cell(g: dict, k: str) -> str:
    if k not in g.get("pass", {}):
        return '<span class="muted">—</span>'
    p, n = g["pass"][k], g.get("fail_count", {}).get(k, 0)
    text = num(100 * p, ".1f") + " %" + (f" ({n} failing)" if n else "")
    return f'<span class="bad">{text}</span>' if p < 1.0 else text


def _caption(name: str, shown: dict[str, str]) -> str:
    stem = Path(name).stem
    if name in shown:
        return shown[name]
    if stem.startswith("dist_"):
        return f"{stem[5:]} over the runs, one line per word (float: the float program); dashed: the threshold where a criterion sets one"
    return stem


def campaign_page(c: dict, plots: list[str]) -> str:
    """The page of a campaign's summary ``c`` (summary.json) and its copied ``plots``."""
    groups = c.get("groups", {})
    crits = sorted({k for ws in groups.values() for g in ws.values() for k in g.get("pass", {})})
    rows = [
        [esc(name), esc(word), str(g.get("runs", 0))] + [_cell(g, k) for k in crits]
        for name, ws in groups.items()
        for word, g in ws.items()
    ]
    criteria = c.get("criteria", {})
    means = "".join(f"<li><b>{esc(k)}</b>: {esc(_means(k, criteria))}</li>" for k in crits)
    shown = {f"campaign/{Path(p['file']).name}": p["caption"] for p in c.get("plots", [])}
    order = sorted(plots, key=lambda p: (Path(p).stem.startswith("dist_"), p))  # the failing runs first
    imgs = "".join(
        f'<figure><img src="{esc(p)}" alt="{esc(Path(p).stem)}"><figcaption>{esc(_caption(p, shown))}</figcaption></figure>'
        for p in order
    )
    return (
        f"<p>Campaign {esc(c.get('name', ''))}: {c.get('runs')} runs, {c.get('variants')} plant variants, scenarios "
        f"{esc(', '.join(c.get('scenarios', [])))}; digest <code>{esc(c.get('digest', ''))}</code>. "
        "Replay a run with <code>ctrlgen campaign FILE --replay ID</code>.</p>"
        + table(["controller", "word", "runs", *crits], rows, left=2)
        + f"<h2>Criteria</h2><ul>{means}</ul><h2>Plots</h2>"
        + imgs
    )
