"""The 16-bit data path on the Cortex-M0+: the cost of each controller's step at 16 and 32 bits
next to its accuracy, the evidence for choosing the word length there.

ARMv6-M has a 32x32->32 multiply only, so a 16-bit word (16x16 products, 32-bit accumulator:
one MULS each) is much cheaper there than a 32-bit one (64-bit products from 16-bit halves).
Accuracy is that of the bit-true model (which every emulated run equals bit for bit) in closed
loop with the exact sampled plant on the thesis scenario, against the ideal float design: the
largest |u - u ideal| and |y2 - y2 ideal|, beside the proven bound on the latter. The measure of
"good enough" is the thesis scenario's own measurement noise (amplitude
:data:`NOISE_AMPLITUDE` on y): a word whose y2 error stays below a tenth of it is lost in it.
"""

from __future__ import annotations

from dataclasses import dataclass

from ctrlgen.design.designs import CONTROLLERS
from ctrlgen.sil.scenario import THESIS
from ctrlgen.sil.simulate import simulate_plan, simulate_program
from ctrlgen.sil.target.cost import CostRow, _grid
from ctrlgen.sil.target.vectors import nominal, plan_for

CORE, OPT = "cortex-m0plus", "-Os"
NOISE_AMPLITUDE = THESIS.noise_amp
GOOD_ENOUGH = NOISE_AMPLITUDE / 10  # y2 error below this: lost in the measurement noise


@dataclass(frozen=True)
class WordChoice:
    controller: str  # pi, pid, zoh_lqg, pfoh_lqg
    instructions: dict[int, float]  # word -> mean instructions per step on the M0+ at -Os
    err_u: dict[int, float]  # word -> max |u - u ideal|, thesis scenario
    err_y2: dict[int, float]  # word -> max |y2 - y2 ideal|
    bound_y2: dict[int, float]  # word -> proven bound on |y2 - y2 ideal|

    @property
    def speedup(self) -> float:
        return self.instructions[32] / self.instructions[16]

    @property
    def sixteen_is_enough(self) -> bool:
        return self.err_y2[16] <= GOOD_ENOUGH


def accuracy(name: str, word: int) -> tuple[float, float, float]:
    """(max |u - u ideal|, max |y2 - y2 ideal|, proven bound on the latter) of the bit-true
    controller in closed loop on the thesis scenario."""
    d, plan = nominal(), plan_for(name, word)
    fixed, _ = simulate_plan(d, plan, THESIS)
    ideal = simulate_program(d, name, plan.program, THESIS)
    bound = plan.error_bound["y2"] + plan.coefficient_error_bound["y2"]
    return float(abs(fixed.u - ideal.u).max()), float(abs(fixed.y[:, 1] - ideal.y[:, 1]).max()), bound


def word_choices(rows: list[CostRow]) -> list[WordChoice]:
    """One entry per controller measured on the M0+ at -Os at both word lengths."""
    mean = {r.controller: r.instructions.mean for r in rows if r.target == CORE and r.opt == OPT and r.bit_exact[0] != "M"}
    out = []
    for name in CONTROLLERS:
        if f"{name}16" not in mean or f"{name}32" not in mean:
            continue
        acc = {w: accuracy(name, w) for w in (16, 32)}
        out.append(
            WordChoice(
                controller=name,
                instructions={w: mean[f"{name}{w}"] for w in (16, 32)},
                err_u={w: a[0] for w, a in acc.items()},
                err_y2={w: a[1] for w, a in acc.items()},
                bound_y2={w: a[2] for w, a in acc.items()},
            )
        )
    return out


def format_word_choices(choices: list[WordChoice]) -> str:
    head = (
        "controller", "M0+ -Os int16", "int32", "int32/int16", "|u-ideal| int16", "int32",
        "|y2-ideal| int16", "(bound)", "int32", "int16 enough",
    )  # fmt: skip
    body = [
        (
            c.controller, f"{c.instructions[16]:.0f}", f"{c.instructions[32]:.0f}", f"{c.speedup:.1f}",
            f"{c.err_u[16]:.2g}", f"{c.err_u[32]:.2g}", f"{c.err_y2[16]:.2g}", f"({c.bound_y2[16]:.2g})",
            f"{c.err_y2[32]:.2g}", "yes" if c.sixteen_is_enough else "no",
        )
        for c in choices
    ]  # fmt: skip
    return _grid(head, body, 1, 9)
