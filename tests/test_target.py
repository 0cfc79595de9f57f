"""The generated C on embedded targets (``-m target``; skipped when a toolchain is missing).

Cross builds of generated/ with the strict flags and -Os for a Cortex-M4 (arm-none-eabi-gcc) and an
ATmega328P (avr-gcc, 16-bit int), .data and .bss zero; emulated runs on QEMU (mps2-an386) and
simavr equal to the bit-true model integer for integer, at realistic inputs and at the integer
extremes; and runs of deliberately broken copies of the C, to show that the check can fail.
"""

from __future__ import annotations

import re
import shutil

import pytest

from generator.bittrue import BitTrue, ramp_value
from generator.design import CONTROLLERS
from generator.render import prefix_for
from sil import target as T

pytestmark = pytest.mark.target

TARGET_WORDS = [(t, w) for t in T.TARGETS for w in T.TARGETS[t].words]
RUNS = [(t, n, w) for t, w in TARGET_WORDS for n in CONTROLLERS]


def need(target: T.Target, emulate: bool = False) -> None:
    reason = target.skip_reason(emulate)
    if reason:
        pytest.skip(reason)


@pytest.fixture(scope="module")
def generated_problems():
    return T.manifest_problems()


@pytest.fixture(scope="module")
def sequences():
    """One input sequence per plan (the thesis closed loop is simulated once per controller)."""
    cache = {}

    def get(name: str, word: int) -> T.Inputs:
        if (name, word) not in cache:
            cache[(name, word)] = T.input_sequence(T.nominal(), T.plan_for(name, word))
        return cache[(name, word)]

    return get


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
    plan = T.plan_for(name, word)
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
    plan = T.plan_for("zoh_lqg", 32)
    rows = [[0, 0, 0], [1 << 29, 12345, -6789], [-1, 0, 1]]
    want = T.expected_trace(plan, rows, 8)
    got = [{k: list(v) for k, v in rec.items()} for rec in want.steps]
    assert T.compare(plan, want, list(want.init), got) == (3, 0, None)
    got[1]["s"][2] += 1
    matched, bad, first = T.compare(plan, want, list(want.init), got)
    assert (matched, bad) == (2, 1)
    assert first.startswith(f"step 1 (s): {plan.program.states[2]}:")
    assert T.compare(plan, want, list(want.init), got[:2])[1] == 2  # a missing step counts


def test_ramp_model_takes_late_slots_as_the_last_and_clamps():
    lim = (-20480, 20480)
    assert ramp_value(100, 10, 0, 8, 16, lim) == 105
    assert ramp_value(100, 10, 7, 8, 16, lim) == 175
    assert ramp_value(100, 10, 65535, 8, 16, lim) == ramp_value(100, 10, 8, 8, 16, lim) == 175  # the last slot
    assert ramp_value(100, -3, 0, 8, 16, lim) == 98  # floor(-3 / 2) = -2
    assert ramp_value(20000, 32767, 7, 8, 16, lim) == 20480  # clamped to u_max


@pytest.mark.parametrize("tname, name, word", RUNS)
def test_emulated_run_is_bit_exact(generated_problems, sequences, tname, name, word):
    target = T.TARGETS[tname]
    need(target, emulate=True)
    assert not generated_problems, f"generated/ does not match the current plans (run ctrlgen generate): {generated_problems}"
    plan = T.plan_for(name, word)
    r = T.run_emulated(target, T.nominal(), plan, inputs=sequences(name, word))
    assert r.steps == sum(r.parts.values())
    assert r.ok, f"{r.prefix} on {tname}: {r.mismatches} mismatching steps, first: {r.first_mismatch}"
    if tname == "atmega328p":
        # simavr counts cycles exactly: even the slowest step fits the period many times over at 16 MHz
        assert 0 < r.best_cycles <= r.worst_cycles < 0.1 * plan.program.h * T.AVR_HZ


def _copy_generated(tmp_path, word):
    dst = tmp_path / f"int{word}"
    shutil.copytree(T.GENERATED / f"int{word}", dst)
    return dst


@pytest.mark.parametrize("tname", list(T.TARGETS))
def test_a_changed_coefficient_is_caught(tmp_path, sequences, tname):
    """pid32 with one coefficient off by one LSB: the comparison must fail."""
    target = T.TARGETS[tname]
    need(target, emulate=True)
    folder = _copy_generated(tmp_path, 32)
    c = folder / "pid32.c"
    text, n = re.subn(r"INT32_C\((-?\d+)\) \*", lambda m: f"INT32_C({int(m.group(1)) + 1}) *", c.read_text(), count=1)
    assert n == 1
    c.write_text(text)
    r = T.run_emulated(target, T.nominal(), T.plan_for("pid", 32), source_dir=folder, inputs=sequences("pid", 32))
    assert not r.ok and r.mismatches > 0 and r.first_mismatch.startswith("step ")


@pytest.mark.parametrize("tname", list(T.TARGETS))
def test_a_missing_widening_cast_is_caught_only_with_16_bit_int(tmp_path, sequences, tname):
    """pid16 without the (int32_t) casts on its products: the strict flags accept it, on a
    32-bit int it still computes right, on the AVR (16-bit int) the products overflow."""
    target = T.TARGETS[tname]
    need(target, emulate=True)
    folder = _copy_generated(tmp_path, 16)
    c = folder / "pid16.c"
    text = c.read_text()
    assert "(int32_t)INT16_C(" in text
    c.write_text(text.replace("(int32_t)INT16_C(", "INT16_C("))
    r = T.run_emulated(target, T.nominal(), T.plan_for("pid", 16), source_dir=folder, inputs=sequences("pid", 16))
    if tname == "atmega328p":
        assert r.mismatches > 0
    else:
        assert r.ok


def test_cli_prints_the_table(capsys):
    if all(t.skip_reason() for t in T.TARGETS.values()):
        pytest.skip("no cross compiler installed (make target-setup)")
    assert T.main(["--compile-only"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].split()[:2] == ["target", "controller"]
    for t in T.TARGETS.values():
        if not t.skip_reason():
            for w in t.words:
                for n in CONTROLLERS:
                    assert re.search(rf"^{t.name}\s+{prefix_for(n, w)}\s+\d+\s+0\s+compile only", out, re.M), (t.name, n, w)
