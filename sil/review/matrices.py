"""The design's matrices as heatmap grids: a signed colour map symmetric about 0, the value in
each cell of a small matrix, a vector as one row."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ctrlgen.sil.review.svg import plt, save

MAX_CELLS = 8 * 10  # the value printed in each cell up to this many cells


def matrix_of(v) -> np.ndarray | None:
    """A design quantity as a 2-D float array (a vector as one row), or None for a number, a
    text, a table, or a list of poles (pairs [re, im], drawn in the z-plane, not here)."""
    if not isinstance(v, list) or not v:
        return None
    try:
        a = np.array(v, dtype=float)
    except (TypeError, ValueError):
        return None
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.size < 2:
        return None
    return a


def matrices(dj: dict) -> dict[str, np.ndarray]:
    """The design quantities of ``dj`` to draw as grids (not the pole lists)."""
    out = {}
    for k, v in dj.items():
        a = None if k.endswith("poles") else matrix_of(v)
        if a is not None:
            out[k] = a
    return out


def file_name(controller: str, name: str) -> str:
    return f"mat_{controller}_{re.sub(r'[^A-Za-z0-9_]', '_', name)}.svg"


def heatmap(a: np.ndarray, path: Path, title: str) -> Path:
    """One cell per entry, red positive, blue negative, white 0 (the colour scale symmetric
    about 0 from the largest |entry|); row and column indices as in the C sources' names."""
    a = np.asarray(a, dtype=float)
    rows, cols = a.shape
    m = float(np.max(np.abs(a))) or 1.0
    fig, ax = plt.subplots(figsize=(min(7.5, 0.75 + 0.7 * cols), 0.55 + 0.32 * rows + 0.3))
    mesh = ax.pcolormesh(np.arange(cols + 1) - 0.5, np.arange(rows + 1) - 0.5, a, cmap="RdBu_r", vmin=-m, vmax=m)
    if a.size <= MAX_CELLS:
        for i in range(rows):
            for j in range(cols):
                x = a[i, j]
                ax.text(j, i, f"{x + 0.0:.3g}", ha="center", va="center", fontsize=6, color="w" if abs(x) > 0.6 * m else "k")
    ax.set_ylim(rows - 0.5, -0.5)
    ax.set_xticks(range(cols))
    ax.set_yticks(range(rows))
    ax.tick_params(labelsize=6, length=0)
    ax.grid(False)
    ax.set_xlabel("column", fontsize=6)
    ax.set_ylabel("row", fontsize=6)
    ax.set_title(title, fontsize=7, y=1.0)  # (placed: nothing above the grid to avoid)
    cb = fig.colorbar(mesh, ax=ax, fraction=0.06 if cols > 2 else 0.15, pad=0.03)
    cb.ax.tick_params(labelsize=5)
    return save(fig, path)
