"""Frama-C Eva on every generated step function (arbitrary inputs and states, 32-bit and
16-bit-int machine models): no alarm; deliberately broken copies each raise one."""

from pathlib import Path

import pytest

from ctrlgen.sil.checks.eva import MACHDEPS, MUTATIONS, broken, controllers, expected_machdeps, frama_c, run_eva, struct_fields

ROOT = Path(__file__).resolve().parent.parent
CASES = controllers(ROOT / "generated")
needs = pytest.mark.skipif(frama_c() is None, reason="frama-c is not installed (make target-setup installs frama-c-base)")


def test_every_committed_controller_is_covered():
    assert len(CASES) == 8 and {w for _, _, w in CASES} == {16, 32}


def test_harness_reads_the_structs_of_the_header():
    folder, prefix, _ = next(c for c in CASES if c[1].startswith("pfoh_lqg"))
    f = struct_fields((folder / f"{prefix}.h").read_text(), prefix)
    assert [n for _, n in f["in"]] == ["r", "y1", "y2"] and len(f["state"]) > 5 and "u" in [n for _, n in f["out"]]


@pytest.mark.parametrize("folder, prefix, word", CASES, ids=[c[1] for c in CASES])
def test_broken_copies_differ_where_intended(folder, prefix, word):
    src = (folder / f"{prefix}.c").read_text()
    for kind in MUTATIONS:
        b = broken(src, prefix, kind)
        assert b != src and b[: src.index(f"{prefix}_step(")] == src[: src.index(f"{prefix}_step(")], kind


@pytest.mark.slow
@needs
@pytest.mark.parametrize("machdep", MACHDEPS)
@pytest.mark.parametrize("folder, prefix, word", CASES, ids=[c[1] for c in CASES])
def test_eva_no_alarm_and_every_broken_copy_caught(folder, prefix, word, machdep):
    r = run_eva(folder, prefix, machdep)
    assert r.alarms == 0, r.log[-3000:]
    assert r.reached[0] > 0.8 * r.reached[1]  # the analysis went through the step
    # the self-test on the machine model each word is meant for (python -m ctrlgen.sil.checks.eva runs both)
    if machdep != ("x86_32" if word == 32 else "x86_16"):
        return
    src = (folder / f"{prefix}.c").read_text()
    for kind in MUTATIONS:
        if machdep in expected_machdeps(word, kind):
            assert run_eva(folder, prefix, machdep, broken(src, prefix, kind)).alarms > 0, kind


def test_alarm_lines_are_the_run_time_errors_where_they_are():
    from ctrlgen.sil.checks.eva import alarm_lines

    log = (
        "[eva:alarm] /tmp/x/pi32.c:66: Warning: \n  invalid LHS operand for left shift. assert 0 ≤ acc;\n"
        "[eva:alarm] /tmp/x/ctrlgen_fixed.h:367: Warning: \n  function ctrlgen_res_saturated_i32_0: precondition t ≡ 2147483647 ∨\n"
        "[eva:alarm] /tmp/x/ctrlgen_fixed.h:180: Warning: assertion got status unknown.\n"
        "[eva:alarm] /tmp/x/pi32.c:35: Warning: \n  function pi32_step: postcondition 'u' got status unknown.\n"
        "[eva:alarm] /tmp/x/ctrlgen_fixed.h:57: Warning: signed overflow. assert x + y ≤ 2147483647;\n"
    )
    assert alarm_lines(log) == [
        {"file": "pi32.c", "line": 66, "text": "invalid LHS operand for left shift. assert 0 ≤ acc;"},
        {"file": "ctrlgen_fixed.h", "line": 57, "text": "signed overflow. assert x + y ≤ 2147483647;"},
    ]


@needs
@pytest.mark.slow
def test_a_broken_copys_alarm_is_on_its_line():
    folder = Path(__file__).resolve().parent.parent / "generated" / "int32"
    src = (folder / "pi32.c").read_text()
    bad = broken(src, "pi32", "shift")
    r = run_eva(folder, "pi32", "x86_32", bad)
    assert r.alarms == len(r.alarm_lines) >= 1
    for at in r.alarm_lines:
        assert at["file"] == "pi32.c" and ">>" in bad.splitlines()[at["line"] - 1], at  # the raw shift of the copy
    assert run_eva(folder, "pi32", "x86_32").alarm_lines == []
