"""The generated C on embedded targets: cross builds, sizes, and bit-exact emulated runs.

``python -m sil.target [--generated DIR] [--compile-only] [--json]``

Targets
  cortex-m4   arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb, both word lengths; run on QEMU's
              mps2-an386 board (a Cortex-M4) with a minimal startup written here (vector table,
              .bss clearing) and semihosting (BKPT 0xAB) for the output and the exit status.
  atmega328p  avr-gcc -mmcu=atmega328p, both word lengths (AVR's ``int`` has 16 bits: the
              check that the int16 code has no integer-promotion problems); run on simavr,
              output through the emulated USART0, and each step timed with Timer1 (simavr
              counts cycles exactly, so the worst step's cycle count is reported).

1. Every controller of ``generated/int32`` and ``generated/int16`` is compiled on its own with
   ``-std=c99 -pedantic -Wall -Wextra -Wconversion -Werror -Os`` and the target's flags; the
   cross ``size`` gives .text, .data and .bss, and .data and .bss must be 0 (no mutable
   globals, no initialised data).
2. For each controller a test program is rendered from the strings in this module into a
   temporary folder: a table of integer inputs (the thesis scenario's closed-loop inputs at
   three windows, every pattern of {min, max, 0, -1} on the inputs, uniformly random words,
   then zeros), a loop over <prefix>_step printing the outputs and the states after each step
   in hex (and, for PFOH, <prefix>_ramp for every DAC slot and two larger j). The controller
   object is the strictly compiled one from step 1. The emulator's output is compared integer
   for integer with :class:`generator.bittrue.BitTrue` on the same inputs (and the ramp with
   the formula its header documents: clamp(sat(u_start + floor((2 min(j, M - 1) + 1) du / 2)), u_min, u_max), generator.bittrue.ramp_value).

Before running, the plan digests and file hashes in ``generated/manifest.json`` are checked
against the current plans, so a stale ``generated/`` is reported as such, not as a mismatch.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import random
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from functools import cache, lru_cache
from pathlib import Path

from generator.bittrue import BitTrue, ramp_value
from generator.config import Config
from generator.design import CONTROLLERS, Design, design_all
from generator.generate import WORD_DIRS, plan_digest
from generator.plan import Plan, make_plan
from generator.render import HELPER_HEADER, prefix_for, render_template

from .build import STRICT as HOST_STRICT

ROOT = Path(__file__).resolve().parent.parent
GENERATED = ROOT / "generated"
STRICT = (*HOST_STRICT, "-Os")  # the host build's strict flags, optimised for size
# the test program uses GNU asm and register variables (semihosting), so it is gnu99
PROGRAM_FLAGS = ("-std=gnu99", "-Wall", "-Wextra", "-Wconversion", "-Werror", "-Os")
AVR_HZ = 16_000_000
AVR_TIMER_PRESCALE = 8


class TargetError(RuntimeError):
    """A cross build, a link or an emulated run failed; the message has the tool's output."""


@dataclass(frozen=True)
class Target:
    name: str
    cc: str
    size: str
    cflags: tuple[str, ...]
    words: tuple[int, ...]
    emulator: str
    packages: str  # Debian packages that provide the tools

    def missing(self, emulate: bool = False) -> list[str]:
        """What this target lacks: tools not on PATH (the emulator too when ``emulate``), a C
        library without <stdint.h>, an emulator without the board."""
        tools = [self.cc, self.size] + ([self.emulator] if emulate else [])
        miss = [t for t in tools if shutil.which(t) is None]
        if self.cc not in miss and not _has_stdint(self.cc, self.cflags):
            miss.append(f"the C library of {self.cc} (<stdint.h>)")
        if emulate and self.emulator not in miss and not _emulator_ok(self.emulator):
            miss.append(f"{self.emulator} with {BOARD.get(self.emulator, '?')}")
        return miss

    def skip_reason(self, emulate: bool = False) -> str | None:
        miss = self.missing(emulate)
        if not miss:
            return None
        return f"{self.name}: {', '.join(miss)} not available (make target-setup: apt-get install {self.packages})"


BOARD = {"qemu-system-arm": "mps2-an386", "simavr": "atmega328p"}


@cache
def _has_stdint(cc: str, cflags: tuple[str, ...]) -> bool:
    """Whether ``cc`` compiles a file that includes <stdint.h> (its C library is installed)."""
    with tempfile.TemporaryDirectory(prefix="ctrlgen-probe-") as tmp:
        src = Path(tmp) / "probe.c"
        src.write_text("#include <stdint.h>\nint32_t probe(int16_t x) { return (int32_t)x * 2; }\n")
        res = subprocess.run([cc, *cflags, "-c", src.name, "-o", "probe.o"], cwd=tmp, capture_output=True, text=True)
        return res.returncode == 0


@cache
def _emulator_ok(emulator: str) -> bool:
    """Whether the emulator knows the board the test program is built for."""
    cmd = [emulator, "-M", "help"] if emulator.startswith("qemu") else [emulator, "--list-cores"]
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return BOARD[emulator] in res.stdout + res.stderr


TARGETS = {
    "cortex-m4": Target(
        name="cortex-m4",
        cc="arm-none-eabi-gcc",
        size="arm-none-eabi-size",
        cflags=("-mcpu=cortex-m4", "-mthumb"),
        words=(32, 16),
        emulator="qemu-system-arm",
        packages="gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm",
    ),
    "atmega328p": Target(
        name="atmega328p",
        cc="avr-gcc",
        size="avr-size",
        cflags=("-mmcu=atmega328p",),
        words=(16, 32),
        emulator="simavr",
        packages="gcc-avr avr-libc simavr",
    ),
}


def _run(cmd: list[str], cwd: Path, timeout: float = 120.0) -> subprocess.CompletedProcess:
    try:
        res = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as e:
        raise TargetError(f"{' '.join(cmd)}: no exit after {timeout:.0f} s (in {cwd})") from e
    if res.returncode != 0:
        raise TargetError(f"{' '.join(cmd)} failed (exit {res.returncode}) in {cwd}:\n{res.stdout}{res.stderr}")
    return res


# --------------------------------------------------------------------------- plans, manifest


@lru_cache(maxsize=1)
def nominal() -> Design:
    return design_all(Config())


@cache
def plan_for(controller: str, word: int) -> Plan:
    return make_plan(nominal(), controller, word)


def manifest_problems(generated: Path = GENERATED) -> list[str]:
    """Ways in which ``generated/`` differs from the current nominal plans: a plan digest or a
    file hash that does not match (``ctrlgen generate`` has not been run since a change)."""
    mf = generated / "manifest.json"
    if not mf.is_file():
        return [f"{mf}: missing"]
    manifest = json.loads(mf.read_text(encoding="utf-8"))
    problems = []
    for word, folder in WORD_DIRS.items():
        for name in CONTROLLERS:
            prefix = prefix_for(name, word)
            entry = manifest.get("controllers", {}).get(prefix)
            if entry is None:
                problems.append(f"{prefix}: not in the manifest")
            elif entry.get("plan_sha256") != plan_digest(plan_for(name, word)):
                problems.append(f"{prefix}: plan digest differs from the current plan (generated/ is stale)")
            for fname in (f"{prefix}.h", f"{prefix}.c", HELPER_HEADER):
                rel = f"{folder}/{fname}"
                p = generated / rel
                want = manifest.get("files", {}).get(rel)
                if not p.is_file():
                    problems.append(f"{rel}: missing")
                elif hashlib.sha256(p.read_text(encoding="utf-8").encode()).hexdigest() != want:
                    problems.append(f"{rel}: differs from the manifest's hash")
    return sorted(set(problems))


# --------------------------------------------------------------------------- cross builds


@dataclass
class SizeRow:
    target: str
    prefix: str
    word: int
    text: int
    data: int
    bss: int


def compile_controller(target: Target, source_dir: Path, prefix: str, out_dir: Path) -> Path:
    """``<prefix>.c`` compiled with the strict flags for ``target``; returns the object file."""
    obj = out_dir / f"{prefix}.{target.name}.o"
    _run([target.cc, *STRICT, *target.cflags, f"-I{source_dir}", "-c", str(source_dir / f"{prefix}.c"), "-o", str(obj)], out_dir)
    return obj


def object_size(target: Target, obj: Path) -> tuple[int, int, int]:
    """(text, data, bss) of an object, from the cross ``size`` (Berkeley format)."""
    res = _run([target.size, "-B", str(obj)], obj.parent)
    lines = res.stdout.strip().splitlines()
    text, data, bss = (int(x) for x in lines[-1].split()[:3])
    return text, data, bss


def compile_sizes(target: Target, word: int, generated: Path = GENERATED) -> list[SizeRow]:
    """Compile every controller of ``generated/int<word>`` for ``target``; sizes per controller."""
    source_dir = generated / WORD_DIRS[word]
    rows = []
    with tempfile.TemporaryDirectory(prefix=f"ctrlgen-{target.name}-{word}-") as tmp:
        for name in CONTROLLERS:
            prefix = prefix_for(name, word)
            obj = compile_controller(target, source_dir, prefix, Path(tmp))
            rows.append(SizeRow(target.name, prefix, word, *object_size(target, obj)))
    return rows


# --------------------------------------------------------------------------- input sequence

THESIS_WINDOWS = ((0, 320), (720, 800), (1455, 1535))  # step response; load step at 20 s; noise from 40 s


@dataclass
class Inputs:
    rows: list[list[int]]
    parts: dict[str, int] = field(default_factory=dict)  # part name -> number of steps


def input_sequence(d: Design, plan: Plan, seed: int = 7, random_steps: int = 128, zero_steps: int = 32) -> Inputs:
    """Integer inputs (in ``plan.program.inputs`` order) for an emulated run.

    realistic: the inputs the bit-true controller sees in the thesis scenario's closed loop
        (exact plant), at samples [0, 320), [720, 800) (load step at 20 s) and [1455, 1535)
        (noise from 40 s), converted with ``plan.formats[name].to_int``;
    extremes: every pattern of {word_min, word_max, 0, -1} on the inputs, each held for a few
        steps (saturation and the output limits engage);
    random: uniformly random words; zeros: all inputs 0 (recovery).
    """
    from sil.scenario import THESIS
    from sil.simulate import simulate_plan

    names = plan.program.inputs
    a = plan.arith
    tr, _ = simulate_plan(d, plan, THESIS)
    column = {"r": None, "y": 1, "y1": 0, "y2": 1}
    realistic = []
    for lo, hi in THESIS_WINDOWS:
        for k in range(lo, min(hi, len(tr.t))):
            row = []
            for n in names:
                x = float(tr.r[k]) if column[n] is None else float(tr.y_meas[k, column[n]])
                row.append(plan.formats[n].to_int(x))
            realistic.append(row)
    values = (a.word_min, a.word_max, 0, -1)
    patterns = [[]]
    for _ in names:
        patterns = [p + [v] for p in patterns for v in values]
    hold = max(2, 192 // len(patterns))
    extremes = [list(p) for p in patterns for _ in range(hold)]
    rng = random.Random(seed)
    rand = [[rng.randint(a.word_min, a.word_max) for _ in names] for _ in range(random_steps)]
    zeros = [[0] * len(names) for _ in range(zero_steps)]
    parts = {"realistic": len(realistic), "extremes": len(extremes), "random": len(rand), "zeros": len(zeros)}
    return Inputs(rows=realistic + extremes + rand + zeros, parts=parts)


# --------------------------------------------------------------------------- expected trace


def ramp_slots(plan: Plan, dac_updates: int) -> list[int]:
    """The j passed to <prefix>_ramp after each PFOH step: every slot, M, and the largest j."""
    return [*range(dac_updates), dac_updates, (1 << plan.word) - 1]


@dataclass
class Trace:
    init: list[int]
    steps: list[dict[str, list[int]]]  # per step: "o" outputs, "s" states, "q" ramp values (PFOH)


def expected_trace(plan: Plan, rows: list[list[int]], dac_updates: int) -> Trace:
    """The bit-true model on ``rows``: outputs, states after each step and the PFOH ramp."""
    bt = BitTrue(plan)
    out_fields = [f for f, _ in plan.program.outputs]
    out_idx = [bt.names.index(v) for _, v in plan.program.outputs]
    init = bt.state_ints()
    steps = []
    pfoh = plan.controller == "pfoh_lqg"
    for row in rows:
        vals = bt.step_int(list(row))
        rec = {"o": [vals[i] for i in out_idx], "s": bt.state_ints()}
        if pfoh:
            o = dict(zip(out_fields, rec["o"]))
            limits = plan.assign(plan.u_var).clamp
            rec["q"] = [
                ramp_value(o["u_start"], o["du"], j, dac_updates, plan.word, limits) for j in ramp_slots(plan, dac_updates)
            ]
        steps.append(rec)
    return Trace(init=init, steps=steps)


# --------------------------------------------------------------------------- test program


def c_int(v: int, word: int) -> str:
    """A C constant of the word type (the minimum written so that it has no wider type)."""
    if v == -(1 << (word - 1)):
        return f"INT{word}_MIN"
    return str(v)


def render_program(plan: Plan, rows: list[list[int]], dac_updates: int) -> str:
    """The test program for ``plan``'s controller on ``rows`` (both targets, by #if)."""
    w = plan.word
    prefix = prefix_for(plan.controller, w)
    p = plan.program
    if len(rows) * len(p.inputs) >= 1 << 16:
        raise ValueError("the input table is indexed by a 16-bit unsigned on AVR")
    per_line = 8
    flat = [c_int(v, w) for row in rows for v in row]
    table = [", ".join(flat[i : i + per_line]) for i in range(0, len(flat), per_line)]
    return render_template(
        "target/check_main.c.j2",
        prefix=prefix,
        word=w,
        rows=rows,
        table=table,
        inputs=list(p.inputs),
        outputs=[f for f, _ in p.outputs],
        states=list(p.states),
        ramp_slots=ramp_slots(plan, dac_updates) if plan.controller == "pfoh_lqg" else [],
    )


# --------------------------------------------------------------------------- emulated run


@dataclass
class EmulatedRun:
    target: str
    prefix: str
    steps: int  # steps the target printed
    matched: int  # steps whose outputs, states (and ramp) equal the model
    mismatches: int
    first_mismatch: str | None
    parts: dict[str, int]
    worst_cycles: int | None  # AVR: cycles of the slowest step (simavr is cycle-exact)
    best_cycles: int | None
    mean_cycles: float | None
    elf_text: int
    seconds: float

    @property
    def ok(self) -> bool:
        return self.mismatches == 0 and self.matched == sum(self.parts.values())


_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_RECORD = re.compile(r"([iosqt])(?: [0-9a-f]+)*")


def _signed(tok: str, word: int) -> int:
    v = int(tok, 16)
    return v - (1 << word) if v >= 1 << (word - 1) else v


def parse_output(text: str, word: int) -> tuple[list[int], list[dict[str, list[int]]], tuple[int, ...] | None, bool]:
    """(initial state, per-step records, (worst, best, total) timer ticks, END seen) from a run's output.
    Tolerates simavr's decoration of UART lines (colour codes, a '.' for the newline)."""
    init: list[int] = []
    steps: list[dict[str, list[int]]] = []
    ticks = None
    end = False
    for raw in _ANSI.sub("", text).splitlines():
        line = raw.rstrip().removesuffix(".")
        if line == "END":
            end = True
            continue
        m = _RECORD.fullmatch(line)
        if m is None:
            continue  # the emulator's own messages
        tag, rest = m.group(1), line[1:].split()
        if tag == "i":  # (long lists come in lines of at most 16 words)
            init = (init or []) + [_signed(t, word) for t in rest]
        elif tag == "o":
            steps.append({"o": [_signed(t, word) for t in rest]})
        elif tag in "sq" and steps:
            steps[-1][tag] = steps[-1].get(tag, []) + [_signed(t, word) for t in rest]
        elif tag == "t" and len(rest) == 3:
            ticks = tuple(int(x, 16) for x in rest)
    return init, steps, ticks, end


def compare(plan: Plan, want: Trace, init: list[int], got: list[dict[str, list[int]]]) -> tuple[int, int, str | None]:
    """(matched steps, mismatching steps, description of the first difference)."""
    fields = {"o": [f for f, _ in plan.program.outputs], "s": list(plan.program.states), "q": None}
    first = None
    if init != want.init:
        first = f"initial state: target {init}, model {want.init}"
    matched = bad = 0
    for k, (w, g) in enumerate(zip(want.steps, got)):
        if all(g.get(key) == val for key, val in w.items()):
            matched += 1
            continue
        bad += 1
        if first is None:
            for key, val in w.items():
                gv = g.get(key)
                if gv != val:
                    names = fields[key] or [f"ramp(j={j})" for j in ramp_slots(plan, len(val) - 2)]
                    diffs = [f"{n}: target {a}, model {b}" for n, a, b in zip(names, gv or [None] * len(val), val) if a != b]
                    first = f"step {k} ({key}): " + "; ".join(diffs[:4])
                    break
    bad += abs(len(want.steps) - len(got))
    if first is None and len(want.steps) != len(got):
        first = f"target printed {len(got)} steps, model has {len(want.steps)}"
    if init != want.init:
        bad += 1
    return matched, bad, first


def build_program(target: Target, plan: Plan, rows: list[list[int]], dac_updates: int, source_dir: Path, folder: Path) -> Path:
    """Render, compile (the controller with the strict flags) and link the test program."""
    prefix = prefix_for(plan.controller, plan.word)
    obj = compile_controller(target, source_dir, prefix, folder)
    (folder / "target_main.c").write_text(render_program(plan, rows, dac_updates))
    main_o = folder / "target_main.o"
    _run([target.cc, *PROGRAM_FLAGS, *target.cflags, f"-I{source_dir}", "-c", "target_main.c", "-o", main_o.name], folder)
    elf = folder / f"{prefix}.{target.name}.elf"
    if target.name == "cortex-m4":
        (folder / "link.ld").write_text(render_template("target/mps2_an386.ld.j2"))
        link = [
            target.cc,
            *target.cflags,
            "-nostdlib",
            "-nostartfiles",
            "-T",
            "link.ld",
            main_o.name,
            str(obj),
            "-lgcc",
            "-o",
            elf.name,
        ]
    else:
        link = [target.cc, *target.cflags, "-Os", main_o.name, str(obj), "-o", elf.name]
    _run(link, folder)
    return elf


def emulate(target: Target, elf: Path, timeout: float = 120.0) -> str:
    """Run ``elf`` on the target's emulator; returns everything it printed."""
    if target.name == "cortex-m4":
        cmd = [
            target.emulator, "-M", "mps2-an386", "-cpu", "cortex-m4", "-display", "none", "-monitor", "none",
            "-serial", "none", "-semihosting-config", "enable=on,target=native", "-kernel", elf.name,
        ]  # fmt: skip
    else:
        cmd = [target.emulator, "-m", "atmega328p", "-f", str(AVR_HZ), elf.name]
    res = _run(cmd, elf.parent, timeout)
    return res.stdout + res.stderr


def run_emulated(
    target: Target,
    d: Design,
    plan: Plan,
    source_dir: Path | None = None,
    inputs: Inputs | None = None,
    keep: bool = False,
) -> EmulatedRun:
    """Build ``plan``'s controller from ``source_dir`` (default generated/int<word>) into the
    test program, run it on the target's emulator and compare with the bit-true model."""
    t0 = time.perf_counter()
    source_dir = source_dir or GENERATED / WORD_DIRS[plan.word]
    inputs = inputs or input_sequence(d, plan)
    dac = d.config.pfoh.dac_updates
    want = expected_trace(plan, inputs.rows, dac)
    prefix = prefix_for(plan.controller, plan.word)
    folder = Path(tempfile.mkdtemp(prefix=f"ctrlgen-{target.name}-{prefix}-"))
    try:
        elf = build_program(target, plan, inputs.rows, dac, source_dir, folder)
        elf_text = object_size(target, elf)[0]
        text = emulate(target, elf)
    finally:
        if not keep:
            shutil.rmtree(folder, ignore_errors=True)
    init, got, ticks, end = parse_output(text, plan.word)
    if "FAULT" in text:
        raise TargetError(f"{prefix} on {target.name}: the program faulted after {len(got)} steps")
    if not end:
        raise TargetError(f"{prefix} on {target.name}: no END in the output after {len(got)} steps:\n{text[-2000:]}")
    matched, bad, first = compare(plan, want, init, got)
    worst = best = mean = None
    if target.name == "atmega328p" and ticks is not None:
        worst, best = ticks[0] * AVR_TIMER_PRESCALE, ticks[1] * AVR_TIMER_PRESCALE
        mean = ticks[2] * AVR_TIMER_PRESCALE / max(1, len(got))
    return EmulatedRun(
        target=target.name,
        prefix=prefix,
        steps=len(got),
        matched=matched,
        mismatches=bad,
        first_mismatch=first,
        parts=dict(inputs.parts),
        worst_cycles=worst,
        best_cycles=best,
        mean_cycles=mean,
        elf_text=elf_text,
        seconds=time.perf_counter() - t0,
    )


# --------------------------------------------------------------------------- CLI


def report(generated: Path = GENERATED, emulate_runs: bool = True) -> tuple[list[dict], list[str]]:
    """One row per (target, controller) with the sizes and the emulated result; and problems."""
    rows: list[dict] = []
    problems: list[str] = []
    d = nominal()
    if emulate_runs:
        stale = manifest_problems(generated)
        if stale:
            problems += [f"generated/: {p}" for p in stale]
            emulate_runs = False
    for target in TARGETS.values():
        reason = target.skip_reason()
        if reason:
            problems.append(f"skipped: {reason}")
            continue
        can_run = emulate_runs and not target.missing(emulate=True)
        for word in target.words:
            try:
                sizes = compile_sizes(target, word, generated)
            except TargetError as e:
                problems.append(str(e))
                continue
            for s in sizes:
                row = {"target": target.name, "controller": s.prefix, "text": s.text, "data": s.data, "bss": s.bss}
                if s.data or s.bss:
                    problems.append(f"{target.name} {s.prefix}: .data {s.data} + .bss {s.bss} bytes (must be 0)")
                row["emulated"] = "compile only"
                if can_run:
                    name = s.prefix[: -len(str(word))]
                    try:
                        r = run_emulated(target, d, plan_for(name, word), generated / WORD_DIRS[word])
                    except TargetError as e:
                        problems.append(str(e).splitlines()[0])
                        row["emulated"] = "FAILED"
                    else:
                        row["emulated"] = f"{r.matched}/{r.steps} bit-exact" if r.ok else f"MISMATCH {r.mismatches}"
                        row["worst_cycles"] = r.worst_cycles
                        row["best_cycles"] = r.best_cycles
                        row["mean_cycles"] = r.mean_cycles
                        if not r.ok:
                            problems.append(
                                f"{target.name} {s.prefix}: {r.mismatches} mismatching steps; first: {r.first_mismatch}"
                            )
                rows.append(row)
    return rows, problems


def format_table(rows: list[dict]) -> str:
    head = ("target", "controller", ".text B", "data+bss B", "emulated", "AVR cycles/step min..max (at 16 MHz)")
    body = []
    for r in rows:
        cyc = "-"
        if r.get("worst_cycles"):
            cyc = f"{r['best_cycles']}..{r['worst_cycles']} ({r['worst_cycles'] / AVR_HZ * 1e6:.0f} us)"
        body.append((r["target"], r["controller"], str(r["text"]), str(r["data"] + r["bss"]), r["emulated"], cyc))
    widths = [max(len(x) for x in col) for col in zip(head, *body)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    lines = [fmt.format(*head), fmt.format(*("-" * w for w in widths))]
    lines += [fmt.format(*b) for b in body]
    return "\n".join(line.rstrip() for line in lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sil.target", description=__doc__.splitlines()[0])
    ap.add_argument("--generated", type=Path, default=GENERATED, help="folder with int32/ and int16/ (default generated/)")
    ap.add_argument("--compile-only", action="store_true", help="cross builds and sizes, no emulated runs")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    rows, problems = report(args.generated, emulate_runs=not args.compile_only)
    if args.json:
        sys.stdout.write(json.dumps({"rows": rows, "problems": problems}, indent=2) + "\n")
    else:
        print(format_table(rows))
        if rows and any("bit-exact" in r["emulated"] for r in rows):
            print(
                "emulated: the controller's outputs and states after every step equal the bit-true model "
                "(thesis closed-loop inputs, every {min,max,0,-1} pattern, random words, zeros)"
            )
        for p in problems:
            print(p if p.startswith("skipped:") else f"problem: {p}")
    failed = [p for p in problems if not p.startswith("skipped:")]
    return 1 if failed or not rows else 0


if __name__ == "__main__":
    raise SystemExit(main())
