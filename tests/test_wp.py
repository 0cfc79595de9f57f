"""Frama-C WP on the generated C (python -m ctrlgen.sil.checks.wp): the contracts of ctrlgen_fixed.h and
of every controller proven with z3 and cvc4 (replayed from the committed proof cache), except
exactly the goals proofs/wp-unproven.json lists, broken copies not proven, and every axiom of
ctrlgen_acsl.h checked by z3 at each width."""

import json
import re
import shutil
from pathlib import Path

import pytest

from ctrlgen.codegen.acsl import FACTS, Fact
from ctrlgen.sil.checks import wp
from ctrlgen.sil.checks.wp_axioms import cases, check, smt_query

ROOT = Path(__file__).resolve().parent.parent
GENERATED = ROOT / "generated"
CASES = wp.controllers(GENERATED)
missing = wp.missing_tools()
needs_wp = pytest.mark.skipif(bool(missing), reason=f"{', '.join(missing)} not installed (make target-setup installs them)")
needs_z3 = pytest.mark.skipif(shutil.which("z3") is None, reason="z3 not installed (make target-setup installs it)")
SMALL = [c for c in CASES if c[1] in ("pi32", "pi16")]


def test_every_function_has_a_contract():
    for folder, prefix, _ in CASES:
        names = wp.functions(folder, prefix)
        assert names[:5] == [f"{prefix}_{f}" for f in ("step", "reset", "init", "init_at", "track")], prefix
        assert (f"{prefix}_ramp" in names) == prefix.startswith("pfoh"), prefix
    header = (GENERATED / "int32" / "ctrlgen_fixed.h").read_text()
    assert set(wp.helper_contracts(header)) >= set(wp.PER_SHIFT)


def test_contract_holds_the_plans_integers():
    src = (GENERATED / "int32" / "pi32.c").read_text()
    contract = src[src.rindex("/*@", 0, src.index("void pi32_step(")) :]
    for c in re.findall(r"INT32_C\((\d+)\)", src[src.index("void pi32_step(") :]):
        assert c in contract or c == "1", c


def test_wrappers_instantiate_the_helper_contracts():
    header = (GENERATED / "int32" / "ctrlgen_fixed.h").read_text()
    calls = wp.constant_calls([p.read_text() for p in (GENERATED / "int32").glob("*.c")])
    assert (30,) in calls["ctrlgen_shift_sat_i32"] and (30, 30) in calls["ctrlgen_pow2_half_i64"]
    text, names = wp.wrappers(header, {"ctrlgen_shift_sat_i32": {(30,)}})
    assert names == ["ctrlgen_shift_sat_i32_30"] and "sat32(fdiv(x, 30))" in text and "ctrlgen_shift_sat_i32(x, 30u)" in text


@pytest.mark.parametrize("folder, prefix, word", CASES, ids=[c[1] for c in CASES])
def test_broken_copies_differ_where_intended(folder, prefix, word):
    src = (folder / f"{prefix}.c").read_text()
    at = src.index(f"void {prefix}_step(")
    contract = src[src.rindex("/*@", 0, at) : at]
    for kind in wp.kinds(src, prefix):
        text, var = wp.broken(src, prefix, kind)
        assert text != src and text[:at] == src[:at], kind
        assert wp.failing_property(contract, var)
    assert ("residue" in wp.kinds(src, prefix)) == bool(re.search(r"st->\w+_res\b", src))


def test_goal_lines_are_counted_per_function():
    log = "[wp] [Qed] Goal typed_pi32_init_at_ensures_I : Valid\n[wp] [Qed] Goal typed_pi32_init_ensures : Valid\n[wp] [Failed] Goal typed_pi32_init_at_assigns : Unknown\n"
    goals, unproved = wp.count_goals(log, ["pi32_init", "pi32_init_at"])
    assert goals == {"pi32_init": [1, 1], "pi32_init_at": [1, 2]} and unproved == ["pi32_init_at_assigns"]


def test_a_failed_goal_is_counted():
    log = "[wp] [Qed] Goal typed_ref_pi32_step_ensures_u : Valid (2ms)\n[wp] [Failed] Goal typed_ref_pi32_step_ensures_I\n  Z3 4.8.12: Timeout (10s)\n"
    goals, unproved = wp.count_goals(log, ["pi32_step"])
    assert goals == {"pi32_step": [1, 2]} and unproved == ["pi32_step_ensures_I"]


def test_the_controllers_read_the_words_opaque():
    text = wp.opaque_words((GENERATED / "int32" / "ctrlgen_acsl.h").read_text())
    for name in wp.OPAQUE:
        assert f"logic integer {name}(" in text and not re.search(rf"logic integer {name}\([^)]*\) =", text), name
    assert "logic integer clamp(integer x, integer lo, integer hi) =" in text


def test_every_limit_copy_has_its_lemma():
    for folder, prefix, _ in CASES:
        src = (folder / f"{prefix}.c").read_text()
        shifts = {int(s) for s in re.findall(r"\(\w+ == \w+ \? \w+ : sat\d+\(fdiv\(.*?, (\d+)\)\)\)", src)}
        assert {int(n.rsplit("_", 1)[1]) for n in wp.lemmas(src)} == shifts, prefix


# the 64-bit queries take z3 seconds each: the release suite's
AXIOMS = [pytest.param(f, w, id=f"{f.name}-{w}", marks=[pytest.mark.slow] if w == 64 else []) for f, w in cases()]


@needs_z3
@pytest.mark.parametrize("fact, width", AXIOMS)
def test_axiom_holds_at_its_width(fact, width):
    assert check(fact, width) == "unsat", smt_query(fact, width)


def constant_fact_cases() -> list[tuple[Fact, int]]:
    """The constant instances of the facts the helpers' wrappers of the tree state."""
    facts: dict[str, Fact] = {}
    for folder in sorted({c[0] for c in CASES}):
        texts = [p.read_text() for p in sorted(folder.glob("*.[ch]")) if p.name != "ctrlgen_fixed.h"]
        for f in wp.wrapper_facts(wp.constant_calls(texts)):
            facts.setdefault(f.name, f)
    return [(f, w) for f in facts.values() for w in f.widths]


@needs_z3
@pytest.mark.parametrize("fact, width", constant_fact_cases(), ids=[f"{f.name}-{w}" for f, w in constant_fact_cases()])
def test_constant_fact_holds_at_its_width(fact, width):
    assert check(fact, width) == "unsat", smt_query(fact, width)


def test_wrappers_state_their_constant_facts():
    header = (GENERATED / "int32" / "ctrlgen_fixed.h").read_text()
    text, _ = wp.wrappers(header, {"ctrlgen_pow2_half_i64": {(30, 30)}, "ctrlgen_res_half_i32": {(30,)}})
    assert "axiom lsl_30: \\forall integer x; (x << 30) == x * 1073741824;" in text
    assert "axiom land_low_30:" in text and "axiom lor_low_30_29:" in text


@needs_z3
def test_a_false_fact_is_refuted():
    wrong = Fact("lsr_wrong", ("x", "n"), "0 <= n ==> (x >> n) == x / (1 << n)", (16,))  # false for negative x
    assert check(wrong, 16) == "sat"
    assert len({f.name for f in FACTS}) == len(FACTS)


# The goals WP leaves unproven (docs/proofs.md, "What is not proven"), per controller: each timed out
# with z3 and cvc4 at 120 s, or was not attempted to its end. A controller with goals never
# attempted is read from the cache only (offline): a replay would run both provers to their
# timeout on each of them.
UNPROVEN = json.loads((ROOT / "proofs" / "wp-unproven.json").read_text())
OFFLINE = {p for p, u in UNPROVEN.items() if u["not_attempted"]}
# replays that take more than 20 s even from the cache (WP's own simplifier on the larger steps:
# pfoh_lqg16 about 450 s, pfoh_lqg32 100 s, zoh_lqg16 90 s on 2 cores): make proofs, not make test
SLOW_REPLAY = {"int32", "int16", "pfoh_lqg32", "zoh_lqg16", "pfoh_lqg16"}


def _cases(cases, name):
    heavy = [pytest.mark.slow, pytest.mark.proof]
    return [pytest.param(*c, id=name(c), marks=heavy if name(c) in SLOW_REPLAY else []) for c in cases]


@needs_wp
@pytest.mark.parametrize("folder", _cases([(f,) for f in sorted({c[0] for c in CASES})], lambda c: c[0].name))
def test_helpers_proven(folder):
    r = wp.prove_helpers(folder, cache="replay")
    assert r.total > 0 and not r.unproved, r.unproved


@needs_wp
@pytest.mark.parametrize("folder, prefix, word", _cases(CASES, lambda c: c[1]))
def test_controller_proven(folder, prefix, word):
    r = wp.prove_controller(folder, prefix, cache="offline" if prefix in OFFLINE else "replay")
    known = UNPROVEN.get(prefix, {"timed_out": [], "not_attempted": []})
    assert r.total > 0 and sorted(r.unproved) == sorted(known["timed_out"] + known["not_attempted"]), r.unproved


@needs_wp
@pytest.mark.parametrize("folder, prefix, word", SMALL, ids=[c[1] for c in SMALL])
def test_every_broken_copy_fails(folder, prefix, word):
    src = (folder / f"{prefix}.c").read_text()
    for kind in wp.kinds(src, prefix):
        assert wp.prove_broken(folder, prefix, kind, cache="replay").unproved, kind


def test_each_core_variant_sets_one_switch():
    assert wp.VARIANTS["ci"] == wp.DEFINES and "=1" not in wp.DEFINES
    for name, defines in wp.VARIANTS.items():
        if name != "ci":
            assert defines.count("=1") == 1 and f"CTRLGEN_{name.upper()}=1" in defines, name
