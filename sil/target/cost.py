"""Cost of one controller step on the Cortex-M cores: executed instructions per
``<prefix>_step`` (counted on QEMU, bit-exact with the model in the same run), .text, stack
frames, and the distance to the multiply-accumulate bound of the plan.

The bound and its instruction counting are the generator's cost model
(:mod:`ctrlgen.fixed.cost`), by which the plan also weighs its realizations.
"""

from __future__ import annotations

import statistics
from dataclasses import dataclass, field
from pathlib import Path

from ctrlgen.codegen.generate import WORD_DIRS
from ctrlgen.design.designs import CONTROLLERS
from ctrlgen.fixed.cost import mac_bound, products
from ctrlgen.fixed.plan import Plan
from ctrlgen.sil.target.emulate import EmulatedRun, run_emulated
from ctrlgen.sil.target.toolchain import GENERATED, TARGETS, Target, TargetError
from ctrlgen.sil.target.vectors import Inputs, input_sequence, nominal, plan_for

# (target, optimisation level) of the cost table, in its column order
CONFIGS = (("cortex-m4", "-O2"), ("cortex-m4", "-Os"), ("cortex-m0plus", "-Os"), ("cortex-m0plus", "-O2"))
STAT_PARTS = ("realistic", "extremes")  # the min, mean, max of the table are over these inputs
COUNT_METHOD = (
    "executed instructions counted on QEMU with -icount shift=10 (each instruction advances the virtual clock "
    "by 1024 ns) from SysTick read in assembly right before and after the call; converted with a calibration "
    "loop of known length (2n+1 instructions, n up to 10000) timed in the same run, which must come out exact; "
    "cross-checked (tests, --check-count) against QEMU's single-step execution log (-singlestep -d exec,nochain, "
    "one line per executed instruction)"
)


@dataclass
class Stats:
    min: int
    mean: float
    max: int

    @classmethod
    def of(cls, xs: list[int]) -> Stats:
        return cls(min(xs), statistics.fmean(xs), max(xs))

    def cell(self) -> str:
        return f"{self.min}" if self.min == self.max else f"{self.min}..{self.max} ({self.mean:.0f})"


@dataclass
class CostRow:
    controller: str  # prefix, e.g. pid32
    target: str
    opt: str
    instructions: Stats  # over STAT_PARTS
    by_part: dict[str, Stats]
    step_text: int  # bytes of <prefix>_step
    text: int  # bytes of .text of the whole controller object
    step_stack: int  # bytes of <prefix>_step's frame (-fstack-usage)
    stack_qualifier: str
    stack_used: int  # most bytes of stack a step used, callees included (measured on the emulator)
    calls: list[str]  # library functions the step calls (their frames are in stack_used)
    products: int
    bound: int
    bit_exact: str  # "832/832" or "MISMATCH n: first difference"
    trace_checked: int = 0  # steps whose count the single-step log confirmed (cost_table's check_steps)
    profile: dict[str, tuple[float, float]] = field(default_factory=dict)  # function -> (instructions, calls) per step

    @property
    def ratio(self) -> float:
        return self.instructions.max / self.bound

    def to_json(self) -> dict:
        d = dict(self.__dict__)
        d["instructions"] = self.instructions.__dict__
        d["by_part"] = {k: v.__dict__ for k, v in self.by_part.items()}
        d["ratio"] = round(self.ratio, 3)
        return d


def cost_row(run: EmulatedRun, plan: Plan, inputs: Inputs) -> CostRow:
    """The cost of one emulated run (its per-step counts and the object's sizes and frames)."""
    if len(run.instructions) != len(inputs.rows):
        raise TargetError(f"{run.prefix} on {run.target}: {len(run.instructions)} step counts for {len(inputs.rows)} steps")
    sl = inputs.part_slices()
    by_part = {name: Stats.of(run.instructions[s]) for name, s in sl.items() if s.stop > s.start}
    chosen = [n for name in STAT_PARTS for n in run.instructions[sl[name]]]
    step = f"{run.prefix}_step"
    frame, qual = run.stack[step]
    return CostRow(
        controller=run.prefix,
        target=run.target,
        opt=run.opt,
        instructions=Stats.of(chosen),
        by_part=by_part,
        step_text=run.text[step],
        text=sum(run.text.values()),
        step_stack=frame,
        stack_qualifier=qual,
        stack_used=run.stack_used if run.stack_used is not None else -1,
        calls=run.calls,
        products=products(plan),
        bound=mac_bound(plan),
        bit_exact=f"{run.matched}/{run.steps}" if run.ok else f"MISMATCH {run.mismatches}: {run.first_mismatch}",
    )


def measure(target: Target, name: str, word: int, opt: str, generated: Path = GENERATED, inputs: Inputs | None = None) -> CostRow:
    d, plan = nominal(), plan_for(name, word)
    inputs = inputs or input_sequence(d, plan)
    run = run_emulated(target, d, plan, generated / WORD_DIRS[word], inputs=inputs, opt=opt)
    return cost_row(run, plan, inputs)


def trace_check(
    target: Target, name: str, word: int, opt: str, inputs: Inputs, generated: Path = GENERATED
) -> tuple[str | None, dict[str, tuple[float, float]]]:
    """Count the steps of a short run both ways (SysTick under -icount, single-step log): a
    description of the first disagreement (or None), and per function the mean instructions
    and calls per step (where the time goes)."""
    d, plan = nominal(), plan_for(name, word)
    run = run_emulated(target, d, plan, generated / WORD_DIRS[word], inputs=inputs, opt=opt, trace=True)
    traced = run.traced
    if traced is None or not traced.counts or run.instructions != traced.counts:
        return f"{run.prefix} on {target.name} {opt}: counted {run.instructions}, single-step log {traced}", {}
    steps = len(traced.counts)
    return None, {f: (k / steps, traced.entries.get(f, 0) / steps) for f, k in traced.by_function.items()}


def cost_table(
    generated: Path = GENERATED, configs=CONFIGS, words=(32, 16), controllers=CONTROLLERS, check_steps: int = 0
) -> tuple[list[CostRow], list[str]]:
    """Every controller of ``generated/`` on every (core, level) of ``configs``; and problems
    (a mismatch with the model, a failed run, a skipped core). With ``check_steps``, each build
    is also run on that many inputs of each part with the single-step count (:func:`trace_check`)."""
    rows: list[CostRow] = []
    problems: list[str] = []
    skipped = set()
    for word in words:
        for name in controllers:
            inputs = input_sequence(nominal(), plan_for(name, word))
            for tname, opt in configs:
                target = TARGETS[tname]
                reason = target.skip_reason(emulate=True)
                if reason:
                    skipped.add(f"skipped: {reason}")
                    continue
                try:
                    row = measure(target, name, word, opt, generated, inputs)
                except TargetError as e:
                    problems.append(str(e).splitlines()[0])
                    continue
                if row.bit_exact.startswith("MISMATCH"):
                    problems.append(f"{row.controller} on {tname} {opt}: {row.bit_exact}")
                if check_steps:
                    sample = inputs.sample(check_steps)
                    bad, row.profile = trace_check(target, name, word, opt, sample, generated)
                    row.trace_checked = 0 if bad else len(sample.rows)
                    if bad:
                        problems.append(bad)
                rows.append(row)
    return rows, problems + sorted(skipped)


def _grid(head: tuple[str, ...], body: list[tuple[str, ...]], right_from: int, right_to: int | None = None) -> str:
    """A text table; columns right_from .. right_to - 1 right-aligned (numbers)."""
    widths = [max(len(x) for x in col) for col in zip(head, *body)]
    right = range(right_from, len(head) if right_to is None else right_to)

    def fmt(cells):
        return "  ".join(c.rjust(w) if i in right else c.ljust(w) for i, (c, w) in enumerate(zip(cells, widths))).rstrip()

    return "\n".join([fmt(head), fmt(["-" * w for w in widths]), *(fmt(b) for b in body)])


def config_label(tname: str, opt: str) -> str:
    return f"{TARGETS[tname].label} {opt}"


def format_summary(rows: list[CostRow], configs=CONFIGS) -> str:
    """The issue-style table: per controller the instructions per step on every (core, level)
    (min..max (mean) over the thesis scenario and the extremes), products, bound, best M4 ratio."""
    by = {(r.controller, r.target, r.opt): r for r in rows}
    controllers = list(dict.fromkeys(r.controller for r in rows))
    head = ("controller", *(config_label(t, o) for t, o in configs), "products", "M4 bound", "best M4 mean/bound", "max/bound")
    body = []
    for c in controllers:
        cells = [by[(c, t, o)].instructions.cell() if (c, t, o) in by else "-" for t, o in configs]
        any_row = next(r for r in rows if r.controller == c)
        m4 = [by[(c, t, o)] for t, o in configs if t == "cortex-m4" and (c, t, o) in by]
        ratio = f"{min(r.ratio for r in m4):.2f}" if m4 else "-"
        mean_ratio = f"{min(r.instructions.mean for r in m4) / any_row.bound:.2f}" if m4 else "-"
        body.append((c, *cells, str(any_row.products), str(any_row.bound), mean_ratio, ratio))
    return _grid(head, body, 1)


def format_detail(rows: list[CostRow]) -> str:
    head = (
        "controller", "core", "opt", "min", "mean", "max", "x M4 bound", "step .text B", "object .text B",
        "stack B used (frame)", "calls", "bit-exact",
    )  # fmt: skip
    body = [
        (
            r.controller, TARGETS[r.target].label, r.opt, str(r.instructions.min), f"{r.instructions.mean:.1f}",
            str(r.instructions.max), f"{r.ratio:.2f}", str(r.step_text), str(r.text), f"{r.stack_used} ({r.step_stack} {r.stack_qualifier})",
            ",".join(r.calls) or "-", r.bit_exact,
        )
        for r in rows
    ]  # fmt: skip
    return _grid(head, body, 3, 10)


def format_profile(rows: list[CostRow]) -> str:
    """Where the instructions of a step go: per build, the functions' shares (single-step log)."""
    body = []
    for r in rows:
        if r.profile:
            total = sum(k for k, _ in r.profile.values())
            parts = ", ".join(
                f"{f} {k:.0f} ({100 * k / total:.0f} %, {c:.0f} call{'s' if round(c) != 1 else ''})"
                for f, (k, c) in r.profile.items()
            )
            body.append((r.controller, TARGETS[r.target].label, r.opt, f"{total:.0f}", parts))
    return _grid(("controller", "core", "opt", "per step", "instructions per step by function"), body, 3, 4) if body else ""


def recommended_levels(rows: list[CostRow]) -> dict[tuple[str, int], tuple[str, dict[str, float]]]:
    """(core, word) -> (the level with the fewest mean instructions summed over the controllers,
    those sums per level); only where every controller was measured at more than one level."""
    means: dict[tuple[str, int], dict[str, dict[str, float]]] = {}
    for r in rows:
        means.setdefault((r.target, int(r.controller[-2:])), {}).setdefault(r.opt, {})[r.controller] = r.instructions.mean
    out = {}
    for key, per in means.items():
        if len(per) > 1 and len({frozenset(m) for m in per.values()}) == 1:
            sums = {opt: sum(m.values()) for opt, m in per.items()}
            out[key] = (min(sums, key=lambda o: (sums[o], o != "-Os")), sums)  # a tie goes to the smaller code
    return out


def format_recommended(rows: list[CostRow]) -> str:
    lines = []
    for (tname, word), (best, per) in sorted(recommended_levels(rows).items()):
        sums = ", ".join(f"{o} {s:.0f}" for o, s in sorted(per.items()))
        lines.append(f"{TARGETS[tname].label} int{word}: {best} (mean instructions summed over the controllers: {sums})")
    return "\n".join(lines)
