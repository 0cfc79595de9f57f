"""The build integration written with every generation: a CMake library target and a Makefile
fragment per word folder, listed in the manifest, building an application out of the tree."""

import json
import shutil
import subprocess

import pytest

from ctrlgen.codegen.generate import stale_files, write_tree
from ctrlgen.config import Config
from ctrlgen.fixed.bittrue import BitTrue
from ctrlgen.pipeline import generate_files

APP = """#include <stdio.h>
#include "pi{w}.h"
#include "zoh_lqg{w}.h"
int main(void)
{{
    pi{w}_state a; pi{w}_in ia; pi{w}_out oa;
    zoh_lqg{w}_state b; zoh_lqg{w}_in ib; zoh_lqg{w}_out ob;
    int k;
    pi{w}_init(&a);
    zoh_lqg{w}_init(&b);
    for (k = 0; k < 5; k++) {{
        ia.r = {r_pi}; ia.y = 0;
        ib.r = {r_lqg}; ib.y1 = 0; ib.y2 = 0;
        pi{w}_step(&a, &ia, &oa);
        zoh_lqg{w}_step(&b, &ib, &ob);
        printf("%ld %ld\\n", (long)oa.u, (long)ob.u);
    }}
    return 0;
}}
"""

CMAKE = """cmake_minimum_required(VERSION 3.13)
project(app C)
add_subdirectory({tree}/int{w} ctrlgen_int{w})
add_executable(app app.c)
target_link_libraries(app PRIVATE ctrlgen_int{w})
"""

MAKEFILE = """include {tree}/int{w}/ctrlgen.mk
app: app.o $(CTRLGEN_INT{w}_OBJS)
\t$(CC) $^ -o $@
app.o: CPPFLAGS += $(CTRLGEN_INT{w}_CPPFLAGS)
"""


def _expected(plans, w):
    out = []
    a, b = BitTrue(plans[("pi", w)]), BitTrue(plans[("zoh_lqg", w)])
    ra, rb = a.in_formats[0].to_int(0.5), b.in_formats[0].to_int(0.5)
    for _ in range(5):
        out.append(f"{a.step_int([ra, 0])[a.outputs['u']]} {b.step_int([rb, 0, 0])[b.outputs['u']]}")
    return out, ra, rb


@pytest.mark.slow
@pytest.mark.parametrize("tool", ["cmake", "make"])
def test_build_files_build_an_application(tool, tmp_path, nominal, plans32_16):
    if shutil.which(tool) is None:
        pytest.skip(f"{tool} not installed")
    files, _ = generate_files(Config(), nominal, plans=plans32_16)
    manifest = json.loads(files["manifest.json"])
    for w in (32, 16):
        assert {f"int{w}/CMakeLists.txt", f"int{w}/ctrlgen.mk"} <= set(manifest["files"])
    tree = tmp_path / "gen"
    write_tree(files, tree)
    w = 16 if tool == "make" else 32
    want, ra, rb = _expected(plans32_16, w)
    app = tmp_path / "app"
    app.mkdir()
    (app / "app.c").write_text(APP.format(w=w, r_pi=ra, r_lqg=rb))
    if tool == "cmake":
        (app / "CMakeLists.txt").write_text(CMAKE.format(tree=tree, w=w))
        subprocess.run(["cmake", "-S", str(app), "-B", str(app / "build")], check=True, capture_output=True)
        subprocess.run(["cmake", "--build", str(app / "build")], check=True, capture_output=True)
        exe = app / "build" / "app"
    else:
        (app / "Makefile").write_text(MAKEFILE.format(tree=tree, w=w))
        subprocess.run(
            ["make", "-C", str(app), "app", "CFLAGS=-Wall -Wextra -Wconversion -pedantic -Werror"],
            check=True,
            capture_output=True,
        )
        assert (app / "build" / "ctrlgen_int16" / "pi16.o").is_file()
        exe = app / "app"
    got = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.splitlines()
    assert got == want
    assert stale_files(files, tree) == []  # nothing was built inside the generated tree
