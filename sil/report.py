"""The main job: design, plan, generate, compile, SIL for every controller at both word
lengths, one summary table, and plots of float vs fixed point in ``report/``."""

from __future__ import annotations

import os
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from generator.config import Config
from generator.design import CONTROLLERS, design_all
from generator.generate import WORD_DIRS, generate_files, stale_files, write_tree
from generator.jsonio import dumps

from .build import build
from .plots import plot_run
from .scenario import THESIS
from .sil import sil_check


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


def main_job(cfg: Config, out: Path, report: Path) -> tuple[list[dict], str]:
    """Run everything; returns the summary rows and the printed table."""
    t0 = time.perf_counter()
    d = design_all(cfg)
    files, plans = generate_files(cfg, d)
    if stale_files(files, out):
        write_tree(files, out)
    jobs = [(name, word) for word in WORD_DIRS for name in CONTROLLERS]
    with ThreadPoolExecutor(max_workers=max(1, min(4, os.cpu_count() or 1))) as pool:
        built = dict(zip(jobs, pool.map(lambda j: build(d, plans[j], source_dir=out / WORD_DIRS[j[1]]), jobs)))
    rows = []
    report.mkdir(parents=True, exist_ok=True)
    for job in jobs:
        b = built[job]
        res = sil_check(d, b, THESIS)
        traces = res.pop("_traces")
        folder = out / WORD_DIRS[job[1]]
        res["code_lines"] = code_lines(folder / f"{b.prefix}.c") + code_lines(folder / f"{b.prefix}.h")
        rows.append(res)
        plot_run(
            {"float": traces["float"], f"fixed {job[1]}-bit": traces["fixed"]},
            report / f"sil_{b.prefix}.png",
            f"{b.prefix}: float design vs generated C (thesis scenario)",
        )
    elapsed = time.perf_counter() - t0
    text = (
        format_summary(rows)
        + f"all {len(rows)} controllers within their bounds: {'yes' if all(r['within_bounds'] for r in rows) else 'NO'}; {elapsed:.1f} s\n"
    )
    (report / "summary.json").write_text(dumps(rows))
    (report / "summary.txt").write_text(text)
    return rows, text


def format_summary(rows: list[dict]) -> str:
    head = f"{'controller':<10} {'word':>4} {'bit-true':>8} {'max |du|':>10} {'bound':>10} {'ratio':>6} {'max |dy2|':>10} {'bound':>10} {'overshoot':>9} {'load peak':>9} {'noise u':>8} {'lines':>5}"
    lines = [head, "-" * len(head)]
    for r in rows:
        m = r["metrics"]
        ratio = r["error_bound_u"] / r["max_abs_err_u"] if r["max_abs_err_u"] > 0 else float("inf")
        lines.append(
            f"{r['controller']:<10} {r['word']:>4} {r['max_abs_diff_bittrue']:>8d} {r['max_abs_err_u']:>10.3g} {r['error_bound_u']:>10.3g} {ratio:>6.1f} "
            f"{r['max_abs_err_y2']:>10.3g} {r['error_bound_y2']:>10.3g} {m['overshoot']:>8.3g}% {m['load_peak']:>9.4g} {m['noise_u']:>8.4g} {r['code_lines']:>5d}"
        )
    return "\n".join(lines) + "\n"
