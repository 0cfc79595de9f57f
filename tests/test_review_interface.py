"""The interface table of the review pages: every function of the header, every struct field
with the plan's format and range, the structs' sizes as the compiler sees them."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from ctrlgen.sil.review.interface import fields, functions, interface_section, load, struct_bytes

GENERATED = Path(__file__).resolve().parent.parent / "generated"


def _header(prefix: str, word: int) -> str:
    return (GENERATED / f"int{word}" / f"{prefix}.h").read_text()


def test_functions_are_the_headers_with_their_first_sentence():
    fn = dict(functions(_header("pfoh_lqg16", 16), "pfoh_lqg16"))
    assert list(fn)[:3] == [
        "void pfoh_lqg16_init(pfoh_lqg16_state *st)",
        "void pfoh_lqg16_reset(pfoh_lqg16_state *st)",
        "void pfoh_lqg16_step(pfoh_lqg16_state *st, const pfoh_lqg16_in *in, pfoh_lqg16_out *out)",
    ]
    assert "int16_t pfoh_lqg16_ramp(const pfoh_lqg16_out *out, uint16_t j)" in fn
    assert fn["void pfoh_lqg16_init(pfoh_lqg16_state *st)"].startswith("Initialise the state: the plant at rest")
    assert len(fn) == 6


def test_every_field_has_the_plans_format_and_range(plans32_16):
    plan = plans32_16[("pi", 32)]
    html = interface_section(plan, "pi32", _header("pi32", 32), [])
    got = fields(_header("pi32", 32), "pi32")
    assert got == [
        ("in", "int32_t", "r"),
        ("in", "int32_t", "y"),
        ("out", "int32_t", "u"),
        ("state", "int32_t", "I"),
        ("state", "int32_t", "v_res"),
        ("state", "int32_t", "I_res"),
    ]
    assert f"<td>{plan.formats['I'].q}</td>" in html and f"|x| ≤ {plan.guaranteed['I']:.4g}" in html
    assert "<td>[-10, 10] (its limits)</td>" in html and "<td>sqrt(N m)</td>" in html


@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")
@pytest.mark.parametrize("prefix, word", [("pfoh_lqg16", 16), ("zoh_lqg32", 32)])
def test_struct_sizes_are_the_compilers(tmp_path, prefix, word):
    src = tmp_path / "s.c"
    src.write_text(
        f'#include <stdio.h>\n#include "{prefix}.h"\n'
        f'int main(void) {{ printf("%zu %zu %zu", sizeof({prefix}_in), sizeof({prefix}_out), sizeof({prefix}_state)); return 0; }}\n'
    )
    exe = tmp_path / "s"
    subprocess.run(["gcc", "-std=c99", "-I", str(GENERATED / f"int{word}"), str(src), "-o", str(exe)], check=True)
    sizes = [int(x) for x in subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()]
    got = struct_bytes(_header(prefix, word), prefix)
    assert [got["in"], got["out"], got["state"]] == sizes


def test_cpu_load_is_instructions_over_the_cycles_of_a_period():
    assert load(466, 0.0274, 25e6) == pytest.approx(466 / 685_000)
    assert load(38456, 0.0274, 16e6) == pytest.approx(0.0877189, rel=1e-6)  # the ATmega328P's pfoh_lqg32 at 16 MHz


def test_metrics_from_a_target_row(plans32_16):
    from ctrlgen.sil.review.interface import metric_rows

    plan = plans32_16[("pfoh_lqg", 32)]
    row = {"target": "cortex-m4", "opt": "-Os", "text": 1520, "step_stack": 48, "instructions": {"max": 470, "mean": 466.5}}
    assert metric_rows(plan, [row]) == [
        ["cortex-m4", "-Os", "1520", "48", "470", "25 MHz", f"{100 * 470 / (25e6 * plan.program.h):.3g} %"]
    ]


def test_the_configs_clock_sets_the_load(plans32_16):
    from ctrlgen.config import Config, config_from_dict
    from ctrlgen.sil.review.interface import metric_rows

    plan = plans32_16[("pfoh_lqg", 32)]
    row = {"target": "cortex-m4", "opt": "-Os", "text": 1520, "step_stack": 48, "instructions": {"max": 470}}
    assert metric_rows(plan, [row], 168e6)[0][-2:] == ["168 MHz", f"{100 * 470 / (168e6 * plan.program.h):.3g} %"]
    cfg = config_from_dict({"target": {"clock_hz": 168e6}})
    assert cfg.target.clock_hz == 168e6 and cfg.to_dict()["target"] == {"clock_hz": 168e6}
    assert "target" not in Config().to_dict()  # the default config's digest is the one of before
    assert cfg.with_(target={"clock_hz": 1e8}).target.clock_hz == 1e8 and cfg.with_(fixed={"word": 16}).target == cfg.target
