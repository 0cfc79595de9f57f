"""The generated C on embedded targets (``-m target``; skipped when a toolchain is missing).

Cross builds of generated/ with the strict flags and -Os for a Cortex-M4 and a Cortex-M0+
(arm-none-eabi-gcc) and an ATmega328P (avr-gcc, 16-bit int), .data and .bss zero; emulated runs
on QEMU (mps2-an386, microbit) and simavr equal to the bit-true model integer for integer, at
realistic inputs and at the integer extremes; runs of deliberately broken copies of the C, to
show that the check can fail; and the instruction counts of the Cortex-M runs, checked
against a second counting method, against known added instructions and between builds.
"""

from __future__ import annotations

import json
import re
import shutil

import pytest

from ctrlgen.codegen.render import cint, prefix_for
from ctrlgen.codegen.trace import INT_CONST, int_value
from ctrlgen.design.designs import CONTROLLERS
from ctrlgen.fixed import cost
from ctrlgen.fixed.bittrue import BitTrue, ramp_value
from ctrlgen.sil.target import cli as CLI
from ctrlgen.sil.target import cost as C
from ctrlgen.sil.target import emulate as R
from ctrlgen.sil.target import toolchain as T
from ctrlgen.sil.target import vectors as V

pytestmark = pytest.mark.target

TARGET_WORDS = [(t, w) for t in T.TARGETS for w in T.TARGETS[t].words]
RUNS = [(t, n, w) for t, w in TARGET_WORDS for n in CONTROLLERS]


def need(target: T.Target, emulate: bool = False) -> None:
    reason = target.skip_reason(emulate)
    if reason:
        pytest.skip(reason)


@pytest.fixture(scope="module")
def generated_problems():
    return V.manifest_problems()


@pytest.fixture(scope="module")
def sequences():
    """One input sequence per plan (the thesis closed loop is simulated once per controller)."""
    cache = {}

    def get(name: str, word: int) -> V.Inputs:
        if (name, word) not in cache:
            cache[(name, word)] = V.input_sequence(V.nominal(), V.plan_for(name, word))
        return cache[(name, word)]

    return get


@pytest.mark.slow
@pytest.mark.parametrize("tname, word", TARGET_WORDS)
def test_cross_compile_strict_with_no_data_or_bss(tname, word):
    target = T.TARGETS[tname]
    need(target)
    rows = T.compile_sizes(target, word)
    assert [r.prefix for r in rows] == [prefix_for(n, word) for n in CONTROLLERS]
    for r in rows:
        assert r.text > 0, r
        assert (r.data, r.bss) == (0, 0), f"{tname} {r.prefix}: .data {r.data}, .bss {r.bss}"


@pytest.mark.parametrize("name, word", [("pid", 32), ("pfoh_lqg", 16)])
def test_input_sequence_has_realistic_values_and_the_extremes(sequences, name, word):
    plan = V.plan_for(name, word)
    seq = sequences(name, word)
    a = plan.arith
    assert len(seq.rows) == sum(seq.parts.values())
    realistic = seq.rows[: seq.parts["realistic"]]
    for j, n in enumerate(plan.program.inputs):
        col = [row[j] for row in seq.rows]
        assert a.word_min in col and a.word_max in col and 0 in col and -1 in col, n
        # the closed-loop part stays inside the proven ranges, far from the word limits
        assert all(a.word_min < row[j] < a.word_max for row in realistic), n
    assert plan.formats["r"].to_real(realistic[1][0]) == pytest.approx(1.0)  # the unit step
    # the realistic part saturates nothing; the rest drives the saturations and the output limits
    bt = BitTrue(plan)
    for row in realistic:
        bt.step_int(row)
    assert sum(bt.saturations.values()) == 0 and sum(bt.clamps.values()) == 0
    for row in seq.rows[len(realistic) :]:
        bt.step_int(row)
    assert sum(bt.saturations.values()) > 0 and bt.clamps[plan.u_var] > 0


def test_comparison_reports_a_single_wrong_integer():
    plan = V.plan_for("zoh_lqg", 32)
    rows = [[0, 0, 0], [1 << 29, 12345, -6789], [-1, 0, 1]]
    want = V.expected_trace(plan, rows, 8)
    got = [{k: list(v) for k, v in rec.items()} for rec in want.steps]
    assert V.compare(plan, want, list(want.init), got) == (3, 0, None)
    got[1]["s"][2] += 1
    matched, bad, first = V.compare(plan, want, list(want.init), got)
    assert (matched, bad) == (2, 1)
    assert first.startswith(f"step 1 (s): {plan.program.states[2]}:")
    assert V.compare(plan, want, list(want.init), got[:2])[1] == 2  # a missing step counts


def test_ramp_model_takes_late_slots_as_the_last_and_clamps():
    lim = (-20480, 20480)
    assert ramp_value(100, 10, 0, 8, 16, lim) == 105
    assert ramp_value(100, 10, 7, 8, 16, lim) == 175
    assert ramp_value(100, 10, 65535, 8, 16, lim) == ramp_value(100, 10, 8, 8, 16, lim) == 175  # the last slot
    assert ramp_value(100, -3, 0, 8, 16, lim) == 98  # floor(-3 / 2) = -2
    assert ramp_value(20000, 32767, 7, 8, 16, lim) == 20480  # clamped to u_max


@pytest.mark.slow
@pytest.mark.parametrize("tname, name, word", RUNS)
def test_emulated_run_is_bit_exact(generated_problems, sequences, tname, name, word):
    target = T.TARGETS[tname]
    need(target, emulate=True)
    assert not generated_problems, f"generated/ does not match the current plans (run ctrlgen generate): {generated_problems}"
    plan = V.plan_for(name, word)
    r = R.run_emulated(target, V.nominal(), plan, inputs=sequences(name, word))
    assert r.steps == sum(r.parts.values())
    assert r.ok, f"{r.prefix} on {tname}: {r.mismatches} mismatching steps, first: {r.first_mismatch}"
    if tname == "atmega328p":
        # simavr counts cycles exactly: even the slowest step fits the period five times over at 16 MHz
        # (the slowest, pfoh_lqg32 at the integer extremes: 47,600 cycles, 11 % of the period)
        assert 0 < r.best_cycles <= r.worst_cycles < 0.2 * plan.program.h * R.AVR_HZ
    else:
        # every step counted (the run's calibration loops came out exact, or it would have raised)
        assert len(r.instructions) == r.steps and min(r.instructions) >= cost.products(plan)
        assert r.stack_used >= r.stack[f"{r.prefix}_step"][0] - 8  # the frame, less alignment padding never written


def _copy_generated(tmp_path, word):
    dst = tmp_path / f"int{word}"
    shutil.copytree(T.GENERATED / f"int{word}", dst)
    return dst


@pytest.mark.slow
@pytest.mark.parametrize("tname", list(T.TARGETS))
def test_a_changed_coefficient_is_caught(tmp_path, sequences, tname):
    """pid32 with one coefficient off by one LSB: the comparison must fail."""
    target = T.TARGETS[tname]
    need(target, emulate=True)
    folder = _copy_generated(tmp_path, 32)
    c = folder / "pid32.c"
    text, n = re.subn(INT_CONST + ",", lambda m: f"{cint(int_value(m) + 1, 32)},", c.read_text(), count=1)
    assert n == 1
    c.write_text(text)
    r = R.run_emulated(target, V.nominal(), V.plan_for("pid", 32), source_dir=folder, inputs=sequences("pid", 32))
    assert not r.ok and r.mismatches > 0 and r.first_mismatch.startswith("step ")


@pytest.mark.slow
@pytest.mark.parametrize("tname", list(T.TARGETS))
def test_a_missing_widening_cast_is_caught_only_with_16_bit_int(tmp_path, sequences, tname):
    """pid16 without the (int32_t) casts on its products: the strict flags accept it, on a
    32-bit int it still computes right, on the AVR (16-bit int) the products overflow."""
    target = T.TARGETS[tname]
    need(target, emulate=True)
    folder = _copy_generated(tmp_path, 16)
    c = folder / "pid16.c"
    text = c.read_text()
    text, n = re.subn(r"\(int32_t\)(\(-)?INT16_C\(", lambda m: f"{m.group(1) or ''}INT16_C(", text)
    assert n > 0
    c.write_text(text)
    r = R.run_emulated(target, V.nominal(), V.plan_for("pid", 16), source_dir=folder, inputs=sequences("pid", 16))
    if tname == "atmega328p":
        assert r.mismatches > 0
    else:
        assert r.ok  # 32-bit int on the Cortex-M cores


@pytest.mark.slow
def test_cli_prints_the_table(capsys):
    if all(t.skip_reason() for t in T.TARGETS.values()):
        pytest.skip("no cross compiler installed (make target-setup)")
    assert CLI.main(["--compile-only"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].split()[:2] == ["target", "controller"]
    for t in T.TARGETS.values():
        if not t.skip_reason():
            for w in t.words:
                for n in CONTROLLERS:
                    assert re.search(rf"^{t.name}\s+{prefix_for(n, w)}\s+\d+\s+0\s+compile only", out, re.M), (t.name, n, w)


# --------------------------------------------------------------------------- instruction counts

CORTEX_M = [t for t in T.TARGETS if T.TARGETS[t].cortex_m]


def _synthetic_ticks(instructions: int, per: float, overhead: int, jitter: int) -> int:
    return round((instructions + overhead) * per) + jitter


def test_instruction_counts_invert_the_icount_clock():
    """SysTick ticks = (instructions + overhead) * ticks per instruction, +-1 tick: the
    conversion returns the instructions exactly, and refuses a calibration that is not exact."""
    per, overhead = 16.384, 9  # the microbit's 16 MHz SysTick at 1024 ns per instruction
    cal = {n: _synthetic_ticks(V.calibration_instructions(n), per, overhead, (-1) ** n) for n in V.CALIBRATION_LOOPS}
    steps = [1, 31, 518, 5307, 65535]
    ticks = [_synthetic_ticks(n, per, overhead, j) for n, j in zip(steps, (1, -1, 0, 1, -1))]
    assert V.instruction_counts(cal, ticks) == steps
    off = {**cal, 100: cal[100] + round(per)}  # the loop of length 100 one instruction long
    with pytest.raises(ValueError, match="length 100 timed as 202.0[0-9] instructions, executes 201"):
        V.instruction_counts(off, ticks)
    with pytest.raises(ValueError, match="ticks per instruction"):
        V.instruction_counts({n: 5 for n in V.CALIBRATION_LOOPS}, ticks)  # a clock that does not count instructions
    with pytest.raises(ValueError, match="not within 1/4"):
        V.instruction_counts(cal, [round(100.5 * per)])


def test_output_parser_reads_counts_and_calibration():
    text = "i 00000000\nk 0 00000031\nk 000003e8 0000c84d\no fffffffe\ns 00000001\nc 000005c6 00000054\nEND\n"
    out = V.parse_output(text, 32)
    assert out.init == [0] and out.calibration == {0: 0x31, 1000: 0xC84D} and out.end
    assert out.steps == [{"o": [-2], "s": [1], "c": [0x5C6, 0x54]}]


def test_bound_counts_the_products_and_the_roundings_of_the_plan():
    from dataclasses import replace

    plan = V.plan_for("pid", 32)
    sums = [a for a in plan.assigns if a.copy_of is None]
    assert cost.products(plan) == sum(len(a.terms) for a in sums) > 0
    # what the shipped C performs on its common path, read from its text: the products inside
    # the limit-active blocks are skipped, each rounding-error feedback adds two (programs
    # with and without feedback: the 32-bit PID and PFOH ship none, the PI and the 16-bit PFOH do)
    seen_blocks = seen_feedback = 0
    for name, word in (("pid", 32), ("pfoh_lqg", 32), ("pi", 32), ("pfoh_lqg", 16)):
        p = V.plan_for(name, word)
        src = (T.GENERATED / f"int{word}" / f"{name}{word}.c").read_text()
        blocks = re.findall(r"the limit is active.*?\n    \}", src, re.S)
        in_limits = sum(len(re.findall(r"INT\d+_C\(-?\d+\)\)? \*|CTRLGEN_MUL_I32", b)) for b in blocks)
        feedback = src.count("rounding-error feedback")
        assert feedback == sum(1 for a in p.assigns if a.residue)
        assert cost.limit_products(p) == in_limits and cost.residue_products(p) == 2 * feedback
        seen_blocks, seen_feedback = seen_blocks + len(blocks), seen_feedback + feedback
        rounded = sum(1 for a in p.assigns if a.copy_of is None)
        acc_cost = 7 if word == 32 else 2
        assert cost.mac_bound(p) == 2 * (cost.products(p) - in_limits + 2 * feedback) + acc_cost * rounded
    assert seen_blocks and seen_feedback
    first = sums[0]
    longer = replace(first, terms=first.terms + first.terms[:1])  # one product more
    copy = next(a for a in plan.assigns if a.copy_of is not None)
    grown = replace(plan, assigns=tuple(longer if a is first else a for a in plan.assigns) + (copy,))
    assert cost.products(grown) == cost.products(plan) + 1
    assert cost.mac_bound(grown) == cost.mac_bound(plan) + 2  # a copy costs nothing


@pytest.mark.slow
@pytest.mark.parametrize("tname", CORTEX_M)
def test_counts_agree_with_the_single_step_log_and_differ_between_levels(sequences, tname):
    """Two independent counts of the same runs (SysTick under -icount; one log line per executed
    instruction in single-step mode) agree step for step; -O2 and -Os code differ."""
    target = T.TARGETS[tname]
    need(target, emulate=True)
    plan = V.plan_for("pid", 32)
    short = sequences("pid", 32).sample(3, step=7)
    means = {}
    for opt in T.OPT_LEVELS:
        run = R.run_emulated(target, V.nominal(), plan, inputs=short, opt=opt, trace=True)
        traced = run.traced
        assert run.ok and len(traced.counts) == run.steps == len(short.rows)
        assert run.instructions == traced.counts, (opt, run.instructions, traced.counts)
        assert sum(traced.by_function.values()) == sum(traced.counts)
        assert traced.entries[f"{run.prefix}_step"] == len(short.rows)  # one call per step
        means[opt] = sum(traced.counts) / len(traced.counts)
    assert means["-O2"] != means["-Os"]


def _step_shim(target: T.Target, prefix: str, folder) -> tuple[str, ...]:
    """An object that runs 5 NOPs, then jumps to <prefix>_step (7 instructions), and the linker
    option that makes every call of <prefix>_step go through it."""
    src = folder / "shim.s"
    src.write_text(
        "    .syntax unified\n    .thumb\n    .text\n"
        f"    .global __wrap_{prefix}_step\n    .thumb_func\n__wrap_{prefix}_step:\n"
        + "    nop\n" * 5
        + f"    ldr r3, =__real_{prefix}_step\n    bx r3\n    .ltorg\n"
    )
    T.run_tool([target.cc, *target.cflags, "-c", src.name, "-o", "shim.o"], folder)
    return (str(folder / "shim.o"), f"-Wl,--wrap={prefix}_step")


@pytest.mark.slow
@pytest.mark.parametrize("tname", CORTEX_M)
def test_seven_added_instructions_are_counted(tmp_path, sequences, tname):
    target = T.TARGETS[tname]
    need(target, emulate=True)
    plan = V.plan_for("pfoh_lqg", 16)
    short = sequences("pfoh_lqg", 16).sample(4)
    plain = R.run_emulated(target, V.nominal(), plan, inputs=short)
    shimmed = R.run_emulated(target, V.nominal(), plan, inputs=short, link_extra=_step_shim(target, plan_prefix(plan), tmp_path))
    assert plain.ok and shimmed.ok
    assert [b - a for a, b in zip(plain.instructions, shimmed.instructions)] == [7] * len(short.rows)


def plan_prefix(plan) -> str:
    return prefix_for(plan.controller, plan.word)


@pytest.mark.slow
def test_cost_command_prints_every_core_and_level(capsys):
    if any(T.TARGETS[t].skip_reason(emulate=True) for t in CORTEX_M):
        pytest.skip("; ".join(T.TARGETS[t].skip_reason(emulate=True) or "" for t in CORTEX_M))
    assert CLI.main(["--cost", "--controllers", "pid16", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    rows = {(r["target"], r["opt"]): r for r in doc["rows"]}
    assert set(rows) == set(C.CONFIGS) and doc["problems"] == [] and "-icount" in doc["method"]
    plan = V.plan_for("pid", 16)
    n = len(V.input_sequence(V.nominal(), plan).rows)
    for r in rows.values():
        i = r["instructions"]
        assert r["controller"] == "pid16" and r["bit_exact"] == f"{n}/{n}"
        assert 0 < i["min"] <= i["mean"] <= i["max"] and r["ratio"] == round(i["max"] / cost.mac_bound(plan), 3)
        assert r["products"] == cost.products(plan) and r["step_text"] > 0 and r["stack_used"] > 0
    assert CLI.main(["--cost", "--controllers", "pid17"]) == 2


@pytest.mark.slow
def test_the_m0_board_refuses_cortex_m4_code(sequences):
    """QEMU's microbit executes ARMv6-M only: the Thumb-2 of a Cortex-M4 build locks it up, so
    the Cortex-M0+ counts are of ARMv6-M code on an ARMv6-M core."""
    from dataclasses import replace

    m0 = T.TARGETS["cortex-m0plus"]
    need(m0, emulate=True)
    wrong = replace(m0, cflags=T.TARGETS["cortex-m4"].cflags)
    with pytest.raises(T.TargetError, match="Lockup|faulted"):
        R.run_emulated(wrong, V.nominal(), V.plan_for("pid", 32), inputs=sequences("pid", 32).sample(2))


def test_recommended_level_sums_the_controllers_and_breaks_ties_for_size():
    def row(controller, tname, opt, mean):
        s = C.Stats(int(mean), mean, int(mean) + 1)
        return C.CostRow(controller, tname, opt, s, {}, 1, 1, 1, "static", 1, [], 8, 30, "1/1")

    rows = [row("pi32", "cortex-m4", "-O2", 30), row("pid32", "cortex-m4", "-O2", 60)]
    rows += [row("pi32", "cortex-m4", "-Os", 31), row("pid32", "cortex-m4", "-Os", 50)]
    rows += [row("pi16", "cortex-m4", "-O2", 26), row("pi16", "cortex-m4", "-Os", 26), row("pid16", "cortex-m4", "-Os", 9)]
    rec = C.recommended_levels(rows)
    assert rec[("cortex-m4", 32)] == ("-Os", {"-O2": 90, "-Os": 81})
    assert ("cortex-m4", 16) not in rec  # pid16 was not measured at -O2: no fair sum
    assert C.recommended_levels(rows[4:6])[("cortex-m4", 16)][0] == "-Os"  # a tie: the smaller code


_HELPER_CHECK = r"""
#include <stdio.h>
#include <inttypes.h>
#include "ctrlgen_fixed.h"
int main(void)
{
    long long c, x;
    while (scanf("%lld %lld", &c, &x) == 2) {
        const int64_t p = ctrlgen_mul_halves_i32((int32_t)c, (int32_t)x);
        printf("%" PRId64 " %" PRId32 "\n", p, ctrlgen_sat_i32((int64_t)c * (int64_t)x));
    }
    return 0;
}
"""


@pytest.mark.slow
@pytest.mark.parametrize("cc", ["gcc", "clang"])
def test_product_from_halves_and_saturation_are_exact(tmp_path, cc):
    """The ARMv6-M product (16-bit halves) and the one-test saturation, built on the host with
    UBSan: every pair of the word's edge values and 20,000 random pairs give the exact product
    and the exact clamp (Python's integers)."""
    import random
    import subprocess

    if not shutil.which(cc):
        pytest.skip(f"{cc} not installed")
    (tmp_path / "ctrlgen_fixed.h").write_text((T.GENERATED / "int32" / "ctrlgen_fixed.h").read_text())
    (tmp_path / "check.c").write_text(_HELPER_CHECK)
    flags = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Wconversion", "-Werror", "-O2"]
    ubsan = ["-fsanitize=undefined", "-fno-sanitize-recover=all", "-fno-wrapv"]
    subprocess.run([cc, *flags, *ubsan, "check.c", "-o", "check"], cwd=tmp_path, check=True)
    lo, hi = -(2**31), 2**31 - 1
    edges = [lo, lo + 1, hi - 1, hi] + [s * k for s in (-1, 1) for k in (0, 1, 2, 32767, 32768, 32769, 65535, 65536, 65537)]
    rng = random.Random(9)
    pairs = [(c, x) for c in edges for x in edges] + [(rng.randint(lo, hi), rng.randint(lo, hi)) for _ in range(20000)]
    pairs += [(rng.randint(-70000, 70000), rng.randint(lo, hi)) for _ in range(5000)]
    out = subprocess.run(
        ["./check"], cwd=tmp_path, input="".join(f"{c} {x}\n" for c, x in pairs), capture_output=True, text=True, check=True
    )
    got = [tuple(map(int, line.split())) for line in out.stdout.splitlines()]
    assert got == [(c * x, min(max(c * x, lo), hi)) for c, x in pairs]


def test_m0_word_choice_puts_cost_next_to_accuracy(monkeypatch):
    """The 16-bit M0+ table: the costs are the rows' means, the accuracies those of the bit-true
    loop (16 bits within the proven bound and coarser than 32), the verdict follows the noise."""
    from ctrlgen.sil.target import word16 as W

    def row(controller, opt, mean):
        return C.CostRow(
            controller, W.CORE, opt, C.Stats(int(mean), mean, int(mean) + 1), {}, 1, 1, 1, "static", 1, [], 8, 30, "1/1"
        )

    rows = [row("pid16", "-Os", 87.0), row("pid32", "-Os", 275.5), row("pid32", "-O2", 360.0), row("pi16", "-Os", 61.0)]
    [c] = W.word_choices(rows)  # pi has no 32-bit row: no fair comparison
    assert c.controller == "pid" and c.instructions == {16: 87.0, 32: 275.5} and c.speedup == 275.5 / 87.0
    assert 0 < c.err_y2[32] < c.err_y2[16] <= c.bound_y2[16] and 0 < c.err_u[32] < c.err_u[16]
    assert c.sixteen_is_enough == (c.err_y2[16] <= W.NOISE_AMPLITUDE / 10)
    monkeypatch.setattr(W, "GOOD_ENOUGH", c.err_y2[16] / 2)
    assert not c.sixteen_is_enough
    assert "pid" in W.format_word_choices([c]) and f"{c.speedup:.1f}" in W.format_word_choices([c])


_SAT16_CHECK = r"""
#include <stdio.h>
#include "ctrlgen_fixed.h"
int main(void)
{
    long x;
    while (scanf("%ld", &x) == 1) {
        printf("%d\n", (int)ctrlgen_sat_i16((int32_t)x));
    }
    return 0;
}
"""


@pytest.mark.slow
@pytest.mark.parametrize("minmax", [0, 1])
def test_both_int16_saturations_are_exact(tmp_path, minmax):
    """The int16 saturation in either form (SSAT-shaped min/max, one test of the high half),
    host build with UBSan: every value near and at the limits and at the int32 extremes."""
    import subprocess

    (tmp_path / "ctrlgen_fixed.h").write_text((T.GENERATED / "int16" / "ctrlgen_fixed.h").read_text())
    (tmp_path / "check.c").write_text(_SAT16_CHECK)
    flags = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Wconversion", "-Werror", "-O2", f"-DCTRLGEN_SAT_MINMAX={minmax}"]
    ubsan = ["-fsanitize=undefined", "-fno-sanitize-recover=all", "-fno-wrapv"]
    subprocess.run(["gcc", *flags, *ubsan, "check.c", "-o", "check"], cwd=tmp_path, check=True)
    xs = [-(2**31), 2**31 - 1, *range(-33000, -32500), *range(-300, 300), *range(32500, 33000), -(2**16), 2**16]
    out = subprocess.run(
        ["./check"], cwd=tmp_path, input="".join(f"{x}\n" for x in xs), capture_output=True, text=True, check=True
    )
    assert [int(v) for v in out.stdout.split()] == [min(max(x, -(2**15)), 2**15 - 1) for x in xs]


_ROUND_CHECK = r"""
#include <stdio.h>
#include "ctrlgen_fixed.h"
int main(void)
{
    long x;
    unsigned s;
    while (scanf("%ld %u", &x, &s) == 2) {
        printf("%ld\n", (long)ctrlgen_round_i32((int32_t)x, s));
    }
    return 0;
}
"""


@pytest.mark.slow
@pytest.mark.parametrize("halves", [0, 1])
def test_both_int32_roundings_are_floor_of_x_plus_half(tmp_path, halves):
    """ctrlgen_round_i32 in either form (the half-LSB constant; ARMv6-M's floor((floor(x / 2^(s-1))
    + 1) / 2)) is floor((x + 2^(s-1)) / 2^s), host build with UBSan: every shift, at the extremes
    where x + 2^(s-1) fits int32, around 0 and around the rounding boundaries."""
    import subprocess

    (tmp_path / "ctrlgen_fixed.h").write_text((T.GENERATED / "int16" / "ctrlgen_fixed.h").read_text())
    (tmp_path / "check.c").write_text(_ROUND_CHECK)
    flags = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Wconversion", "-Werror", "-O2", f"-DCTRLGEN_ROUND_HALVES={halves}"]
    ubsan = ["-fsanitize=undefined", "-fno-sanitize-recover=all", "-fno-wrapv"]
    subprocess.run(["gcc", *flags, *ubsan, "check.c", "-o", "check"], cwd=tmp_path, check=True)
    cases = []
    for s in range(1, 32):
        half = 1 << (s - 1)
        edges = [-(2**31), 2**31 - 1 - half, *range(-3, 4)]
        edges += [k * (1 << s) + d - half for k in (-5, -1, 0, 1, 7) for d in (-1, 0, 1)]
        cases += [(x, s) for x in edges if -(2**31) <= x <= 2**31 - 1 - half]
    out = subprocess.run(
        ["./check"], cwd=tmp_path, input="".join(f"{x} {s}\n" for x, s in cases), capture_output=True, text=True, check=True
    )
    assert [int(v) for v in out.stdout.split()] == [(x + (1 << (s - 1))) >> s for x, s in cases]
    assert len(cases) > 31 * 20
