"""Frama-C Eva on the generated step functions: every input and every state arbitrary (any value
of its type), under the 32-bit (x86_32) and the 16-bit-int (x86_16) machine models.

Alarms checked beyond Eva's defaults: signed downcasts (a value converted to a narrower signed
type it does not fit, implementation-defined in C99) and right shifts of negative values
(implementation-defined too): the generated C claims neither happens.

Everything is derived from the files: the harness from the structs of the header, the broken
copies of the self-test from the source text (no line numbers):

* ``shift``: the first ctrlgen_asr_* or ctrlgen_round_* call replaced by a plain ``>>``;
* ``product``: the products formed in the word type instead of the accumulator's (for the
  16-bit code that is a bug only where int has 16 bits, so it is checked under x86_16);
* ``saturation``: every ctrlgen_sat_* replaced by a plain cast to the word;
* ``coefficient``: the largest coefficient of the assignment with the largest sum of
  coefficients made 8 times larger (in the accumulator type, so it still compiles).

``python -m ctrlgen.sil.checks.eva [DIR]`` analyses DIR (default generated/) and runs the self-test.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ctrlgen.codegen.acsl import ACSL_HEADER
from ctrlgen.codegen.render import cint
from ctrlgen.codegen.trace import INT_CONST, int_value
from ctrlgen.sil.checks.results import analysis_parser, write_results

MACHDEPS = ("x86_32", "x86_16")
# the int16 code's rounding in the form each core gets (ctrlgen_round_i32): the half-LSB
# constant under x86_32, the ARMv6-M form without it under x86_16, so that both are analysed
MACHDEP_DEFINES = {"x86_32": "-DCTRLGEN_ROUND_HALVES=0", "x86_16": "-DCTRLGEN_ROUND_HALVES=1"}
OPTIONS = ["-eva", "-warn-signed-downcast", "-warn-right-shift-negative", "-eva-no-show-progress"]
MUTATIONS = ("shift", "product", "saturation", "coefficient")


def frama_c() -> str | None:
    return shutil.which("frama-c")


@dataclass
class EvaResult:
    alarms: int
    reached: tuple[int, int]  # statements reached, out of those of the functions analysed
    log: str

    @property
    def alarm_lines(self) -> list[dict]:
        return alarm_lines(self.log)


_ALARM = re.compile(r"^\[eva:alarm\] (?:[^\n]*/)?([\w.]+):(\d+): Warning: ?\n?\s*([^\n]*)", re.M)
MAX_ALARM_LINES = 100


def alarm_lines(log: str) -> list[dict]:
    """Each run-time-error alarm of an Eva log where it is: file (its name), line, and what Eva
    says (at most MAX_ALARM_LINES, in the log's order). The statuses of the ACSL contracts' own
    properties (a function's pre- or postcondition, an assertion: WP's to prove) are not alarms and
    are left out."""
    found = [(f, int(n), t.strip()) for f, n, t in _ALARM.findall(log)]
    rte = [(f, n, t) for f, n, t in found if not t.startswith(("function ", "assertion")) and "got status" not in t]
    return [{"file": f, "line": n, "text": t[:300]} for f, n, t in rte][:MAX_ALARM_LINES]


def struct_fields(header: str, prefix: str) -> dict[str, list[tuple[str, str]]]:
    """{"in": [(type, name)], "out": ..., "state": ...} from the header's typedefs."""
    out = {}
    for body, kind in re.findall(r"typedef struct \{(.*?)\}\s*" + re.escape(prefix) + r"_(in|out|state);", header, re.S):
        out[kind] = re.findall(r"\b(u?int(?:8|16|32|64)_t)\s+(\w+)\s*;", body)
    return out


def harness(prefix: str, header: str) -> str:
    """main(): arbitrary inputs and state, one step (and the PFOH's ramp at an arbitrary slot),
    then the bumpless start from arbitrary words."""
    f = struct_fields(header, prefix)
    types = sorted({t for k in ("in", "state") for t, _ in f[k]})
    lines = [f'#include "{prefix}.h"']
    lines += [f"volatile {t} ctrlgen_eva_any_{t};" for t in types]
    ramp = re.search(r"\b(\w+)\s+" + re.escape(prefix) + r"_ramp\(\s*const\s+\w+\s*\*\s*\w+\s*,\s*(\w+)\s+\w+\s*\)", header)
    if ramp:
        lines.append(f"volatile {ramp.group(2)} ctrlgen_eva_any_slot;")
    lines += ["int main(void)", "{", f"    {prefix}_state st;", f"    {prefix}_in in;", f"    {prefix}_out out;"]
    lines += [f"    st.{n} = ctrlgen_eva_any_{t};" for t, n in f["state"]]
    lines += [f"    in.{n} = ctrlgen_eva_any_{t};" for t, n in f["in"]]
    lines.append(f"    {prefix}_step(&st, &in, &out);")
    if ramp:
        lines.append(f"    (void){prefix}_ramp(&out, ctrlgen_eva_any_slot);")
    if re.search(r"\b" + re.escape(prefix) + r"_init_at\(", header):  # bumpless start from any words
        args = [f"ctrlgen_eva_any_{t}" for t, _ in f["in"]] + [f"ctrlgen_eva_any_{f['in'][0][0]}"]
        lines.append(f"    {prefix}_init_at(&st, {', '.join(args)});")
    lines += ["    return 0;", "}", ""]
    return "\n".join(lines)


def run_eva(folder: Path, prefix: str, machdep: str, source: str | None = None) -> EvaResult:
    """Eva on <prefix>.c (or ``source`` in its place) with the harness, in a scratch folder."""
    with tempfile.TemporaryDirectory(prefix="ctrlgen-eva-") as tmp:
        t = Path(tmp)
        for f in folder.glob("*.h"):
            shutil.copyfile(f, t / f.name)
        (t / f"{prefix}.c").write_text(source if source is not None else (folder / f"{prefix}.c").read_text())
        (t / "eva_main.c").write_text(harness(prefix, (folder / f"{prefix}.h").read_text()))
        # absolute paths: frama-c resolves relative ones against $PWD, not the working directory
        # the ACSL contracts' logic functions (ctrlgen_acsl.h) are not C: included for the parser
        acsl = f",-include,{t / ACSL_HEADER}" if (t / ACSL_HEADER).is_file() else ""
        cpp = f"-cpp-extra-args=-I{t},{MACHDEP_DEFINES[machdep]}{acsl}"
        cmd = [frama_c() or "frama-c", "-machdep", machdep, cpp, str(t / "eva_main.c"), str(t / f"{prefix}.c"), *OPTIONS]
        res = subprocess.run(cmd, cwd=t, capture_output=True, text=True, timeout=600)
    log = res.stdout + res.stderr
    if res.returncode != 0:
        raise RuntimeError(f"frama-c failed on {prefix} ({machdep}):\n{log[-2000:]}")
    m = re.search(r"(\d+) alarms? generated by the analysis", log)
    alarms = int(m.group(1)) if m else (0 if "No alarms" in log or "0 alarms" in log else -1)
    cov = re.search(r"(\d+) statements reached \(out of (\d+)\)", log)
    return EvaResult(alarms, (int(cov.group(1)), int(cov.group(2))) if cov else (0, 0), log)


# ---------------------------------------------------------------------------------------
# Broken copies


def _call_span(src: str, start: int) -> tuple[int, list[str]]:
    """End index (after ')') and the top-level arguments of the call whose '(' is at start."""
    depth, args, cur = 0, [], start + 1
    for i in range(start, len(src)):
        ch = src[i]
        if ch == "(":
            depth += 1
        elif ch == ")":
            depth -= 1
            if depth == 0:
                args.append(src[cur:i])
                return i + 1, [a.strip() for a in args]
        elif ch == "," and depth == 1:
            args.append(src[cur:i])
            cur = i + 1
    raise ValueError("unbalanced call")


def _replace_call(src: str, name_re: str, make, count: int | None = None) -> str:
    out, pos, n = [], 0, 0
    for m in re.finditer(name_re + r"\(", src):
        if m.start() < pos:
            continue
        end, args = _call_span(src, m.end() - 1)
        out += [src[pos : m.start()], make(m, args)]
        pos, n = end, n + 1
        if count is not None and n == count:
            break
    if n == 0:
        raise ValueError(f"no call matching {name_re!r}")
    return "".join(out) + src[pos:]


def _step_body(src: str, prefix: str) -> tuple[int, int]:
    m = re.search(re.escape(prefix) + r"_step\([^)]*\)\s*\{", src)
    if not m:
        raise ValueError(f"no {prefix}_step definition")
    return m.end(), len(src)


def broken(src: str, prefix: str, kind: str) -> str:
    """A deliberately broken copy of the controller source."""
    a, b = _step_body(src, prefix)
    body = src[a:b]
    if kind == "shift":  # the first floor shift (alone, in a rounding, or in a 64-bit accumulator's rounding) as a raw >>
        body = _replace_call(
            body, r"ctrlgen_(asr_i\d+|round_i\d+|shift_sat_i32)", lambda m, x: _raw_shift(m.group(1), x), count=1
        )
    elif kind == "saturation":  # every saturation (alone, or of a 64-bit accumulator's rounding) as a cast
        body = _replace_call(
            body,
            r"ctrlgen_(sat_i(\d+)|shift_sat_i32)",
            lambda m, x: f"(int{m.group(2)}_t)({x[0]})" if m.group(2) else f"(int32_t)ctrlgen_asr_i64({x[0]}, {x[1]})",
        )
    elif kind == "product":
        # (int64_t)INT32_C(c) * v  ->  (int32_t)INT32_C(c) * v, (-INT32_C(c)) likewise (and int32/INT16)
        body, n = re.subn(
            r"\(int(64|32)_t\)(\(-)?INT(32|16)_C\(", lambda m: f"(int{m.group(3)}_t){m.group(2) or ''}INT{m.group(3)}_C(", body
        )
        if n == 0:
            raise ValueError("no widened product")
    elif kind == "coefficient":
        body = _scale_largest(body)
    else:
        raise ValueError(kind)
    return src[:a] + body


def _raw_shift(name: str, args: list[str]) -> str:
    shifted = f"(({args[0]}) >> {args[1]})"
    return shifted if name.startswith(("asr", "round")) else f"ctrlgen_sat_i32({shifted})"


_TERM = re.compile(r"\(int(?P<acc>64|32)_t\)" + INT_CONST)


def _scale_largest(body: str) -> str:
    """8 x the largest coefficient of the assignment whose coefficients sum to the most."""
    best = None
    code = re.sub(r"/\*.*?\*/", lambda m: " " * len(m.group(0)), body, flags=re.S)  # a comment's ';' ends no statement
    for stmt in re.finditer(r"acc = [^;]*;", code):
        terms = list(_TERM.finditer(stmt.group(0)))
        if not terms:
            continue
        total = sum(abs(int_value(t)) for t in terms)
        big = max(terms, key=lambda t: abs(int_value(t)))
        if best is None or total > best[0]:
            best = (total, stmt.start() + big.start(), stmt.start() + big.end(), big)
    if best is None:
        raise ValueError("no coefficient")
    _, s, e, t = best
    acc_bits = int(t.group("acc"))
    return body[:s] + f"(int{acc_bits}_t){cint(8 * int_value(t), acc_bits)}" + body[e:]


def expected_machdeps(word: int, kind: str) -> tuple[str, ...]:
    """Where a broken copy must raise an alarm: a 16-bit product formed in int16 is promoted to
    a 32-bit int on x86_32 (correct there); everything else breaks on both models."""
    if kind == "product" and word == 16:
        return ("x86_16",)
    return MACHDEPS


def controllers(gen: Path) -> list[tuple[Path, str, int]]:
    """(folder, prefix, word) of every controller in a generated tree."""
    out = []
    for word, sub in ((32, "int32"), (16, "int16")):
        for c in sorted((gen / sub).glob("*.c")):
            out.append((gen / sub, c.stem, word))
    return out


def main(argv: list[str] | None = None) -> int:

    args = analysis_parser("eva", "Frama-C Eva on every generated step function", "--eva-json").parse_args(argv)
    if not frama_c():
        print("ctrlgen.sil.checks.eva: frama-c is not installed (make target-setup installs frama-c-base)", file=sys.stderr)
        return 2
    rows = []
    for folder, prefix, word in controllers(args.dir):
        for md in MACHDEPS:
            r = run_eva(folder, prefix, md)
            src = (folder / f"{prefix}.c").read_text()
            caught = {
                kind: run_eva(folder, prefix, md, broken(src, prefix, kind)).alarms
                for kind in MUTATIONS
                if md in expected_machdeps(word, kind)
            }
            rows.append(
                {
                    "controller": prefix,
                    "word": word,
                    "machdep": md,
                    "alarms": r.alarms,
                    "alarm_lines": r.alarm_lines,
                    "reached": r.reached[0],
                    "statements": r.reached[1],
                    "broken_copies": caught,
                }
            )
            # unreached statements are saturation branches no input can take
            print(
                f"{prefix:<12} {md}: {r.alarms} alarms, {r.reached[0]}/{r.reached[1]} statements reached; broken copies: "
                + ", ".join(f"{k} {'caught' if n > 0 else 'MISSED'} ({n})" for k, n in caught.items())
            )
    ok = all(r["alarms"] == 0 and r["reached"] > 0 and all(n > 0 for n in r["broken_copies"].values()) for r in rows)
    if args.json is not None:
        write_results(args.json, "frama-c eva", frama_c_version(), args.dir, ok, rows)
    return 0 if ok else 1


def frama_c_version() -> str:
    out = subprocess.run([frama_c() or "frama-c", "-version"], capture_output=True, text=True, timeout=60).stdout
    return out.strip().splitlines()[0] if out.strip() else "unknown"


if __name__ == "__main__":
    raise SystemExit(main())
