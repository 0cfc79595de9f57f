"""Emulated runs: build the test program of one controller for a target, run it on QEMU or
simavr, and compare what it printed with the bit-true model; on the Cortex-M cores also count
the instructions of every step (see :func:`ctrlgen.sil.target.vectors.instruction_counts`) and, as an
independent check of that count, from QEMU's single-step execution trace."""

from __future__ import annotations

import bisect
import re
import shutil
import tempfile
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from ctrlgen.codegen.generate import WORD_DIRS
from ctrlgen.codegen.render import prefix_for, render_template
from ctrlgen.design.designs import Design
from ctrlgen.fixed.plan import Plan
from ctrlgen.sil.target.toolchain import (
    DEFAULT_OPT,
    GENERATED,
    PROGRAM_FLAGS,
    TARGETS,
    Target,
    TargetError,
    compile_controller,
    function_sizes,
    library_calls,
    object_size,
    run_tool,
    stack_usage,
    symbols,
)
from ctrlgen.sil.target.vectors import (
    Inputs,
    compare,
    expected_trace,
    input_sequence,
    instruction_counts,
    parse_output,
    render_program,
)

AVR_HZ = TARGETS["atmega328p"].clock_hz
AVR_TIMER_PRESCALE = 8
ICOUNT_SHIFT = 10  # QEMU -icount: 2^10 ns of virtual time per instruction (the largest shift)


@dataclass
class StepTrace:
    """The single-step log's view of the steps of a run."""

    counts: list[int]  # instructions of every call of <prefix>_step
    by_function: dict[str, int]  # instructions executed in each function, over all steps
    entries: dict[str, int]  # executions of each function's first instruction (its calls), over all steps


@dataclass
class EmulatedRun:
    target: str
    prefix: str
    opt: str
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
    instructions: list[int] = field(default_factory=list)  # Cortex-M: executed instructions of each step
    text: dict[str, int] = field(default_factory=dict)  # controller object: bytes of .text per function
    stack: dict[str, tuple[int, str]] = field(default_factory=dict)  # -fstack-usage per function
    calls: list[str] = field(default_factory=list)  # library functions the controller calls
    stack_used: int | None = None  # Cortex-M: most stack bytes a step used, callees included (measured)
    traced: StepTrace | None = None  # with run_emulated(trace=True): the single-step log's view

    @property
    def ok(self) -> bool:
        return self.mismatches == 0 and self.matched == sum(self.parts.values())


def build_program(
    target: Target,
    plan: Plan,
    rows: list[list[int]],
    dac_updates: int,
    source_dir: Path,
    folder: Path,
    opt: str = DEFAULT_OPT,
    link_extra: tuple[str, ...] = (),
) -> tuple[Path, Path]:
    """Render, compile (the controller with the strict flags at ``opt``) and link the test
    program (with ``link_extra``: further objects and linker options); returns (ELF,
    controller object)."""
    prefix = prefix_for(plan.controller, plan.word)
    obj = compile_controller(target, source_dir, prefix, folder, opt)
    (folder / "target_main.c").write_text(render_program(plan, rows, dac_updates))
    main_o = folder / "target_main.o"
    run_tool([target.cc, *PROGRAM_FLAGS, *target.cflags, f"-I{source_dir}", "-c", "target_main.c", "-o", main_o.name], folder)
    elf = folder / f"{prefix}.{target.name}{opt}.elf"
    if target.cortex_m:
        code, ram = target.memory
        script = render_template(
            "target/cortex_m.ld.j2", machine=target.machine, target=target.name, code_length=code, ram_length=ram
        )
        (folder / "link.ld").write_text(script)
        link = [
            target.cc,
            *target.cflags,
            "-nostdlib",
            "-nostartfiles",
            "-T",
            "link.ld",
            main_o.name,
            str(obj),
            *link_extra,
            "-lgcc",
        ]
    else:
        link = [target.cc, *target.cflags, "-Os", main_o.name, str(obj), *link_extra]
    run_tool([*link, "-o", elf.name], folder)
    return elf, obj


def qemu_command(target: Target, elf: Path, *extra: str) -> list[str]:
    return [
        target.emulator, "-M", target.machine, "-display", "none", "-monitor", "none", "-serial", "none",
        "-semihosting-config", "enable=on,target=native", *extra, "-kernel", elf.name,
    ]  # fmt: skip


def emulate(target: Target, elf: Path, timeout: float = 120.0) -> str:
    """Run ``elf`` on the target's emulator (QEMU with instruction counting); returns everything
    it printed."""
    if target.cortex_m:
        cmd = qemu_command(target, elf, "-icount", f"shift={ICOUNT_SHIFT}")
    else:
        cmd = [target.emulator, "-m", target.machine, "-f", str(AVR_HZ), elf.name]
    res = run_tool(cmd, elf.parent, timeout)
    return res.stdout + res.stderr


_TRACE_PC = re.compile(r"Trace \d+: \S+ \[[0-9a-f]+/([0-9a-f]+)/")


def traced_steps(target: Target, elf: Path, prefix: str, timeout: float = 300.0) -> StepTrace:
    """Instructions of every call of ``<prefix>_step`` counted from QEMU's execution log in
    single-step mode (``-singlestep -d exec,nochain``: one log line per executed instruction):
    the lines from the step's entry up to the return into counted_step, each attributed to the
    function (ELF symbol) it lies in. A second, independent count (no timer, no calibration)
    for checking :func:`instruction_counts`, and where the instructions go."""
    syms = symbols(target, elf)
    entry, back = syms[f"{prefix}_step"][0] & ~1, syms["counted_return"][0] & ~1
    names: dict[int, list[str]] = {}
    for name, (addr, _, kind) in syms.items():
        if kind in "tT":
            names.setdefault(addr & ~1, []).append(name)
    funcs = sorted((addr, "=".join(sorted(ns))) for addr, ns in names.items())  # aliases: __aeabi_lmul=__muldi3
    starts = [addr for addr, _ in funcs]
    log = elf.parent / "exec.log"
    run_tool(qemu_command(target, elf, "-singlestep", "-d", "exec,nochain", "-D", log.name), elf.parent, timeout)
    counts: list[int] = []
    per_pc: Counter[int] = Counter()
    n = None
    with log.open() as f:
        for line in f:
            m = _TRACE_PC.match(line)
            if m is None:
                continue
            pc = int(m.group(1), 16)
            if pc == entry and n is None:
                n = 0
            elif pc == back and n is not None:
                counts.append(n)
                n = None
            if n is not None:
                n += 1
                per_pc[pc] += 1
    log.unlink()
    by_function: Counter[str] = Counter()
    for pc, k in per_pc.items():
        by_function[funcs[bisect.bisect_right(starts, pc) - 1][1]] += k
    entries = {name: per_pc[addr] for addr, name in funcs if name in by_function}
    return StepTrace(counts=counts, by_function=dict(by_function.most_common()), entries=entries)


def _build_and_emulate(
    target: Target, plan: Plan, rows, dac: int, source_dir: Path, opt: str, link_extra, trace: bool, keep: bool
):
    """Build the test program in a folder of its own (removed unless ``keep``) and run it:
    the ELF's .text, the sizes, stack and library calls of its functions, what it printed,
    and its single-stepped run (``trace``, Cortex-M)."""
    prefix = prefix_for(plan.controller, plan.word)
    folder = Path(tempfile.mkdtemp(prefix=f"ctrlgen-{target.name}-{prefix}-"))
    traced = None
    try:
        elf, obj = build_program(target, plan, rows, dac, source_dir, folder, opt, link_extra)
        elf_text = object_size(target, elf)[0]
        sizes = (function_sizes(target, obj), stack_usage(obj), library_calls(target, obj))
        printed = emulate(target, elf)
        if trace and target.cortex_m:
            traced = traced_steps(target, elf, prefix)
    finally:
        if not keep:
            shutil.rmtree(folder, ignore_errors=True)
    return elf_text, sizes, printed, traced


def _timing(target: Target, out, prefix: str) -> tuple:
    """(worst, best, mean cycles, instruction counts) of the steps: counted instructions on a
    Cortex-M, the timer's cycles on the AVR."""
    ticks = [s["c"][0] for s in out.steps if "c" in s]
    worst = best = mean = None
    instructions = []
    if target.cortex_m:
        try:
            instructions = instruction_counts(out.calibration, ticks)
        except ValueError as e:
            raise TargetError(f"{prefix} on {target.name}: {e}") from e
    elif ticks:
        cycles = [t * AVR_TIMER_PRESCALE for t in ticks]  # 0xffff (overflow) shows as an implausible worst
        worst, best, mean = max(cycles), min(cycles), sum(cycles) / len(cycles)
    return worst, best, mean, instructions


def run_emulated(
    target: Target,
    d: Design,
    plan: Plan,
    source_dir: Path | None = None,
    inputs: Inputs | None = None,
    keep: bool = False,
    opt: str = DEFAULT_OPT,
    trace: bool = False,
    link_extra: tuple[str, ...] = (),
) -> EmulatedRun:
    """Build ``plan``'s controller from ``source_dir`` (default generated/int<word>) into the
    test program, run it on the target's emulator and compare with the bit-true model. With
    ``trace`` (Cortex-M) the program also runs in single-step mode (``EmulatedRun.traced``)."""
    t0 = time.perf_counter()
    source_dir = source_dir or GENERATED / WORD_DIRS[plan.word]
    inputs = inputs or input_sequence(d, plan)
    dac = d.config.pfoh.dac_updates
    want = expected_trace(plan, inputs.rows, dac)
    prefix = prefix_for(plan.controller, plan.word)
    elf_text, (text, stack, calls), printed, traced = _build_and_emulate(
        target, plan, inputs.rows, dac, source_dir, opt, link_extra, trace, keep
    )
    out = parse_output(printed, plan.word)
    if "FAULT" in printed:
        raise TargetError(f"{prefix} on {target.name}: the program faulted after {len(out.steps)} steps")
    if not out.end:
        raise TargetError(f"{prefix} on {target.name}: no END in the output after {len(out.steps)} steps:\n{printed[-2000:]}")
    matched, bad, first = compare(plan, want, out.init, out.steps)
    worst, best, mean, instructions = _timing(target, out, prefix)
    return EmulatedRun(
        target=target.name,
        prefix=prefix,
        opt=opt,
        steps=len(out.steps),
        matched=matched,
        mismatches=bad,
        first_mismatch=first,
        parts=dict(inputs.parts),
        worst_cycles=worst,
        best_cycles=best,
        mean_cycles=mean,
        elf_text=elf_text,
        seconds=time.perf_counter() - t0,
        instructions=instructions,
        stack_used=max((s["c"][1] for s in out.steps if len(s.get("c", ())) == 2), default=None),
        text=text,
        stack=stack,
        calls=calls,
        traced=traced,
    )
