"""MISRA C:2012 (cppcheck's MISRA addon) on the generated C: no mandatory rule violated, every
finding justified (the one required deviation confined to the shift helpers); and a broken copy
is caught. Skipped, naming cppcheck, where it is not installed."""

from __future__ import annotations

import shutil

import pytest

from ctrlgen.sil.checks import misra as M


def need_cppcheck() -> None:
    if M.cppcheck() is None:
        pytest.skip("cppcheck (with its MISRA addon) is not installed")


def test_rule_categories():
    assert M.category("10.1") == "required" and M.category("12.1") == "advisory" and M.category("9.1") == "mandatory"
    assert [r for r in M.DEVIATIONS if M.category(r) != "advisory"] == ["10.1"]  # the one required deviation
    assert M.DEVIATIONS["10.1"].files == {"ctrlgen_fixed.h"} and M.DEVIATIONS["10.1"].line


@pytest.mark.slow
def test_generated_code_has_only_justified_findings():
    need_cppcheck()
    found = M.findings()
    assert found and M.problems(found) == []
    assert {f.rule for f in found} <= set(M.DEVIATIONS)
    # the required deviation is confined to the two shift helpers, once per word length and helper
    assert sorted((f.word_dir, f.text) for f in found if f.rule == "10.1") == sorted(
        (d, f"return (x >= 0) ? (int{w}_t)(x >> s) : (int{w}_t)~(~x >> s);") for d in M.WORD_DIRS for w in (64, 32)
    )
    # the interface functions of every controller are found (the check looked at all of them)
    assert {f.file for f in found if f.rule == "8.7"} == {
        f"{n}{w}.c" for n in ("pi", "pid", "zoh_lqg", "pfoh_lqg") for w in (32, 16)
    }
    table = M.format_table(found)
    assert all(f"{r} " in table and M.DEVIATIONS[r].why in table for r in {f.rule for f in found})
    # the rows the report reads carry each finding's line, for the listing to mark it
    rows = {r["controller"]: r for r in M.per_controller(M.GENERATED, found)}
    for f in (f for f in found if f.file.startswith("pi32")):
        rule = next(x for x in rows["pi32"]["findings"] if x["rule"] == f.rule)
        assert {"file": f.file, "line": f.line} in rule["lines"]
        assert len(rule["lines"]) == rule["count"]


@pytest.mark.slow
def test_a_signed_shift_elsewhere_is_a_required_finding(tmp_path, capsys):
    """pi32 with a shift of a signed value in its clamp helper: 10.1 outside the deviation."""
    need_cppcheck()
    (tmp_path / "int32").mkdir()
    for f in ("pi32.c", "pi32.h", "ctrlgen_fixed.h"):
        shutil.copy(M.GENERATED / "int32" / f, tmp_path / "int32" / f)
    h = tmp_path / "int32" / "ctrlgen_fixed.h"
    text = h.read_text()
    old = "    int32_t r = x;\n"
    assert text.count(old) == 1
    h.write_text(text.replace(old, "    int32_t r = x >> 0u;\n"))
    assert M.main([str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "problem: int32/ctrlgen_fixed.h" in out and "rule 10.1 (required, no justification)" in out
    assert M.main([str(tmp_path / "nothing")]) == 2
