"""The machine-readable interface of each header: FRAC_BITS, MIN/MAX, FROM_REAL, UNIT, the
format digest and the compile-time format check."""

import math
import re
import shutil
import subprocess

import pytest

from ctrlgen.codegen.render import render
from ctrlgen.config import Config, config_from_dict
from ctrlgen.design.designs import CONTROLLERS
from ctrlgen.pipeline import design_all, generate_files
from ctrlgen.sil.build import STRICT

UNITS = {"r": "m", "y": "m", "y1": "m", "y2": "m", "u": "sqrt(N m)", "u_start": "sqrt(N m)", "du": "sqrt(N m)"}
VALUES = [0.0, 0.5, -0.5, 1 / 3, -1 / 3, 0.999, -0.999, 1e-9, -1e-9, 3.7, -3.7, 1e6, -1e6, 1e300, -1e300]


def _probes(frac: int) -> list[float]:
    """VALUES and values at exact halves of an LSB and just below them (the rounding cases)."""
    lsb = math.ldexp(1.0, -frac)
    halves = [k * lsb + lsb / 2 for k in (-3, -1, 0, 1, 2)]
    return VALUES + halves + [math.nextafter(h, -math.inf) for h in halves] + [lsb * 0.49999999999999994]


def _program(rendered, plans) -> tuple[str, list[int]]:
    """A C program printing every interface constant of the headers, and the expected numbers."""
    lines, want, inits, table_want = [], [], [], []
    for r, plan in zip(rendered, plans):
        P = r.prefix.upper()
        prog = plan.program
        for sig, var in [(v, v) for v in prog.inputs] + list(prog.outputs):
            f = plan.formats[var]
            S = f"{P}_{sig.upper()}"
            lines.append(
                f'    printf("%ld %ld %ld %d\\n", (long){S}_FRAC_BITS, (long){S}_MIN, (long){S}_MAX, (int)sizeof {S}_UNIT);'
            )
            if sig in ("u", "u_start"):  # values of u: the output limits
                lo, hi = plan.assign(plan.u_var).clamp
                assert f.to_real(hi) == Config().signals.u_max
            else:  # the smallest integer range holding the proven one
                hi = math.ceil(plan.guaranteed[var] * 2**f.frac)
                assert f.to_real(hi - 1) < plan.guaranteed[var] <= f.to_real(hi)
                lo = -hi
            want += [f.frac, lo, hi, len(UNITS[sig]) + 1]
            for x in _probes(f.frac):
                inits.append(f"{S}_FROM_REAL({x!r})")
                table_want.append(f.to_int(x))
    head = "".join(f'#include "{r.prefix}.h"\n' for r in rendered)
    table = f"static const long table[{len(inits)}] = {{\n" + ",\n".join(f"    (long){t}" for t in inits) + "\n};\n"
    body = "\n".join(lines)
    main = f'int main(void)\n{{\n    unsigned k;\n{body}\n    for (k = 0; k < {len(inits)}u; k++) printf("%ld\\n", table[k]);\n    return 0;\n}}\n'
    return "#include <stdio.h>\n" + head + table + main, want + table_want


@pytest.mark.slow
@pytest.mark.parametrize("word", [32, 16])
def test_interface_constants_match_the_plan(word, nominal, plans32_16, tmp_path):
    """FROM_REAL in a static initialiser (so at compile time) equals Format.to_int on every
    probe, halves and saturation included; FRAC_BITS, MIN, MAX and the units as in the plan."""
    plans = [plans32_16[(n, word)] for n in CONTROLLERS]
    rendered = [render(p) for p in plans]
    for r in rendered:
        for name, text in r.files.items():
            (tmp_path / name).write_text(text)
    files, _ = generate_files(Config(), nominal, plans=plans32_16, controllers=["pi"], words=[word])
    (tmp_path / "ctrlgen_fixed.h").write_text(files[f"int{word}/ctrlgen_fixed.h"])
    src, want = _program(rendered, plans)
    (tmp_path / "app.c").write_text(src)
    for cc in [c for c in ("gcc", "clang") if shutil.which(c)]:
        exe = tmp_path / f"app_{cc}"
        subprocess.run([cc, *STRICT, "-O0", "app.c", "-o", exe.name], cwd=tmp_path, check=True)
        got = [int(x) for x in subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()]
        assert got == want, cc


APP = """#include "pi32.h"
PI32_FORMAT_CHECK({digest});
static const int32_t setpoint = (int32_t)(1 << 27); /* 0.5 in r's Q3.28, written by hand */
int32_t app_setpoint(void) {{ return setpoint; }}
"""


@pytest.mark.slow
def test_old_application_code_stops_compiling_when_r_max_changes(tmp_path):
    """[signals] r_max = 20 moves r's format (r shares y's, which already covers the transient of
    any load the limits balance, so a small change of r_max moves nothing); code that pins the
    old digest fails to compile against the new header (and compiles against the old one)."""
    old_cfg, new_cfg = Config(), config_from_dict({"signals": {"r_max": 20.0}})
    trees = {}
    for tag, cfg in (("old", old_cfg), ("new", new_cfg)):
        files, plans = generate_files(cfg, design_all(cfg), controllers=["pi"], words=[32])
        folder = tmp_path / tag
        folder.mkdir()
        for rel, text in files.items():
            if rel.startswith("int32/"):
                (folder / rel.split("/")[1]).write_text(text)
        trees[tag] = (folder, plans[("pi", 32)], files["int32/pi32.h"])
    assert trees["new"][1].formats["r"].frac < trees["old"][1].formats["r"].frac
    digests = {t: re.search(r"#define PI32_FORMAT_DIGEST (0x[0-9a-f]{8}UL)", v[2]).group(1) for t, v in trees.items()}
    assert digests["old"] != digests["new"]
    (tmp_path / "app.c").write_text(APP.format(digest=digests["old"]))
    ok = subprocess.run(
        ["gcc", *STRICT, f"-I{trees['old'][0]}", "-c", "app.c", "-o", "old.o"], cwd=tmp_path, capture_output=True, text=True
    )
    assert ok.returncode == 0, ok.stderr
    bad = subprocess.run(
        ["gcc", *STRICT, f"-I{trees['new'][0]}", "-c", "app.c", "-o", "new.o"], cwd=tmp_path, capture_output=True, text=True
    )
    assert bad.returncode != 0 and "pi32_format_check_" in bad.stderr and "negative" in bad.stderr
    # the check may be repeated (an extern declaration each time, never defined)
    (tmp_path / "twice.c").write_text(APP.format(digest=digests["new"]) + f"PI32_FORMAT_CHECK({digests['new']});\n")
    subprocess.run(["gcc", *STRICT, f"-I{trees['new'][0]}", "-c", "twice.c", "-o", "twice.o"], cwd=tmp_path, check=True)
