"""Frama-C WP on the generated C: every helper of ctrlgen_fixed.h and every function of each
controller against its ACSL contract (:mod:`ctrlgen.codegen.acsl`), with z3 and cvc4.

What each run proves, under the axioms of ctrlgen_acsl.h (checked per width by
tests/test_wp.py):

* the helpers whose proof holds for any shift count, with the shift symbolic;
* the helpers that resist a symbolic shift (masks, xor and products by 2^k over the low s
  bits), for each constant shift the controllers of the tree call them with: a small wrapper
  per constant, with the helper's own contract instantiated, and the helper inlined into it;
* each controller's ``_step`` (and ``_reset``, ``_init``, ``_init_at``, ``_track``, the PFOH's
  ``_ramp``) against the helper contracts.

Runtime errors (overflow, shifts out of range) are Eva's (:mod:`ctrlgen.sil.checks.eva`): WP assumes
none, so these proofs are of the functional contracts. The build is the one CI compiles:
gcc's x86_64 model, CTRLGEN_ROUND_HALVES=0, CTRLGEN_MUL_HALVES=0, CTRLGEN_SAT_MINMAX=0.

Results are cached in ``proofs/wp-cache`` (WP's ``-wp-cache``): a replay re-proves only the
goals that changed (a goal that timed out is cached as such, and a replay at the same timeout
takes the timeout from the cache); ``offline`` runs no prover at all. The broken copies of the self-test (one coefficient one LSB off, a residue
dropped, a shift changed, a clamp limit swapped) must each leave a goal unproven.

``python -m ctrlgen.sil.checks.wp [DIR] [--json FILE]`` proves DIR (default generated/).
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from ctrlgen.codegen.acsl import ACSL_HEADER, Fact, constant_facts
from ctrlgen.sil.checks.results import analysis_parser, write_results

TOOLS = ("frama-c", "why3", "z3", "cvc4")
PROVERS = "z3,cvc4"
TIMEOUT = 120  # seconds per goal and prover (the PFOH's largest goals take CVC4 50 s)
HELPER_TIMEOUT = 60  # the helpers' goals take a prover at most 25 s each
PAR = 2  # z3 and cvc4 on each goal at once: the first proof stops the other
BROKEN_TIMEOUT = 10  # for the broken copies, whose goal must fail: each prover runs to it
CACHE = Path(__file__).resolve().parents[2] / "proofs" / "wp-cache"
DEFINES = "-DCTRLGEN_ROUND_HALVES=0,-DCTRLGEN_MUL_HALVES=0,-DCTRLGEN_SAT_MINMAX=0"
# the core variants of ctrlgen_fixed.h, each proven in its own run (--variant); "ci" is the build CI compiles
VARIANTS = {
    "ci": DEFINES,
    "mul_halves": "-DCTRLGEN_ROUND_HALVES=0,-DCTRLGEN_MUL_HALVES=1,-DCTRLGEN_SAT_MINMAX=0",
    "round_halves": "-DCTRLGEN_ROUND_HALVES=1,-DCTRLGEN_MUL_HALVES=0,-DCTRLGEN_SAT_MINMAX=0",
    "sat_minmax": "-DCTRLGEN_ROUND_HALVES=0,-DCTRLGEN_MUL_HALVES=0,-DCTRLGEN_SAT_MINMAX=1",
}
SYMBOLIC = (
    "ctrlgen_asr_i64", "ctrlgen_asr_i32", "ctrlgen_round_i32", "ctrlgen_fits_i32", "ctrlgen_sat_i32",
    "ctrlgen_sat_i16", "ctrlgen_in_range_i32", "ctrlgen_clamp_i32", "ctrlgen_clamp_i16",
)  # fmt: skip
# helper -> its parameters that every call site gives as constants (proven per constant)
PER_SHIFT = {
    "ctrlgen_shift_sat_i32": ("s",),
    "ctrlgen_pow2_half_i64": ("k", "s"),
    "ctrlgen_res_i32": ("s",),
    "ctrlgen_res_half_i32": ("s",),
    "ctrlgen_res_i16": ("s",),
}
INLINED = (*PER_SHIFT, "ctrlgen_res_saturated_i32")  # what the wrappers inline (the last via the residues)
# pointer arguments that are only dereferenced are references (st, in, out): the contracts
# require them valid and separated, which is what the model assumes; without it every read of
# an input after a store to the state needs a separation proof, which the solvers time out on
MODEL = "Typed+ref"
FUNCTIONS = ("step", "reset", "init", "init_at", "track", "ramp")
MUTATIONS = ("coefficient", "residue", "shift", "clamp")


def missing_tools() -> list[str]:
    return [t for t in TOOLS if shutil.which(t) is None]


@dataclass
class WpRun:
    goals: dict[str, list[int]]  # function -> [proved, total]
    seconds: float
    unproved: list[str] = field(default_factory=list)
    log: str = ""

    @property
    def proved(self) -> int:
        return sum(p for p, _ in self.goals.values())

    @property
    def total(self) -> int:
        return sum(t for _, t in self.goals.values())


# a goal line: "[wp] [Z3 4.8.12] Goal typed_f_ensures : Valid (...)"; a failed goal has no status
_GOAL = re.compile(r"^\[wp\] \[([^\]]+)\] Goal typed_(?:ref_)?(\w+)(?: : (\w+))?", re.M)


def count_goals(log: str, functions: list[str]) -> tuple[dict[str, list[int]], list[str]]:
    """Per function [proved, total] from WP's goal lines (the longest function name that
    prefixes the goal's), and the goals left unproven."""
    names = sorted(functions, key=len, reverse=True)
    return _tally(log, functions, lambda goal: next((f for f in names if goal.startswith(f + "_")), None))


OPAQUE = ("fdiv", "sat32", "sat16")  # rnd stays defined: ctrlgen_round_i32 states rnd, the contracts fdiv


def opaque_words(acsl: str) -> str:
    """ctrlgen_acsl.h with the definitions of the rounding and saturation words taken out (the
    words declared, uninterpreted): what the controllers' proofs read. A goal proven about
    uninterpreted words holds for their definitions too; the steps need no more of them than
    the helpers' contracts state, and the exact copies of their limit corrections (the lemmas
    beside each step, proven with the definitions by :func:`prove_lemmas`). Without the
    definitions in the way the provers' instantiations do not run away on the larger steps."""
    decls = []
    for name in OPAQUE:
        m = re.search(rf"^\s*logic integer {name}\(([^)]*)\) = .*?;\n", acsl, re.M)
        if m is None:
            raise ValueError(f"{ACSL_HEADER}: no definition of {name}")
        acsl = acsl.replace(m.group(0), "")
        decls.append(f"logic integer {name}({m.group(1)});")
    return acsl.replace(
        "/*@ axiomatic CtrlgenBits {",
        "/*@ axiomatic CtrlgenWords {\n  " + "\n  ".join(decls) + "\n}\n  axiomatic CtrlgenBits {",
        1,
    )


def run_wp(
    folder: Path,
    sources: dict[str, str],
    functions: list[str],
    cache: str = "update",
    inline: tuple[str, ...] = (),
    props: list[str] | None = None,
    opaque: bool = False,
    timeout: int | None = None,
    defines: str = DEFINES,
) -> WpRun:
    """WP on ``sources`` (name -> text, beside the headers of ``folder``) for ``functions``
    (only the named properties ``props``, if given; with the words opaque, see
    :func:`opaque_words`)."""
    with tempfile.TemporaryDirectory(prefix="ctrlgen-wp-") as tmp:
        t = Path(tmp)
        for f in folder.glob("*.h"):
            shutil.copyfile(f, t / f.name)
        if opaque:
            (t / ACSL_HEADER).write_text(opaque_words((folder / ACSL_HEADER).read_text()))
        for name, text in sources.items():
            (t / name).write_text(text)
        cmd = [
            shutil.which("frama-c") or "frama-c",
            "-machdep",
            "gcc_x86_64",
            f"-cpp-extra-args=-I{t},-include,{t / ACSL_HEADER},{defines}",
        ]
        cmd += [str(t / n) for n in sources]
        if inline:
            cmd += ["-inline-calls", ",".join(inline)]
        cmd += [
            "-wp",
            "-wp-model",
            MODEL,
            *([f"-wp-fct={','.join(functions)}"] if functions else []),
            *([f"-wp-prop={','.join(props)}"] if props else []),
            "-wp-prover",
            PROVERS,
            "-wp-timeout",
            str(timeout or TIMEOUT),
            "-wp-par",
            str(PAR),
        ]
        if cache != "none":
            CACHE.mkdir(parents=True, exist_ok=True)
            cmd += ["-wp-cache", cache, "-wp-cache-dir", str(CACHE)]
        t0 = time.perf_counter()
        res = subprocess.run(cmd, cwd=t, capture_output=True, text=True, timeout=3600)
        seconds = time.perf_counter() - t0
    log = (res.stdout + res.stderr).replace(tmp + "/", "")
    if res.returncode != 0:
        raise RuntimeError(f"frama-c failed ({', '.join(sources)}): {_first_error(log)}")
    goals, unproved = count_goals(log, functions)
    return WpRun(goals, seconds, unproved, log)


def _first_error(log: str) -> str:
    m = re.search(r"^\[kernel\].*(?:error|Error).*$(?:\n\s+.*)?", log, re.M)
    return (m.group(0) if m else log.strip().splitlines()[-1] if log.strip() else "no output").strip()


# ---------------------------------------------------------------------------------------
# Helpers: symbolic, and per constant shift


def helper_contracts(header: str) -> dict[str, tuple[str, str, list[tuple[str, str]]]]:
    """name -> (contract text, return type, [(type, parameter)]) of every contracted helper."""
    out = {}
    pat = (
        r"/\*@((?:(?!\*/).)*)\*/\s*(?:CTRLGEN_INLINE\s+)?(\w+)\s+(ctrlgen_\w+)\(([^)]*)\)\s*\{"  # one comment, not a run of them
    )
    for m in re.finditer(pat, header, re.S):
        params = [tuple(p.strip().rsplit(" ", 1)) for p in m.group(4).split(",")]
        out[m.group(3)] = (m.group(1), m.group(2), params)
    return out


def constant_calls(texts: list[str]) -> dict[str, set[tuple[int, ...]]]:
    """The constant arguments of every call of a PER_SHIFT helper (123u literals)."""
    out: dict[str, set[tuple[int, ...]]] = {h: set() for h in PER_SHIFT}
    for text in texts:
        for h, names in PER_SHIFT.items():
            tail = r"\s*,\s*".join([r"(\d+)u"] * len(names))
            for m in re.finditer(re.escape(h) + r"\((?:[^()]|\([^()]*\))*?,\s*" + tail + r"\s*\)", text):
                out[h].add(tuple(int(x) for x in m.groups()))
    return out


def wrappers(header: str, calls: dict[str, set[tuple[int, ...]]]) -> tuple[str, list[str]]:
    """C of one wrapper per (helper, constants): the helper's contract with the constants put
    in for its parameters, and the call with them; and the wrappers' names."""
    contracts = helper_contracts(header)
    lines, names = ['#include "ctrlgen_fixed.h"', ""], []
    facts = wrapper_facts(calls)
    if facts:
        lines += [
            "/*@ axiomatic CtrlgenConstants {",
            *(f"  axiom {f.name}: \\forall integer {', '.join(f.variables)}; {f.formula};" for f in facts),
            "} */",
            "",
        ]
    for h, consts in calls.items():
        text, ret, params = contracts[h]
        for values in sorted(consts):
            fixed = dict(zip(PER_SHIFT[h], values))
            spec = text
            for p, v in fixed.items():
                spec = re.sub(rf"(?<![\w\\]){p}(?!\w)", str(v), spec)
            spec = _fold_pow2(spec)
            name = f"{h}_{'_'.join(map(str, values))}"
            free = [(ty, p) for ty, p in params if p not in fixed]
            args = ", ".join(f"{fixed[p]}u" if p in fixed else p for _, p in params)
            lines += [
                f"/*@{spec}*/",
                f"{ret} {name}({', '.join(f'{ty} {p}' for ty, p in free)})",
                "{",
                f"    return {h}({args});",
                "}",
                "",
            ]
            names.append(name)
    return "\n".join(lines), names


def wrapper_facts(calls: dict[str, set[tuple[int, ...]]]) -> list[Fact]:
    """The constant instances of the facts (:func:`ctrlgen.codegen.acsl.constant_facts`) that the
    wrappers of ``calls`` need, each once."""
    out: dict[str, Fact] = {}
    for h, consts in calls.items():
        for values in sorted(consts):
            for f in constant_facts(h, values):
                out.setdefault(f.name, f)
    return list(out.values())


def _fold_pow2(spec: str) -> str:
    """Powers of two with a constant exponent written as numbers: the solvers do not evaluate
    ``1 << 29`` in a contract."""
    spec = re.sub(r"\(1 << \((\d+) - 1\)\)", lambda m: str(1 << (int(m.group(1)) - 1)), spec)
    return re.sub(r"\(1 << (\d+)\)", lambda m: str(1 << int(m.group(1))), spec)


def prove_helpers(folder: Path, cache: str = "update", defines: str = DEFINES) -> WpRun:
    """The helpers of one word folder: symbolic ones, and per constant shift its controllers use."""
    header = (folder / "ctrlgen_fixed.h").read_text()
    texts = [p.read_text() for p in sorted(folder.glob("*.[ch]")) if p.name != "ctrlgen_fixed.h"]
    c, names = wrappers(header, constant_calls(texts))
    return run_wp(
        folder, {"ctrlgen_wp_helpers.c": c}, list(SYMBOLIC) + names, cache, INLINED, timeout=HELPER_TIMEOUT, defines=defines
    )


# ---------------------------------------------------------------------------------------
# Controllers


def functions(folder: Path, prefix: str) -> list[str]:
    """The contracted functions of a controller."""
    text = (folder / f"{prefix}.c").read_text() + (folder / f"{prefix}.h").read_text()
    return [f"{prefix}_{f}" for f in FUNCTIONS if re.search(rf"\*/\s*(?:static inline )?\w+ {prefix}_{f}\(", text)]


def lemmas(src: str) -> list[str]:
    """The names of the ACSL lemmas of a controller's source (its exact copies)."""
    return re.findall(r"/\*@\s*lemma (\w+):", src)


def prove_lemmas(folder: Path, prefix: str, cache: str = "update", source: str | None = None, defines: str = DEFINES) -> WpRun:
    """The lemmas beside a controller's step, with the words' definitions."""
    src = source if source is not None else (folder / f"{prefix}.c").read_text()
    names = lemmas(src)
    if not names:
        return WpRun({}, 0.0)
    run = run_wp(folder, {f"{prefix}.c": src}, [], cache, props=["@lemma"], defines=defines)
    goals, unproved = count_lemmas(run.log, names)
    return WpRun(goals, run.seconds, unproved, run.log)


def count_lemmas(log: str, names: list[str]) -> tuple[dict[str, list[int]], list[str]]:
    """[proved, total] per lemma from WP's goal lines (``Goal typed_ref_lemma_<name>``)."""
    return _tally(log, names, lambda goal: goal.removeprefix("lemma_"))


def _tally(log: str, keys, key_of) -> tuple[dict[str, list[int]], list[str]]:
    """[proved, total] per key of WP's goal lines (``key_of(goal)``: its key, or one not in
    ``keys`` for a goal counted elsewhere), and the goals left unproven."""
    goals = {k: [0, 0] for k in keys}
    unproved = []
    for prover, goal, status in _GOAL.findall(log):
        k = key_of(goal)
        if k not in goals:
            continue
        goals[k][1] += 1
        if status == "Valid" and prover != "Failed":
            goals[k][0] += 1
        else:
            unproved.append(goal)
    return goals, unproved


def without_lemmas(src: str) -> str:
    """The source without its lemmas (each kept as blank lines): the functions' proofs do not need
    them (a copy's contract is the C's own form), and a quantified fact without a usable trigger
    slows every goal."""
    return re.sub(r"/\*@\s*lemma .*?\*/", lambda m: "\n" * m.group(0).count("\n"), src, flags=re.S)


def prove_controller(
    folder: Path, prefix: str, cache: str = "update", source: str | None = None, defines: str = DEFINES
) -> WpRun:
    """Every contracted function of a controller (the words opaque), and its lemmas (with the
    words' definitions)."""
    src = source if source is not None else (folder / f"{prefix}.c").read_text()
    run = run_wp(folder, {f"{prefix}.c": without_lemmas(src)}, functions(folder, prefix), cache, opaque=True, defines=defines)
    lem = prove_lemmas(folder, prefix, cache, src, defines)
    return WpRun(run.goals | lem.goals, run.seconds + lem.seconds, run.unproved + lem.unproved, run.log + lem.log)


# ---------------------------------------------------------------------------------------
# Broken copies


def _step_span(src: str, prefix: str) -> tuple[int, int]:
    m = re.search(re.escape(prefix) + r"_step\([^)]*\)\s*\{", src)
    if not m:
        raise ValueError(f"no {prefix}_step definition")
    return m.end(), len(src)


def _target(code: str, s: int, e: int) -> str:
    """The variable a change at code[s:e] makes wrong: the one its line assigns, or for a term
    of a sum the first variable assigned after it."""
    line = code[code.rfind("\n", 0, s) + 1 : s]
    m = re.match(r"\s*(?:const )?(?:int\d+_t )?(\w+) = ", line)
    if m and m.group(1) != "acc":
        return m.group(1)
    m = re.compile(r"\b(?:const )?int\d+_t (\w+) =").search(code, e)
    if not m:
        raise ValueError("no assignment after the change")
    return m.group(1)


_COEF = re.compile(r"\(int(?:64|32)_t\)\(?(-?)INT(?:32|16)_C\((\d+)\)")
_RESIDUE = re.compile(r"\(int(?:64|32)_t\)st->(\w+_res)\b")
_SHIFT = re.compile(r"ctrlgen_(?:shift_sat_i32|round_i32|asr_i\d+)\((?:[^()]|\([^()]*\))*?, (\d+)u\)")
_CLAMP = re.compile(r"(ctrlgen_clamp_i\d+\(.*?, )(\S+?), (\S+?)\)(?=;)|\(\w+ < (\(?-?INT\d+_C\(\d+\)\)?)\) \? (\S+) : (\S+?);")


def broken(src: str, prefix: str, kind: str) -> tuple[str, str]:
    """A deliberately wrong copy of the controller source, and the variable it makes wrong."""
    a, b = _step_span(src, prefix)
    body = src[a:b]
    code = re.sub(r"/\*.*?\*/", lambda m: " " * len(m.group(0)), body, flags=re.S)
    if kind == "coefficient":  # the first coefficient one LSB larger
        m = _COEF.search(code)
        s, e = m.span(2)
        new = str(int(m.group(2)) + 1)
    elif kind == "residue":  # the first residue fed back dropped (read as 0)
        m = _RESIDUE.search(code)
        if m is None:
            raise LookupError("no residue")
        s, e = m.span(0)
        new = "(int64_t)0" if "int64_t" in m.group(0) else "(int32_t)0"
    elif kind == "shift":  # the first rounding shifts one bit more
        m = _SHIFT.search(code)
        s, e = m.span(1)
        new = str(int(m.group(1)) + 1)
    elif kind == "clamp":  # the limits swapped in the first clamp
        m = _CLAMP.search(code)
        if m.group(2):
            s, e, new = m.start(2), m.end(3), f"{m.group(3)}, {m.group(2)}"
        else:
            s, e, new = m.start(5), m.end(6), f"{m.group(6)} : {m.group(5)}"
    else:
        raise ValueError(kind)
    return src[:a] + body[:s] + new + body[e:], _target(code, s, e)


def failing_property(contract: str, var: str) -> str:
    """The shortest named postcondition of the step's contract that reads ``var``."""
    found = [(len(m.group(2)), m.group(1)) for m in re.finditer(r"ensures (\w+):((?:(?!ensures ).)*)", contract, re.S)
             if re.search(rf"\\let {re.escape(var)} =|== {re.escape(var)};", m.group(2))]  # fmt: skip
    if not found:
        raise LookupError(f"no postcondition reads {var}")
    return min(found)[1]


def kinds(src: str, prefix: str) -> list[str]:
    """The broken copies that apply (a controller without rounding-error feedback has no residue)."""
    a, _ = _step_span(src, prefix)
    return [k for k in MUTATIONS if k != "residue" or _RESIDUE.search(src[a:])]


def prove_broken(folder: Path, prefix: str, kind: str, cache: str = "update", defines: str = DEFINES) -> WpRun:
    """WP on a broken copy, for the postcondition it breaks and the calls' preconditions: a clamp
    whose limits are swapped breaks ctrlgen_clamp_i32's ``lo <= hi``, under which the
    postcondition holds vacuously."""
    src = (folder / f"{prefix}.c").read_text()
    text, var = broken(src, prefix, kind)
    at = src.index(f"void {prefix}_step(")
    contract = src[src.rindex("/*@", 0, at) : at]
    prop = failing_property(contract, var)
    return run_wp(
        folder,
        {f"{prefix}.c": without_lemmas(text)},
        [f"{prefix}_step"],
        cache,
        props=[prop, "@requires"],
        opaque=True,
        timeout=BROKEN_TIMEOUT,
        defines=defines,
    )


# ---------------------------------------------------------------------------------------
# The command


def controllers(gen: Path) -> list[tuple[Path, str, int]]:
    """(folder, prefix, word) of every controller in a generated tree."""
    from ctrlgen.sil.checks.eva import controllers as listed

    return listed(gen)


def prove_tree(gen: Path, cache: str = "update", broken_copies: bool = True, echo=print, defines: str = DEFINES) -> list[dict]:
    """One row per word folder's helpers and per controller (what --json writes)."""
    rows = []
    for word, sub in ((32, "int32"), (16, "int16")):
        if (gen / sub / "ctrlgen_fixed.h").is_file():
            rows.append(_row(f"ctrlgen_fixed.h ({sub})", word, prove_helpers(gen / sub, cache, defines), {}, echo))
    for folder, prefix, word in controllers(gen):
        r = prove_controller(folder, prefix, cache, defines=defines)
        caught = {}
        if broken_copies:
            src = (folder / f"{prefix}.c").read_text()
            caught = {k: len(prove_broken(folder, prefix, k, cache, defines).unproved) for k in kinds(src, prefix)}
        rows.append(_row(prefix, word, r, caught, echo))
    return rows


def _row(name: str, word: int, r: WpRun, caught: dict[str, int], echo) -> dict:
    for i, (fn, (p, t)) in enumerate(r.goals.items()):
        echo(f"{name if i == 0 else '':<24} {fn:<36} {p:>4}/{t:<4}" + (f" {r.seconds:7.1f} s" if i == 0 else ""))
    if caught:
        echo(f"{'':<24} broken copies: " + ", ".join(f"{k} {'caught' if n > 0 else 'MISSED'} ({n})" for k, n in caught.items()))
    for g in r.unproved:
        echo(f"{'':<24} not proven: {g}")
    return {"controller": name, "word": word, "functions": r.goals, "proved": r.proved, "goals": r.total,
            "seconds": round(r.seconds, 1), "unproved": r.unproved, "broken_copies": caught,
            "provers": provers(r.log)}  # fmt: skip


def provers(log: str) -> dict[str, int]:
    """How many goals each prover proved (Qed is WP's own simplifier), from WP's goal lines."""
    out: dict[str, int] = {}
    for prover, _, status in _GOAL.findall(log):
        if status == "Valid" and prover != "Failed":
            out[prover.split()[0]] = out.get(prover.split()[0], 0) + 1
    return out


def main(argv: list[str] | None = None) -> int:
    from ctrlgen.sil.checks.eva import frama_c_version

    ap = analysis_parser("wp", "Frama-C WP: every helper and every controller function against its ACSL contract", "--wp-json")
    ap.add_argument(
        "--cache",
        choices=("update", "replay", "offline", "none"),
        default="update",
        help=f"WP's proof cache in {CACHE} (default update; replay: prove what is not in it, store nothing; "
        "offline: run no prover, a goal not in it is unproven)",
    )
    ap.add_argument("--no-broken", action="store_true", help="skip the self-test on broken copies")
    ap.add_argument(
        "--variant",
        choices=tuple(VARIANTS),
        default="ci",
        help="the build of ctrlgen_fixed.h to prove (default ci: the one CI compiles)",
    )
    args = ap.parse_args(argv)
    missing = missing_tools()
    if missing:
        print(f"ctrlgen.sil.checks.wp: {', '.join(missing)} not installed (make target-setup installs them)", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    rows = prove_tree(args.dir, args.cache, not args.no_broken, defines=VARIANTS[args.variant])
    ok = all(r["proved"] == r["goals"] > 0 and all(n > 0 for n in r["broken_copies"].values()) for r in rows)
    print(
        f"{sum(r['proved'] for r in rows)}/{sum(r['goals'] for r in rows)} goals proved in {time.perf_counter() - t0:.0f} s"
        + ("" if ok else "; FAILED")
    )
    if args.json is not None:
        write_results(args.json, "frama-c wp", frama_c_version(), args.dir, ok, rows)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
