"""``make bench``'s timing of ``ctrlgen plan`` for one continuous loop sampled at 1, 10 and 50
kHz: the DC motor position PID of examples/dc_motor_pid.toml (closed-loop poles from 0.57 to
3,700 rad/s), planned at 32 bits with no cache. Its responses take 16 s to decay, 16,000 to
800,000 periods: the l1 sums (doubling blocks) and the evidence runs (the loop scenario's
window, at most 5,000 periods) keep the plan's time flat over the rates."""

from __future__ import annotations

import os
import re
import sys
import tempfile
from pathlib import Path

from ctrlgen.sil.bench.jobs import timed

ROOT = Path(__file__).resolve().parent.parent
RATES_HZ = (1e3, 1e4, 5e4)
LOOP = ROOT / "examples" / "dc_motor_pid.toml"


def config_at(h: float, folder: Path) -> Path:
    """examples/dc_motor_pid.toml with sampling.h = ``h``, written into ``folder``."""
    text, n = re.subn(r"(?m)^h = .*$", f"h = {h!r}", LOOP.read_text(), count=1)
    assert n == 1, "examples/dc_motor_pid.toml lost its sampling.h"
    path = folder / f"motor_{h:g}.toml"
    path.write_text(text)
    return path


def plan_rates(rounds: int = 3) -> list[str]:
    """The table: wall and CPU seconds (min over ``rounds``) of ``ctrlgen plan --word 32`` per rate."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | {"CTRLGEN_CACHE": "off"}
    lines = [
        f"ctrlgen plan of one continuous loop ({LOOP.name}, 32 bits, no cache) at three rates (s, min of {rounds})",
        f"  {'rate':>8} {'h':>8} {'wall':>7} {'CPU':>7}",
    ]
    with tempfile.TemporaryDirectory(prefix="ctrlgen-bench-rates-") as tmp:
        for rate in RATES_HZ:
            cfg = config_at(1.0 / rate, Path(tmp))
            cmd = [sys.executable, "-m", "ctrlgen.cli", "plan", "--config", str(cfg), "--word", "32"]
            runs = [timed(cmd, env, Path(tmp)) for _ in range(rounds)]
            wall, cpu = min(r[0] for r in runs), min(r[1] for r in runs)
            lines.append(f"  {rate / 1e3:>5g} kHz {1.0 / rate:>8.0e} {wall:>7.2f} {cpu:>7.2f}")
    return lines


if __name__ == "__main__":
    print("\n".join(plan_rates(int(sys.argv[1]) if len(sys.argv) > 1 else 3)))
