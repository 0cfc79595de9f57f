"""The suite's memo (tests/suite_memo.py): equal arguments reuse a result, as a copy; a patched
planner, an argument that does not pickle, or a bypass runs the function."""

from __future__ import annotations

import os
import pickle

import numpy as np
import pytest
import suite_memo

import ctrlgen.fixed.plan as planmod

MEMO_ON = os.environ.get("CTRLGEN_TEST_MEMO", "1") != "0"


def _counting():
    calls = []

    def stage(x, scale=1.0):
        calls.append(x)
        return {"x": np.asarray(x, dtype=float) * scale, "n": len(calls)}

    return suite_memo.Memo(stage), calls


def test_equal_arguments_reuse_a_copy_of_the_result():
    memo, calls = _counting()
    first = memo([1.0, 2.0], scale=2.0)
    first["x"][0] = -99.0  # the caller's copy: the memo keeps what the stage returned
    again = memo([1.0, 2.0], scale=2.0)
    assert calls == [[1.0, 2.0]] and again["n"] == 1
    assert again["x"].tolist() == [2.0, 4.0]
    assert memo([1.0, 2.0], scale=3.0)["n"] == 2  # another argument: made
    assert memo([1.0, 2.0 + 1e-15], scale=2.0)["n"] == 3  # equal only to the last bit counts
    assert (memo.misses, memo.hits, memo.bypassed) == (3, 1, 0)


def test_a_patched_planner_runs_the_stage(monkeypatch):
    memo, calls = _counting()
    memo([1.0])
    monkeypatch.setattr(planmod, "FINE_SHARE", float("inf"))
    memo([1.0])
    monkeypatch.undo()
    memo([1.0])
    assert len(calls) == 2 and (memo.misses, memo.hits, memo.bypassed) == (1, 1, 1)


def test_a_global_changed_without_monkeypatch_runs_the_stage():
    memo, calls = _counting()
    memo([1.0])
    saved = planmod.FINE_SHARE
    planmod.FINE_SHARE = saved * 2
    try:
        memo([1.0])
    finally:
        planmod.FINE_SHARE = saved
    memo([1.0])
    assert len(calls) == 2 and memo.bypassed == 1


def test_unpicklable_arguments_and_a_bypass_run_the_stage():
    memo, calls = _counting()
    memo([1.0], scale=2.0)
    with suite_memo.bypass():
        memo([1.0], scale=2.0)
    memo([1.0], scale=2.0)
    with pytest.raises(TypeError):  # a lambda does not pickle: the stage itself sees it
        memo([1.0], scale=lambda: 2.0)
    assert len(calls) == 3 and (memo.misses, memo.hits, memo.bypassed) == (1, 1, 2)


@pytest.mark.skipif(not MEMO_ON, reason="CTRLGEN_TEST_MEMO=0")
def test_every_holder_of_the_planner_holds_the_memo():
    import ctrlgen.fixed.plans
    import ctrlgen.pipeline
    from ctrlgen.fixed.plan import make_plan

    memo = suite_memo.MEMOS["make_plan"]
    assert make_plan is memo and planmod.make_plan is memo
    assert ctrlgen.fixed.plans.make_plan is memo and ctrlgen.pipeline.make_plan is memo
    assert ctrlgen.pipeline.generate_files is suite_memo.MEMOS["generate_files"]


def test_a_patch_of_the_sil_stage_keeps_the_memo(monkeypatch):
    import ctrlgen.sil.commands

    memo, calls = _counting()
    memo([1.0])
    monkeypatch.setattr(ctrlgen.sil.commands, "load_config", None)  # the generator never reads it
    memo([1.0])
    monkeypatch.setattr("os.replace", None)  # anything else might be read
    memo([1.0])
    assert len(calls) == 2 and (memo.misses, memo.hits, memo.bypassed) == (1, 1, 1)


def test_a_build_is_keyed_by_the_bytes_it_compiles(tmp_path, plans32_16):
    plan = plans32_16[("pi", 32)]
    (tmp_path / "pi32.c").write_text("int x;\n")
    first = suite_memo._build_key(plan, source_dir=tmp_path)
    assert first == suite_memo._build_key(plan, source_dir=tmp_path)
    (tmp_path / "pi32.c").write_text("int y;\n")
    assert pickle.dumps(suite_memo._build_key(plan, source_dir=tmp_path)) != pickle.dumps(first)
    assert suite_memo._build_key(plan)[1] is None and suite_memo._build_key(plan, sanitize=True)[2] is True
    with pytest.raises(TypeError):  # a kept build folder is the caller's own
        suite_memo._build_key(plan, keep=True)


def test_a_call_is_keyed_by_the_arguments_the_function_sees():
    memo, calls = _counting()
    memo([1.0], 2.0)
    memo([1.0], scale=2.0)
    memo(x=[1.0], scale=2.0)
    memo([1.0])
    memo([1.0], 1.0)  # the default, given
    assert len(calls) == 2 and (memo.misses, memo.hits) == (2, 3)
