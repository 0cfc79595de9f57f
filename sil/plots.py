"""PNG plots like the thesis's figures: positions y1, y2 on top, the control signal below.

Files are written to a temporary name and renamed, so a failed run leaves no partial PNG.
"""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ctrlgen.config_sections import THESIS_CONTROLLERS  # noqa: E402
from ctrlgen.sil.loop import Trace  # noqa: E402

PI, PID, ZOH, PFOH = THESIS_CONTROLLERS
TITLES = dict(
    zip(
        THESIS_CONTROLLERS, ("PI (3.1), sampled", "PID (3.2), sampled", "State feedback, ZOH (4.3)", "State feedback, PFOH (4.4)")
    )
) | {f"{PI}_continuous": "PI (3.1), continuous", f"{PID}_continuous": "PID (3.2), continuous"}


def _save(fig, path: Path) -> None:
    tmp = path.with_suffix(".tmp.png")
    fig.set_layout_engine(None)  # (a done tight_layout would have savefig draw the figure twice)
    fig.savefig(tmp, dpi=110, metadata={"Software": None})
    plt.close(fig)
    os.replace(tmp, path)


def plot_run(traces: dict[str, Trace], path: Path, title: str) -> None:
    """Overlay one or more runs: the plant outputs y1 .. yp (top), u (bottom)."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for label, tr in traces.items():
        l1 = ax1.plot(tr.t_fine, tr.y_fine[:, 0], lw=1.0, label=f"y1 {label}")[0]
        for i in range(1, tr.y_fine.shape[1]):
            ax1.plot(
                tr.t_fine,
                tr.y_fine[:, i],
                lw=1.0,
                ls=("--", ":", "-.")[(i - 1) % 3],
                color=l1.get_color(),
                label=f"y{i + 1} {label}",
            )
        ax2.plot(tr.t_fine, tr.u_fine, lw=0.8, color=l1.get_color(), label=f"u {label}")
    ax1.set_ylabel("position")
    ax1.set_title(title)
    ax1.grid(True, alpha=0.3)
    ax1.legend(fontsize=7, ncol=2)
    ax2.set_ylabel("u")
    ax2.set_xlabel("t (s)")
    ax2.grid(True, alpha=0.3)
    ax2.legend(fontsize=7)
    fig.tight_layout()
    _save(fig, path)


WINDOWS = ((0.0, 5.0, "reference step"), (19.8, 23.0, "load -0.1 at 20 s"), (40.0, 42.0, "noise from 40 s"))


def plot_windows(traces: dict[str, Trace], path: Path, title: str, windows=WINDOWS) -> None:
    """The thesis's Fig. 4.4-4.6 layout: the reference step, the load step and the noise, each
    zoomed; positions on top, u below."""
    fig, axes = plt.subplots(2, len(windows), figsize=(12, 6), sharex="col")
    for col, (t0, t1, label) in enumerate(windows):
        top, bottom = axes[0, col], axes[1, col]
        for name, tr in traces.items():
            sel = (tr.t_fine >= t0) & (tr.t_fine <= t1)
            l1 = top.plot(tr.t_fine[sel], tr.y_fine[sel, 0], lw=1.0, label=f"y1 {name}")[0]
            top.plot(tr.t_fine[sel], tr.y_fine[sel, 1], lw=1.0, ls="--", color=l1.get_color(), label=f"y2 {name}")
            bottom.plot(tr.t_fine[sel], tr.u_fine[sel], lw=0.8, color=l1.get_color(), label=f"u {name}")
        top.set_title(label, fontsize=9)
        bottom.set_xlabel("t (s)")
        for ax in (top, bottom):
            ax.grid(True, alpha=0.3)
    axes[0, 0].set_ylabel("position")
    axes[1, 0].set_ylabel("u")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    _save(fig, path)


def plot_all(runs: dict[str, Trace], out: Path) -> list[Path]:
    """One figure per run plus the thesis's comparisons (Fig. 4.4-4.6 and 5.1)."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, tr in runs.items():
        p = out / f"{name}.png"
        plot_run({name: tr}, p, TITLES.get(name, name))
        written.append(p)
    pairs = {
        "compare_zoh_pfoh.png": ("ZOH vs PFOH state feedback", (ZOH, PFOH)),
        "compare_load.png": ("PI, PID and ZOH state feedback", ("pi", "pid", "zoh_lqg")),
        "compare_pi_continuous.png": ("PI: sampled vs continuous", ("pi", "pi_continuous")),
        "compare_pid_continuous.png": ("PID: sampled vs continuous", ("pid", "pid_continuous")),
    }
    for fname, (title, names) in pairs.items():
        if all(n in runs for n in names):
            p = out / fname
            plot_run({n: runs[n] for n in names}, p, title)
            written.append(p)
            z = out / fname.replace(".png", "_zoom.png")
            plot_windows({n: runs[n] for n in names}, z, title)
            written.append(z)
    return written


def plot_difference(t, diffs: dict[str, tuple], path: Path, title: str) -> None:
    """fixed - float per signal at the samples, with the proven bound as a band:
    ``diffs`` maps a label ("u", "y2") to (difference array, bound)."""
    fig, axes = plt.subplots(len(diffs), 1, figsize=(8, 2.6 * len(diffs)), sharex=True, squeeze=False)
    for ax, (label, (diff, bound)) in zip(axes[:, 0], diffs.items()):
        ax.fill_between(t, -bound, bound, color="0.85", label=f"proven bound +-{bound:.3g}")
        ax.plot(t, diff, lw=0.8, label=f"{label} fixed - float (max {abs(diff).max():.3g})")
        ax.set_ylabel(label)
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    _save(fig, path)
