"""What the embedded runs compute and are compared with, testable without a cross compiler:
the plans behind ``generated/`` (and whether its manifest still matches them), the input
table of a run, the bit-true model's trace on it, the test program's text, and the parsing
and comparison of what the emulator printed."""

from __future__ import annotations

import random
import re
from dataclasses import dataclass, field
from functools import cache, lru_cache
from pathlib import Path

from ctrlgen.codegen.generate import WORD_DIRS
from ctrlgen.codegen.generate import manifest_problems as check_tree
from ctrlgen.codegen.render import prefix_for, render_template
from ctrlgen.config import Config
from ctrlgen.design.designs import CONTROLLERS, Design
from ctrlgen.errors import ConfigError
from ctrlgen.fixed.bittrue import BitTrue, ramp_value
from ctrlgen.fixed.plan import Plan
from ctrlgen.pipeline import design_all, plan_controller
from ctrlgen.sil.target.toolchain import GENERATED

# --------------------------------------------------------------------------- plans, manifest


@lru_cache(maxsize=1)
def nominal() -> Design:
    return design_all(Config())


@cache
def plan_for(controller: str, word: int) -> Plan:
    return plan_controller(nominal(), controller, word)


def manifest_problems(generated: Path = GENERATED) -> list[str]:
    """Ways in which ``generated/`` differs from its manifest and from the current nominal plans
    (``ctrlgen generate`` has not been run since a change)."""
    try:
        return check_tree(generated, [plan_for(n, w) for w in WORD_DIRS for n in CONTROLLERS])
    except ConfigError as exc:
        return [str(exc)]


# --------------------------------------------------------------------------- input sequence

THESIS_WINDOWS = ((0, 320), (720, 800), (1455, 1535))  # step response; load step at 20 s; noise from 40 s


@dataclass
class Inputs:
    rows: list[list[int]]
    parts: dict[str, int] = field(default_factory=dict)  # part name -> number of steps

    def part_slices(self) -> dict[str, slice]:
        """part name -> its rows' slice of ``rows`` (the parts follow each other in order)."""
        out, k = {}, 0
        for name, n in self.parts.items():
            out[name] = slice(k, k + n)
            k += n
        return out

    def sample(self, per_part: int, step: int = 1) -> Inputs:
        """The first ``per_part`` rows of every part, every ``step``-th (a short run for tests)."""
        rows, parts = [], {}
        for name, sl in self.part_slices().items():
            chosen = self.rows[sl][::step][:per_part]
            rows += chosen
            parts[name] = len(chosen)
        return Inputs(rows=rows, parts=parts)


def input_sequence(d: Design, plan: Plan, seed: int = 7, random_steps: int = 128, zero_steps: int = 32) -> Inputs:
    """Integer inputs (in ``plan.program.inputs`` order) for an emulated run.

    realistic: the inputs the bit-true controller sees in the thesis scenario's closed loop
        (exact plant), at samples [0, 320), [720, 800) (load step at 20 s) and [1455, 1535)
        (noise from 40 s), converted with ``plan.formats[name].to_int``;
    extremes: every pattern of {word_min, word_max, 0, -1} on the inputs, each held for a few
        steps (saturation and the output limits engage);
    random: uniformly random words; zeros: all inputs 0 (recovery).
    """
    from ctrlgen.sil.scenario import THESIS
    from ctrlgen.sil.simulate import simulate_plan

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
    pfoh = plan.spec.ramp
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
    """The test program for ``plan``'s controller on ``rows`` (Cortex-M and AVR, by #if)."""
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
        ramp_slots=ramp_slots(plan, dac_updates) if plan.spec.ramp else [],
        calibration_loops=[n for n in CALIBRATION_LOOPS if n > 0],
    )


_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_RECORD = re.compile(r"([iosqck])(?: [0-9a-f]+)*")


def _signed(tok: str, word: int) -> int:
    v = int(tok, 16)
    return v - (1 << word) if v >= 1 << (word - 1) else v


@dataclass
class Output:
    """What a test program printed."""

    init: list[int]  # the state after <prefix>_init
    steps: list[
        dict[str, list[int]]
    ]  # per step: "o", "s", "q" as in Trace; "c": [timer ticks of the step, (Cortex-M) its stack bytes]
    calibration: dict[int, int]  # Cortex-M: calibration loop length (0: the empty function) -> ticks
    end: bool  # END seen


def console_lines(text: str) -> list[str]:
    """The lines a program printed, without simavr's decoration of UART lines (colour codes, a
    '.' for the newline)."""
    return [raw.rstrip().removesuffix(".") for raw in _ANSI.sub("", text).splitlines()]


def parse_output(text: str, word: int) -> Output:
    """Parse a run's output. Tolerates simavr's decoration of UART lines (colour codes, a '.'
    for the newline) and the emulator's own messages."""
    out = Output(init=[], steps=[], calibration={}, end=False)
    for line in console_lines(text):
        if line == "END":
            out.end = True
            continue
        m = _RECORD.fullmatch(line)
        if m is None:
            continue
        tag, rest = m.group(1), line[1:].split()
        if tag == "i":  # long lists come in lines of at most 16 words (simavr splits longer ones)
            out.init += [_signed(t, word) for t in rest]
        elif tag == "o":
            out.steps.append({"o": [_signed(t, word) for t in rest]})
        elif tag in "sq" and out.steps:
            out.steps[-1][tag] = out.steps[-1].get(tag, []) + [_signed(t, word) for t in rest]
        elif tag == "c" and out.steps and len(rest) in (1, 2):
            out.steps[-1]["c"] = [int(x, 16) for x in rest]
        elif tag == "k" and len(rest) == 2:
            out.calibration[int(rest[0], 16)] = int(rest[1], 16)
    return out


# --------------------------------------------------------------------------- instruction counts

# Lengths n of the calibration loop the Cortex-M test program times before its steps (the loop
# executes 2 n + 1 instructions; n = 0 stands for the empty function, 1 instruction).
CALIBRATION_LOOPS = (0, 1, 2, 3, 10, 100, 1000, 10000)


def calibration_instructions(n: int) -> int:
    """Instructions of the calibration function for length n (see the test program)."""
    return 1 if n == 0 else 2 * n + 1


def instruction_counts(calibration: dict[int, int], ticks: list[int]) -> list[int]:
    """Executed instructions of each timed call, from the SysTick ticks around it.

    QEMU with ``-icount shift=10`` advances its virtual clock by 2^10 ns per executed
    instruction, so a SysTick difference is (instructions + a fixed overhead) times a constant
    ticks-per-instruction. The constant comes from the two longest calibration loops, the overhead
    from the empty function; then every calibration length must come out exact, each within
    a quarter instruction of an integer, or the counts are refused (e.g. QEMU without -icount).
    """
    if not all(n in calibration for n in CALIBRATION_LOOPS):
        raise ValueError(f"calibration: lengths {sorted(calibration)} printed, {list(CALIBRATION_LOOPS)} expected")
    hi, lo = CALIBRATION_LOOPS[-1], CALIBRATION_LOOPS[-2]
    per = (calibration[hi] - calibration[lo]) / (calibration_instructions(hi) - calibration_instructions(lo))
    if per <= 1.0:
        raise ValueError(f"calibration: {per:.3f} timer ticks per instruction (is QEMU's -icount on?)")

    def count(t: int) -> float:
        return t / per

    overhead = round(count(calibration[0])) - calibration_instructions(0)
    for n in CALIBRATION_LOOPS:
        c = count(calibration[n])
        if abs(c - round(c)) > 0.25 or round(c) - overhead != calibration_instructions(n):
            raise ValueError(
                f"calibration: loop of length {n} timed as {c - overhead:.2f} instructions, "
                f"executes {calibration_instructions(n)} (ticks per instruction {per:.4f})"
            )
    counts = []
    for t in ticks:
        c = count(t)
        if abs(c - round(c)) > 0.25:
            raise ValueError(f"a step timed as {c - overhead:.2f} instructions: not within 1/4 of an integer")
        counts.append(round(c) - overhead)
    return counts


# --------------------------------------------------------------------------- comparison


def compare(plan: Plan, want: Trace, init: list[int], got: list[dict[str, list[int]]]) -> tuple[int, int, str | None]:
    """(matched steps, mismatching steps, description of the first difference); keys of ``got``
    that the model has no value for (the timing) are ignored."""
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
