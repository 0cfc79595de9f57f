"""Benchmarks (``make bench``): every number beside a baseline measured in the same run.

* SIL throughput: closed-loop steps per second with the C controller in the harness (the loop
  alone, and with the Python-side setup of a run), and the same closed loop with the float
  reference program (Python) -- the baseline.
* The commands ``ctrlgen run`` (the main job with the review site) and ``ctrlgen generate``,
  wall and CPU time and peak memory, against a baseline commit (``--against``, default the
  previous commit) checked out beside this tree, cold (an empty cache) and warm
  (:mod:`ctrlgen.sil.bench.jobs`).
* ``ctrlgen plan`` of one continuous loop at 1, 10 and 50 kHz (:mod:`ctrlgen.sil.bench.rates`).
* Per controller: bytes of state and of code (.text, host gcc -O2), and the bytes of state the
  float reference keeps (8 per double).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

from ctrlgen.config import Config
from ctrlgen.design.designs import CONTROLLERS
from ctrlgen.pipeline import design_all, make_plans
from ctrlgen.sil.build import STRICT, build, write_sources
from ctrlgen.sil.compiled import run_c
from ctrlgen.sil.scenario import THESIS
from ctrlgen.sil.simulate import loop_spec, simulate_program

ROOT = Path(__file__).resolve().parents[2]


def _best(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _text_bytes(obj: Path) -> int:
    out = subprocess.run(["size", str(obj)], capture_output=True, text=True, check=True).stdout.splitlines()[1].split()
    return int(out[0])


def sil_throughput(repeats: int) -> None:
    """The SIL throughput table and the memory per controller."""
    d = design_all(Config())
    print("SIL throughput, thesis scenario (closed-loop steps per second; best of", repeats, "runs)")
    print(f"  {'controller':<12} {'C loop':>12} {'C + setup':>12} {'float ref':>12} {'ratio':>8}   target >= 100,000 with C")
    worst = float("inf")
    sizes = []
    plans = make_plans(d, [(name, word) for word in (32, 16) for name in CONTROLLERS])
    for word in (32, 16):
        for name in CONTROLLERS:
            plan = plans[(name, word)]
            b = build(plan)
            spec = loop_spec(d, name)
            steps = int(round(THESIS.t_end / spec.h)) + 1
            runs = []
            t_e2e = _best(lambda b=b, runs=runs: runs.append(run_c(b, THESIS)), repeats)
            t_c = min(r.seconds for r in runs)  # the closed loop itself, inside the harness
            t_f = _best(lambda plan=plan, name=name: simulate_program(d, name, plan.program, THESIS), max(1, repeats // 2))
            c_rate, e_rate, f_rate = steps / t_c, steps / t_e2e, steps / t_f
            worst = min(worst, e_rate)
            print(f"  {b.prefix:<12} {c_rate:>12,.0f} {e_rate:>12,.0f} {f_rate:>12,.0f} {e_rate / f_rate:>7.0f}x")
            with tempfile.TemporaryDirectory() as tmp:
                write_sources(plan, Path(tmp))
                obj = Path(tmp) / "x.o"
                subprocess.run(["gcc", *STRICT, "-O2", "-c", f"{b.prefix}.c", "-o", str(obj)], cwd=tmp, check=True)
                text = _text_bytes(obj) if shutil.which("size") else -1
            sizes.append((b.prefix, b.ffi.sizeof(f"{b.prefix}_state"), 8 * len(plan.program.states), text))
    print("  C loop: the harness's closed loop alone; C + setup: with the Python side (plant sampling,")
    print("  disturbance, arrays); ratio: C + setup against the float reference loop, same scenario")
    print(f"  slowest C + setup: {worst:,.0f} steps/s = {worst / 1e5:.1f}x the 100,000 target")
    print()
    print("Memory per controller (bytes)")
    print(f"  {'controller':<12} {'C state':>8} {'float state':>12} {'ratio':>6} {'C code (.text, x86-64 -O2)':>28}")
    for prefix, st, fl, text in sizes:
        print(f"  {prefix:<12} {st:>8} {fl:>12} {st / fl:>6.2f} {text:>28}")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ctrlgen.sil.bench")
    ap.add_argument("--repeats", type=int, default=5, help="SIL throughput: runs per controller (the best counts)")
    ap.add_argument(
        "--against", default="HEAD~1", metavar="REV", help="the baseline commit of the command timings (default HEAD~1)"
    )
    ap.add_argument("--rounds", type=int, default=3, help="alternating rounds of the command timings (default 3)")
    ap.add_argument(
        "--only",
        choices=("sil", "commands", "rates"),
        help="only the SIL throughput and memory, the command timings or plan's rates",
    )
    args = ap.parse_args(argv)
    if args.only in (None, "sil"):
        sil_throughput(args.repeats)
        print()
    if args.only in (None, "rates"):
        from ctrlgen.sil.bench.rates import plan_rates

        print("\n".join(plan_rates(args.rounds)))
        print()
    if args.only in (None, "commands"):
        from ctrlgen.sil.bench.jobs import measure, report

        print("\n".join(report(measure(args.against, args.rounds), args.against)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
