"""The main job: design, plan, generate, compile, SIL for every controller at both word
lengths, one summary table, and plots of float vs fixed point in ``report/``."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from ctrlgen.codegen.generate import WORD_DIRS, stale_files, write_tree
from ctrlgen.codegen.render import prefix_for
from ctrlgen.config import Config
from ctrlgen.design.designs import CONTROLLERS
from ctrlgen.jsonio import dumps
from ctrlgen.pipeline import design_all, generate_files
from ctrlgen.sil.drawn import drawn_all
from ctrlgen.sil.evidence import PARTS, evidence
from ctrlgen.sil.plots import plot_difference, plot_run


def code_lines(path: Path) -> int:
    """Non-blank lines that are not only comment."""
    n = 0
    in_comment = False
    for line in path.read_text().splitlines():
        s = line.strip()
        if in_comment:
            if "*/" in s:
                in_comment = False
                s = s.split("*/", 1)[1].strip()
            else:
                continue
        if s.startswith("/*"):
            if "*/" not in s:
                in_comment = True
            continue
        if s and not s.startswith("//") and not s.startswith("*"):
            n += 1
    return n


@dataclass
class MainJob:
    """What the main job made, for the review site to show without making it again."""

    design: object
    files: dict[str, str]
    plans: dict[tuple[str, int], object]
    evidence: dict[tuple[str, int], dict[str, object]]


def main_job(cfg: Config, out: Path, report: Path) -> tuple[list[dict], str, MainJob]:
    """Run everything; returns the summary rows, the printed table and what they came from."""
    t0 = time.perf_counter()
    d = design_all(cfg)
    files, plans = generate_files(cfg, d)
    if stale_files(files, out):
        write_tree(files, out)
    jobs = [(name, word) for word in WORD_DIRS for name in CONTROLLERS]
    plans = {job: plans[job] for job in jobs}
    found = evidence(d, plans, PARTS, {job: out / WORD_DIRS[job[1]] for job in jobs})
    rows, figures = [], []
    report.mkdir(parents=True, exist_ok=True)
    for job in jobs:
        ev, prefix, plan = found[job]["sil"], prefix_for(*job, cfg), plans[job]
        res = dict(ev.result) | found[job]["behaviour"]
        fx, fl = ev.fixed, ev.ideal
        diff = {"u": (fx.u - fl.u, res["bound_u_ideal"]), "y2": (fx.y[:, 1] - fl.y[:, 1], res["bound_y2_ideal"])}
        png = report / f"diff_{prefix}.png"
        figures.append(
            (
                png,
                plot_difference,
                (fx.t, diff, png, f"{prefix} ({plan.realization}): generated C - ideal float design (thesis scenario)"),
            )
        )
        folder = out / WORD_DIRS[job[1]]
        res["code_lines"] = code_lines(folder / f"{prefix}.c") + code_lines(folder / f"{prefix}.h")
        rows.append(res)
        png = report / f"sil_{prefix}.png"
        figures.append(
            (
                png,
                plot_run,
                ({"float": fl, f"fixed {job[1]}-bit": fx}, png, f"{prefix}: float design vs generated C (thesis scenario)"),
            )
        )
    drawn_all(figures)
    elapsed = time.perf_counter() - t0
    text = (
        format_summary(rows)
        + f"all {len(rows)} controllers within their bounds: {'yes' if all(r['within_bounds'] for r in rows) else 'NO'}; {elapsed:.1f} s\n"
    )
    (report / "summary.json").write_text(dumps(rows))
    (report / "summary.txt").write_text(text)
    return rows, text, MainJob(d, files, plans, found)


def format_summary(rows: list[dict]) -> str:
    head = f"{'controller':<10} {'word':>4} {'bit-true':>8} {'max |du|':>10} {'bound':>10} {'ratio':>6} {'max |dy2|':>10} {'bound':>10} {'overshoot':>9} {'load peak':>9} {'noise u':>8} {'lines':>5}"
    lines = [head, "-" * len(head)]
    lines2 = _behaviour_lines(rows)
    for r in rows:
        m = r["metrics"]
        ratio = r["error_bound_u"] / r["max_abs_err_u"] if r["max_abs_err_u"] > 0 else float("inf")
        lines.append(
            f"{r['controller']:<10} {r['word']:>4} {r['max_abs_diff_bittrue']:>8d} {r['max_abs_err_u']:>10.3g} {r['error_bound_u']:>10.3g} {ratio:>6.1f} "
            f"{r['max_abs_err_y2']:>10.3g} {r['error_bound_y2']:>10.3g} {m['overshoot']:>8.3g}% {m['load_peak']:>9.4g} {m['noise_u']:>8.4g} {r['code_lines']:>5d}"
        )
    return "\n".join(lines + [""] + lines2) + "\n"


def _behaviour_lines(rows: list[dict]) -> list[str]:
    """Against the float design: y2 after the load step (no noise, 50-60 s) in LSB of the y2
    input, |y2 - y2 of the ideal design| with its bound, the load peak beside the float one,
    the final y2 under the large loads, the realization."""
    if not rows or "realization" not in rows[0]:
        return []
    loads = list(rows[0]["large_load_final_err"])
    head = (
        f"{'controller':<10} {'word':>4} {'realization':<20} {'offset-free':>11} {'steady |dy2|':>12} {'LSB':>5} {'mean':>5} {'cycle':>5} {'floor':>5} "
        f"{'|y2-ideal|':>10} {'bound':>9} {'load peak':>9} {'float':>9} " + " ".join(f"{'final ' + n:>12}" for n in loads)
    )
    out = [
        "against the float design (steady: thesis scenario without noise, 50-60 s, max |y2 - float| and in LSB of the y2 input, "
        "its mean, half its peak-to-peak, and the floor: the float design with its inputs quantized; final: |y2 - float| at 60 s):",
        head,
        "-" * len(head),
    ]
    for r in rows:
        out.append(
            f"{r['controller']:<10} {r['word']:>4} {r['realization']:<20} {'yes' if r['offset_free'] else 'NO':>11} "
            f"{r['steady_state_err_y2']:>12.3g} {r['steady_state_err_y2'] / r['y2_lsb']:>5.2f} {r['steady_state_y2']['mean_lsb']:>+5.2f} "
            f"{r['steady_state_y2']['cycle_lsb']:>5.2f} {r['steady_state_floor_y2']['max_lsb']:>5.2f} "
            f"{r['max_abs_err_y2_ideal']:>10.3g} {r['bound_y2_ideal']:>9.3g} {r['metrics']['load_peak']:>9.4g} {r['float_load_peak']:>9.4g} "
            + " ".join(f"{r['large_load_final_err'][n]:>12.3g}" for n in loads)
        )
    return out
