"""One controller at a time (generate --controller/--word) and [prefix]: several tunings of one
kind linked into one program, each equal to its bit-true model."""

import json
import random
import subprocess

import pytest

from ctrlgen.cli import main
from ctrlgen.codegen.render import prefix_for
from ctrlgen.config import config_from_dict
from ctrlgen.errors import ConfigError
from ctrlgen.fixed.bittrue import BitTrue
from ctrlgen.pipeline import design_all, generate_files
from ctrlgen.sil.build import STRICT


def test_prefix_names_follow_the_config():
    cfg = config_from_dict({"prefix": {"pi": "roll_pi", "pid": "loop2"}})
    assert [prefix_for(n, w, cfg) for n, w in [("pi", 32), ("pid", 16), ("zoh_lqg", 32)]] == [
        "roll_pi32",
        "loop2_16",
        "zoh_lqg32",
    ]
    assert prefix_for("pfoh_lqg", 16) == "pfoh_lqg16"  # no config: the thesis names


@pytest.mark.parametrize(
    "prefix, message",
    [
        ({"pi": "2pi"}, "prefix.pi must be a C identifier"),
        ({"pi": "_pi"}, "prefix.pi must be a C identifier"),
        ({"pi": "roll-pi"}, "prefix.pi must be a C identifier"),
        ({"zoh_lqg": 7}, "prefix.zoh_lqg must be a C identifier"),
        ({"pid": "x" * 21}, "prefix.pid = 'xxxxxxxxxxxxxxxxxxxxx': at most 20 characters"),
        ({"pid": "ctrlgen_pid"}, "not starting with 'ctrlgen'"),
        ({"pid": "pi"}, "prefix.pid = 'pi' is also the prefix of pi"),
        ({"pi": "Loop", "pfoh_lqg": "loop"}, "prefix.pfoh_lqg = 'loop' is also the prefix of pi"),
        ({"roll": "x"}, "config: prefix.roll is not a known key (known: pi, pid, zoh_lqg, pfoh_lqg)"),
    ],
)
def test_bad_prefix_is_one_line_naming_the_key(prefix, message):
    with pytest.raises(ConfigError) as exc:
        config_from_dict({"prefix": prefix})
    assert message in str(exc.value) and "\n" not in str(exc.value)


@pytest.mark.slow
def test_generate_one_controller_one_word(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[prefix]\npid = "roll_pid"\n')
    out = tmp_path / "x"
    assert main(["generate", "--config", str(cfg), "--controller", "pid", "--word", "16", "--out", str(out)]) == 0
    files = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    assert files == [
        "int16/CMakeLists.txt",
        "int16/ctrlgen.mk",
        "int16/ctrlgen_acsl.h",
        "int16/ctrlgen_fixed.h",
        "int16/roll_pid16.c",
        "int16/roll_pid16.h",
        "manifest.json",
    ]
    assert "roll_pid16.c" in (out / "int16" / "CMakeLists.txt").read_text()
    manifest = json.loads((out / "manifest.json").read_text())
    assert list(manifest["controllers"]) == ["roll_pid16"] and manifest["controllers"]["roll_pid16"]["controller"] == "pid"
    assert main(["generate", "--config", str(cfg), "--controller", "pid", "--word", "16", "--out", str(out), "--check"]) == 0
    capsys.readouterr()
    # the folder is ctrlgen's own: a second generate replaces it, sil --from finds what it holds
    assert main(["sil", "--config", str(cfg), "--from", str(out), "--controller", "pid", "--word", "16"]) == 0
    assert "bit-true diff 0" in capsys.readouterr().out
    assert main(["sil", "--config", str(cfg), "--from", str(out), "--controller", "pi", "--word", "16"]) == 2
    assert "holds no pi at 16 bits" in capsys.readouterr().err
    (out / "int16" / "mine.c").write_text("")
    assert main(["generate", "--config", str(cfg), "--controller", "pi", "--out", str(out)]) == 2
    assert "int16/mine.c (not written by ctrlgen" in capsys.readouterr().err
    assert (out / "int16" / "roll_pid16.c").is_file()  # refused: nothing changed


MAIN = """#include <stdio.h>
#include "roll_pi32.h"
#include "pitch_pi32.h"
static const int32_t RA[{n}] = {{ {ra} }};
static const int32_t YA[{n}] = {{ {ya} }};
static const int32_t RB[{n}] = {{ {rb} }};
static const int32_t YB[{n}] = {{ {yb} }};
int main(void) {{
    roll_pi32_state a; roll_pi32_in ia; roll_pi32_out oa;
    pitch_pi32_state b; pitch_pi32_in ib; pitch_pi32_out ob;
    int k;
    roll_pi32_init(&a);
    pitch_pi32_init(&b);
    for (k = 0; k < {n}; k++) {{
        ia.r = RA[k]; ia.y = YA[k]; ib.r = RB[k]; ib.y = YB[k];
        roll_pi32_step(&a, &ia, &oa);
        pitch_pi32_step(&b, &ib, &ob);
        printf("%ld %ld\\n", (long)oa.u, (long)ob.u);
    }}
    return 0;
}}
"""


@pytest.mark.slow
def test_two_tunings_link_into_one_program(tmp_path):
    tunings = {"roll_pi": {"zeta": 0.5}, "pitch_pi": {"zeta": 0.8, "beta": 0.5}}
    src = tmp_path / "src"
    src.mkdir()
    models = {}
    for name, pi in tunings.items():
        cfg = config_from_dict({"pi": pi, "prefix": {"pi": name}})
        d = design_all(cfg)
        files, plans = generate_files(cfg, d, controllers=["pi"], words=[32])
        for rel, text in files.items():
            if rel.startswith("int32/"):
                (src / rel.split("/")[1]).write_text(text)  # ctrlgen_fixed.h: the same bytes from both
        models[name] = BitTrue(plans[("pi", 32)])
    a, b = models["roll_pi"], models["pitch_pi"]
    assert a.plan.assigns != b.plan.assigns  # two different sets of integers
    rng = random.Random(7)
    n = 400
    real = [(rng.choice([0.0, 0.5, -1.0]), rng.uniform(-1.5, 1.5)) for _ in range(n)]
    ints = {k: [[f.to_int(x) for f, x in zip(m.in_formats, rv)] for rv in real] for k, m in models.items()}
    cols = {
        f"{c}{t}": ", ".join(str(v[i]) for v in ints[k])
        for t, k in (("a", "roll_pi"), ("b", "pitch_pi"))
        for i, c in enumerate("ry")
    }
    (src / "main.c").write_text(MAIN.format(n=n, **cols))
    exe = tmp_path / "both"
    subprocess.run(["gcc", *STRICT, "-O2", "main.c", "roll_pi32.c", "pitch_pi32.c", "-o", str(exe)], cwd=src, check=True)
    got = [
        tuple(map(int, line.split()))
        for line in subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.splitlines()
    ]
    want = [(a.step_int(ia)[a.outputs["u"]], b.step_int(ib)[b.outputs["u"]]) for ia, ib in zip(ints["roll_pi"], ints["pitch_pi"])]
    assert got == want
    assert any(p != q for p, q in want)  # the two tunings do differ on these inputs
