"""``make bench``'s timing of the commands against a baseline commit, in the same run.

The baseline is checked out with ``git worktree add`` into a temporary folder and imported
through a folder of links that lays it out as the package (``ctrlgen`` = its generator/,
``ctrlgen.sil`` = its sil/), first on PYTHONPATH, so no second install is needed. Each round
runs the baseline, then this tree with an empty cache (cold), then this tree again (warm, the
cache the cold run filled); the commands write into temporary folders, never into the tree.
The environment is passed as it is (BLAS threads included), so each side runs as shipped.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

TARGETS = {
    ("run", "warm"): 10.0,
    ("run", "cold"): 20.0,
    ("generate", "cold"): 3.0,
    ("generate", "warm"): 3.0,
    ("report", "warm"): 15.0,
}
"""Wall-time targets, s: make run under 10 s warm and 20 s cold, generate under 3 s, the review
site (ctrlgen report) under 15 s warm."""


@contextlib.contextmanager
def baseline(rev: str) -> Iterator[Path]:
    """A folder to put first on PYTHONPATH to import ``rev`` as ``ctrlgen``."""
    tmp = Path(tempfile.mkdtemp(prefix="ctrlgen-bench-"))
    tree = tmp / "tree"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(tree), rev], check=True)
    try:
        pkg = tmp / "path" / "ctrlgen"
        pkg.mkdir(parents=True)
        for entry in (tree / "generator").iterdir():
            (pkg / entry.name).symlink_to(entry)
        (pkg / "sil").symlink_to(tree / "sil")
        (pkg / "templates").symlink_to(tree / "templates")
        yield tmp / "path"
    finally:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)], check=False)
        shutil.rmtree(tmp, ignore_errors=True)


def timed(cmd: list[str], env: dict[str, str], cwd: Path) -> tuple[float, float, int]:
    """Wall and CPU seconds (user + system, with every child) of a command, and the peak RSS
    (KiB) of its largest process."""
    with tempfile.TemporaryFile() as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err, env=env, cwd=cwd)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
        if proc.returncode not in (0, 1):  # 1: a check failed; the timing stands
            err.seek(0)
            last = err.read().decode(errors="replace").strip().splitlines()[-1:]
            raise SystemExit(f"bench: {' '.join(cmd)} failed ({proc.returncode}): {' '.join(last)}")
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss


def _command(name: str, work: Path) -> list[str]:
    cli = [sys.executable, "-m", "ctrlgen.cli"]
    if name == "run":
        return [*cli, "run", "--out", str(work / "generated"), "--report", str(work / "report")]
    if name == "report":
        return [*cli, "report", "--out", str(work / "report"), "--generated", str(ROOT / "generated")]
    return [*cli, "generate", "--out", str(work / "gen")]


def measure(
    rev: str, rounds: int, commands=("run", "generate", "report")
) -> dict[tuple[str, str], list[tuple[float, float, int]]]:
    """(command, side) -> [(wall, cpu)] over the rounds, the sides alternating: the baseline,
    this tree with an empty cache (cold), the same again (warm)."""
    results: dict[tuple[str, str], list[tuple[float, float, int]]] = {}
    env = {k: v for k, v in os.environ.items() if k not in ("CTRLGEN_CACHE", "PYTHONPATH")}
    with baseline(rev) as path, tempfile.TemporaryDirectory(prefix="ctrlgen-bench-work-") as tmp:
        for r in range(rounds):
            for name in commands:
                cache = Path(tmp) / f"cache-{name}-{r}"
                sides = {"base": env | {"PYTHONPATH": str(path)}, "cold": env | {"CTRLGEN_CACHE": str(cache)}}
                sides["warm"] = sides["cold"]
                for side, side_env in sides.items():
                    work = Path(tmp) / "work"
                    shutil.rmtree(work, ignore_errors=True)
                    work.mkdir()
                    results.setdefault((name, side), []).append(timed(_command(name, work), side_env, work))
    return results


def report(results: dict, rev: str) -> list[str]:
    """The table: min and median of wall and CPU time per command and side, the medians'
    ratios to the baseline's, the peak RSS and the targets."""
    n = len(next(iter(results.values())))
    lines = [
        f"Commands against {rev}, {n} alternating rounds (wall and CPU s: min, median; cold: this tree with an empty "
        "cache, warm: again with the cache the cold run filled)",
        f"  {'command':<9} {'side':<5} {'wall min':>8} {'median':>7} {'CPU min':>8} {'median':>7} {'wall ratio':>10} {'CPU ratio':>9} {'MiB':>5}  target",
    ]
    for name in dict.fromkeys(c for c, _ in results):
        bw, bc = (statistics.median(t[i] for t in results[(name, "base")]) for i in (0, 1))
        for side in ("base", "cold", "warm"):
            ts = results[(name, side)]
            wall, cpu = [t[0] for t in ts], [t[1] for t in ts]
            ratio = f"{statistics.median(wall) / bw:>9.2f}x {statistics.median(cpu) / bc:>8.2f}x" if side != "base" else " " * 20
            target = TARGETS.get((name, side))
            goal = f"  < {target:g} s: {'met' if statistics.median(wall) < target else 'NOT met'} (median)" if target else ""
            mib = max(t[2] for t in ts) / 1024
            lines.append(
                f"  {name:<9} {side:<5} {min(wall):>8.2f} {statistics.median(wall):>7.2f} {min(cpu):>8.2f} {statistics.median(cpu):>7.2f} {ratio} {mib:>5.0f}{goal}"
            )
    return lines
