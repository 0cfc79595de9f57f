"""Text tests of the generated C, the generated/ tree, and compilation checks."""

import hashlib
import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest
import suite_memo

from ctrlgen.cli import main
from ctrlgen.codegen.generate import stale_files, write_tree
from ctrlgen.codegen.render import cint, render
from ctrlgen.codegen.trace import INT_CONST, int_value
from ctrlgen.config import Config
from ctrlgen.design.designs import CONTROLLERS
from ctrlgen.errors import ConfigError
from ctrlgen.fixed.plan import make_plan
from ctrlgen.pipeline import design_all, generate_files, realize_controller
from ctrlgen.sil.build import STRICT, clang_optional_flags, compile_cxx, write_sources

ROOT = Path(__file__).resolve().parent.parent
GENERATED = ROOT / "generated"
SOURCES = sorted(GENERATED.glob("int*/*.[ch]"))
CONTROLLER_C = [p for p in SOURCES if p.suffix == ".c"]


def strip_comments(text: str) -> str:
    return re.sub(r"/\*.*?\*/", lambda m: "\n" * m.group(0).count("\n"), text, flags=re.S)


def test_generated_tree_is_fresh(thesis_tree):
    files, _ = thesis_tree
    assert stale_files(files, GENERATED) == []
    assert (
        len(files) == 2 * (2 * len(CONTROLLERS) + 4) + 1
    )  # per word the .c/.h pairs, helpers, ACSL logic, CMake, make; manifest


@pytest.mark.slow
def test_generated_tree_is_reproducible(thesis_tree):
    files, _ = thesis_tree
    with suite_memo.bypass():  # designed, planned and rendered again
        again, _ = generate_files(Config(), design_all(Config()))
    assert again == files  # two renders, byte for byte


def negative_constant_lines(files: dict[str, str]) -> list[str]:
    """Lines writing a negative value inside INTn_C(), which C99 7.18.4 leaves undefined."""
    return [
        f"{name}: {line.strip()}"
        for name, text in files.items()
        for line in text.splitlines()
        if re.search(r"INT\d+_C\(\s*-", line)
    ]


def test_no_negative_value_inside_an_integer_constant_macro():
    tree = {str(p.relative_to(GENERATED)): p.read_text() for p in SOURCES}
    assert negative_constant_lines(tree) == []
    assert negative_constant_lines({"x.c": "return INT16_C( -3);"}) == ["x.c: return INT16_C( -3);"]
    negatives = [m for text in tree.values() for m in re.finditer(INT_CONST, text) if int_value(m) < 0]
    assert len(negatives) > 200  # the step functions' negative coefficients and limits, as -INTn_C(N)


@pytest.mark.parametrize(
    "v, w, text",
    [
        (5, 16, "INT16_C(5)"),
        (-5, 16, "(-INT16_C(5))"),
        (-32768, 16, "(-INT16_C(32767) - 1)"),
        (-2147483648, 32, "(-INT32_C(2147483647) - 1)"),
        (2147483647, 32, "INT32_C(2147483647)"),
    ],
)
def test_integer_constants_format_and_read_back(v, w, text):
    assert cint(v, w) == text
    m = re.fullmatch(INT_CONST, text)
    assert m is not None and int_value(m) == v


def test_generate_check_cli(tmp_path, capsys):
    assert main(["generate", "--check"]) == 0
    copy = tmp_path / "g"
    shutil.copytree(GENERATED, copy)
    assert main(["generate", "--check", "--out", str(copy)]) == 0
    (copy / "int16" / "pi16.c").write_text((copy / "int16" / "pi16.c").read_text() + "\n")
    (copy / "int32" / "stray.c").write_text("")
    assert main(["generate", "--check", "--out", str(copy)]) == 1
    err = capsys.readouterr().err
    assert "changed int16/pi16.c" in err and "extra int32/stray.c" in err


def _tree(a: str, b: str) -> dict[str, str]:
    body = {"int32/a.c": a, "int32/b.c": b}
    hashes = {k: hashlib.sha256(v.encode()).hexdigest() for k, v in body.items()}
    manifest = {"generator": "ctrlgen test", "controllers": {}, "files": hashes}
    return body | {"manifest.json": json.dumps(manifest) + "\n"}


def test_write_tree_is_all_or_nothing(tmp_path, monkeypatch):
    out = tmp_path / "out"
    files = _tree("a\n", "b\n")
    write_tree(files, out)
    calls = {"n": 0}

    def flaky(*a, **k):
        calls["n"] += 1
        if calls["n"] == 2:
            raise OSError("disk full")
        return open(*a, **k)

    monkeypatch.setattr("ctrlgen.codegen.outdir.open", flaky, raising=False)
    with pytest.raises(OSError):
        write_tree(_tree("A\n", "B\n"), out)
    monkeypatch.undo()
    assert (out / "int32/a.c").read_text() == "a\n" and (out / "int32/b.c").read_text() == "b\n"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    foreign = tmp_path / "src"
    foreign.mkdir()
    (foreign / "main.c").write_text("int main(void) { return 0; }\n")
    with pytest.raises(ConfigError, match="not written by ctrlgen"):
        write_tree(files, foreign)
    # a ctrlgen manifest beside a file it does not list: still refused, nothing deleted
    (out / "NOTES.txt").write_text("mine\n")
    with pytest.raises(ConfigError, match="not written by ctrlgen"):
        write_tree(files, out)
    assert (out / "NOTES.txt").read_text() == "mine\n"


def test_written_tree_follows_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        write_tree(_tree("a\n", "b\n"), tmp_path / "g")
    finally:
        os.umask(old)
    assert (tmp_path / "g").stat().st_mode & 0o777 == 0o755


def test_check_is_byte_for_byte(tmp_path):
    copy = tmp_path / "g"
    shutil.copytree(GENERATED, copy)
    f = copy / "int32" / "pid32.c"
    f.write_bytes(f.read_bytes().replace(b"\n", b"\r\n"))
    (copy / "int16" / "pi16.h").write_bytes(b"\xff\xfe not utf-8")
    assert main(["generate", "--check", "--out", str(copy)]) == 1


def test_sources_exist_for_every_controller():
    names = {p.name for p in SOURCES}
    for w in (32, 16):
        for n in CONTROLLERS:
            assert {f"{n}{w}.c", f"{n}{w}.h"} <= names


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: p.name)
def test_no_float_allocation_io_or_timestamps(path):
    # floating point only in the header's compile-time conversion macros (FROM_REAL of constants)
    code = re.sub(r"#define \w+_(FLOOR|ROUND)_\(y\)(.*\\\n)*.*\n", "", strip_comments(path.read_text()))
    assert not re.search(r"\d\.\d", re.sub(r"#define \w+_FROM_REAL\(x\).*", "", code))
    for token in ("float", "double", "malloc", "calloc", "realloc", "free", "printf", "stdio.h", "stdlib.h", "math.h", "goto"):
        assert not re.search(rf"\b{re.escape(token)}\b", code), token
    assert not re.search(r"\d{4}-\d{2}-\d{2}|\d{2}:\d{2}:\d{2}", path.read_text())


def _first_branches(code: str) -> str:
    """The code with only the first branch of each #if/#ifdef group (the alternatives of a
    group each open their own brace, so counting braces needs one of them)."""
    keep, skipping = [], []
    for line in code.split("\n"):
        d = line.strip()
        if d.startswith(("#if", "#ifdef", "#ifndef")):
            skipping.append(False)
        elif d.startswith(("#else", "#elif")) and skipping:
            skipping[-1] = True
            continue
        elif d.startswith("#endif") and skipping:
            skipping.pop()
            continue
        if not any(skipping):
            keep.append(line)
    return "\n".join(keep)


def _functions(code: str) -> dict[str, str]:
    """Function name -> body: top-level `name(params) {` blocks of comment-free code."""
    code = _first_branches(code)
    out = {}
    pos = 0
    pattern = re.compile(r"\b([A-Za-z_]\w*)\s*\([^;{)]*\)\s*\{")
    while (m := pattern.search(code, pos)) is not None:
        depth, i = 1, m.end()
        while depth:
            depth += {"{": 1, "}": -1}.get(code[i], 0)
            i += 1
        out[m.group(1)] = code[m.end() : i - 1]
        pos = i  # skip the body: nested blocks (if, for) are not functions
    return out


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: p.name)
def test_no_recursion(path):
    code = strip_comments(path.read_text() + (path.parent / "ctrlgen_fixed.h").read_text())
    funcs = _functions(code)
    graph = {f: {g for g in funcs if re.search(rf"\b{g}\s*\(", body)} for f, body in funcs.items()}
    seen, done = set(), set()

    def visit(f):
        assert f not in seen - done, f"recursion through {f}"
        if f in done:
            return
        seen.add(f)
        for g in graph[f]:
            visit(g)
        done.add(f)

    for f in graph:
        visit(f)
    assert funcs  # the check looked at something


@pytest.mark.parametrize("path", CONTROLLER_C, ids=lambda p: p.name)
def test_every_integer_constant_is_commented(path):
    lines = path.read_text().splitlines()
    code = strip_comments(path.read_text()).splitlines()
    n = 0
    for raw, line in zip(lines, code):
        for tok in re.findall(r"(?<![\w.])\d+[uU]?(?![\w.])", line):
            n += 1
            assert "/*" in raw, f"{path.name}: constant {tok} without a comment: {raw.strip()}"
    assert n > 0


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: p.name)
def test_every_symbol_is_prefixed(path):
    prefix = path.stem if path.stem != "ctrlgen_fixed" else "ctrlgen"
    code = strip_comments(path.read_text())
    for name in re.findall(r"#\s*define\s+(\w+)", code):
        assert name.startswith((prefix.upper() + "_", "CTRLGEN_")), name
    for name in re.findall(r"}\s*(\w+)\s*;", code):  # typedef struct { } name;
        assert name.startswith(prefix + "_"), name
    for name in _functions(code):
        assert name.startswith((prefix + "_", "ctrlgen_")), name


@pytest.mark.slow
def test_objects_define_only_prefixed_text_and_no_data(built, nominal, tmp_path):
    """nm: no mutable globals (no data/bss symbols), no library calls, every symbol prefixed."""
    if not shutil.which("nm"):
        pytest.skip("nm not available")
    for b in built.values():
        folder = tmp_path / b.prefix
        folder.mkdir()
        write_sources(b.plan, folder)
        obj = folder / "x.o"
        subprocess.run(["gcc", *STRICT, "-O2", "-c", f"{b.prefix}.c", "-o", str(obj)], cwd=folder, check=True)
        syms = subprocess.run(["nm", str(obj)], capture_output=True, text=True, check=True).stdout.split("\n")
        kinds = [line.split() for line in syms if line.strip()]
        assert not [k for k in kinds if k[0] == "U" or (len(k) == 2 and k[0] == "U")], f"{b.prefix} calls a library"
        defined = [k for k in kinds if len(k) == 3]
        assert not [k for k in defined if k[1] in "DdBbCGgSs"], f"{b.prefix} has mutable data: {defined}"
        assert all(k[2].startswith(b.prefix + "_") for k in defined if k[1] == "T"), defined


@pytest.mark.slow
def test_headers_compile_as_cxx(tmp_path, nominal):
    if not shutil.which("g++"):
        pytest.skip("g++ not available")
    for n in CONTROLLERS:
        for w in (32, 16):
            folder = tmp_path / f"{n}{w}"
            folder.mkdir()
            r = write_sources(make_plan(realize_controller(nominal, n), w), folder)
            compile_cxx(folder, r.prefix)


@pytest.mark.slow
def test_clang_strict_build_when_present(tmp_path, nominal):
    if not shutil.which("clang"):
        pytest.skip("clang not installed")
    for n in CONTROLLERS:
        r = write_sources(make_plan(realize_controller(nominal, n), 16), tmp_path)
        subprocess.run(
            [
                "clang",
                *STRICT,
                "-Weverything",
                "-Wno-padded",
                "-Wno-declaration-after-statement",
                *clang_optional_flags("clang"),
                "-c",
                f"{r.prefix}.c",
                "-o",
                "x.o",
            ],
            cwd=tmp_path,
            check=True,
        )


@pytest.mark.slow
def test_cdef_matches_the_header(built, nominal):
    for (_, word), b in built.items():
        h = render(b.plan).files[f"{b.prefix}.h"]
        for struct in ("in", "out", "state"):
            # each struct's body, to its "} name;" (a comment may hold braces: u_{k+1})
            bodies = {m[2]: m[1] for m in re.finditer(r"typedef struct \{(.*?)\} (\w+);", h, re.S)}
            fields = bodies[f"{b.prefix}_{struct}"]
            names = re.findall(r"int\d+_t (\w+);", fields)
            assert b.ffi.sizeof(f"{b.prefix}_{struct}") == len(names) * word // 8
            for f in names:
                assert f in dict(b.ffi.typeof(f"{b.prefix}_{struct}").fields)


def test_header_documents_formats_bounds_and_scaling():
    h = (GENERATED / "int32" / "pfoh_lqg32.h").read_text()
    assert "Scaling and overflow" in h and "|u - u_float| <=" in h
    assert re.search(r"input  y1\s+Q\d+\.\d+\s+\|x\| <= [\d.]+", h)
    assert "pfoh_lqg32_ramp" in h and "Phi_E" in (GENERATED / "int32" / "pfoh_lqg32.c").read_text()
    c = (GENERATED / "int32" / "pfoh_lqg32.c").read_text()
    assert re.search(INT_CONST + r", st->xhat_0\) /\* Phi_E\[0\]\[0\] = -?\d\.\d+", c)


def test_every_struct_field_says_what_it_is():
    """Each field of the in, out and state structs carries its meaning before its format."""
    for h in sorted(GENERATED.glob("int*/*.h")):
        for line in h.read_text().splitlines():
            if "/**< " in line:
                assert not re.search(r"/\*\*< ?,", line), f"{h.name}: {line.strip()}"
