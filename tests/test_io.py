"""[io] scaling: step reads ADC counts and writes DAC codes, inside the proven arithmetic."""

import math
import re
import subprocess

import numpy as np
import pytest
from test_codegen import negative_constant_lines

from ctrlgen.cli import main
from ctrlgen.codegen.render import render
from ctrlgen.config import config_from_dict
from ctrlgen.design.designs import CONTROLLERS
from ctrlgen.errors import ConfigError
from ctrlgen.fixed.bittrue import BitTrue
from ctrlgen.fixed.bumpless import init_at_ints, init_plan, set_bittrue_state
from ctrlgen.fixed.plan import make_plan
from ctrlgen.pipeline import design_all, generate_files, realize_controller
from ctrlgen.sil.batch import batch_bittrue
from ctrlgen.sil.build import STRICT, build, compilers
from ctrlgen.sil.compiled import bittrue_replay, run_c
from ctrlgen.sil.scenario import Scenario
from ctrlgen.sil.simulate import simulate_program

# a 12-bit signed ADC at 500 counts per m, a 12-bit DAC over u = -10..10 (the limits)
IO = {"counts_per_unit": 500.0, "adc_bits": 12, "dac_bits": 12, "dac_min": -10.0, "dac_max": 10.0}
GAIN, ZERO = 4095 / 20.0, 2047.5  # DAC codes per unit of u, and the (real) code of u = 0


@pytest.fixture(scope="module")
def io_design():
    return design_all(config_from_dict({"io": IO}))


@pytest.fixture(scope="module")
def io_plans(io_design):
    return {(n, w): make_plan(realize_controller(io_design, n), w) for n in CONTROLLERS for w in (32, 16)}


# the thesis scenario's reference step, load step and noise, in half its length
SHORT = Scenario(t_end=30.0, d_steps=((10.0, -0.1),), noise_start=20.0, name="io")


@pytest.mark.slow
@pytest.mark.parametrize("name", CONTROLLERS)
@pytest.mark.parametrize("word", [32, 16])
def test_sil_bit_exact_within_bounds(io_design, io_plans, name, word):
    """The C (counts in, codes out, the plant driven by the codes' real u) equals its bit-true
    model, and stays within the plan's bounds of the float controller with its coefficients."""
    plan = io_plans[(name, word)]
    run = run_c(build(plan), SHORT)
    bits, bt = bittrue_replay(plan, run)
    assert bits == 0 and sum(bt.saturations.values()) == 0 and sum(bt.clamps.values()) == 0
    # the campaigns' replay over many plants at once follows the converters too
    outs, states, _, _ = batch_bittrue(plan, run.ins[None].astype(np.int64))
    assert (outs[0] == run.outs).all() and (states[0] == run.states).all()
    assert run.ins[:, 1:].max() > 200 and run.outs[:, 0].min() >= 0 and run.outs[:, 0].max() <= 4095  # counts and codes
    quant = simulate_program(io_design, name, plan.quantized_program(), SHORT)
    assert abs(run.u - quant.u).max() <= plan.error_bound["u"]
    for i in range(2):
        assert abs(run.y[:, i] - quant.y[:, i]).max() <= plan.error_bound[f"y{i + 1}"]
    # the bound on u includes the DAC's own rounding: at least half a code
    assert plan.error_bound["u"] >= 0.5 / GAIN


def test_counts_and_codes_are_the_converters_words(io_plans):
    plan = io_plans[("pi", 16)]
    y, code = plan.formats["y"], plan.formats[plan.u_var]
    # 12-bit counts shifted by 4 fill int16; 1 count = 1/500 m
    assert (y.frac, y.scale, y.span) == (4, 500.0, 2048 << 4) and y.quantum == 1 / 500
    assert (code.frac, code.zero) == (0, ZERO) and code.scale == pytest.approx(GAIN, rel=1e-15)
    assert plan.assign(plan.u_var).clamp == (0, 4095)
    bt = BitTrue(plan)
    # at rest u = 0 is code 2047.5, rounded half up
    assert bt.step_int([0, 0])[bt.outputs["u"]] == 2048
    # the first step from rest is u = K (beta r - y): r = 1 m, y = -1000 counts = -2 m
    K = -next(t.coef for t in plan.program.assigns[0].terms if t.var == "y")
    for r, counts in ((1.0, -1000), (-0.5, 2047), (0.0, -7)):
        bt.reset()
        u = K * (r - counts / 500.0)
        assert (
            abs(bt.step_int([plan.formats["r"].to_int(r), counts])[bt.outputs["u"]] - (ZERO + GAIN * u))
            <= 0.5 + GAIN * plan.error_bound["u"]
        )
    # a count beyond the ADC's words is clamped on entry (as the C does)
    bt.reset()
    a = bt.step_int([0, 30000])
    bt.reset()
    assert a == bt.step_int([0, 2047])


def test_header_states_the_codes(io_design, io_plans):
    h = render(io_plans[("pfoh_lqg", 32)]).files["pfoh_lqg32.h"]
    assert "#define PFOH_LQG32_U_MIN INT32_C(0)" in h and "#define PFOH_LQG32_U_MAX INT32_C(4095)" in h
    assert '#define PFOH_LQG32_U_UNIT "DAC code"' in h and '#define PFOH_LQG32_Y1_UNIT "counts"' in h
    assert "PFOH_LQG32_U_FROM_REAL(x) PFOH_LQG32_ROUND_((x) * 204.75 + 2047.5)" in h
    assert "PFOH_LQG32_Y2_FROM_REAL(x) PFOH_LQG32_ROUND_((x) * 500.0)" in h
    assert "out.u: DAC codes 0..4095, 204.75 codes per unit of u" in h
    c = render(io_plans[("pfoh_lqg", 32)]).files["pfoh_lqg32.c"]
    assert "ctrlgen_clamp_i32(in->y1, (-INT32_C(2048)), INT32_C(2047)) * INT32_C(1048576)" in c


def test_from_real_macros_compile_to_the_codes(io_design, io_plans, tmp_path):
    rendered = render(io_plans[("pi", 32)])
    files, _ = generate_files(io_design.config, io_design, io_plans, words=(32,), controllers=("pi",))
    for name, text in files.items():
        if name.startswith("int32/"):
            (tmp_path / name.removeprefix("int32/")).write_text(text)
    assert negative_constant_lines(files) == []
    (tmp_path / "m.c").write_text(
        '#include <stdio.h>\n#include "pi32.h"\n'
        "static const int32_t c[] = {PI32_U_FROM_REAL(-10.0), PI32_U_FROM_REAL(0.0), PI32_U_FROM_REAL(10.0), PI32_Y_FROM_REAL(0.5),"
        " PI32_Y_FROM_REAL(-0.001)};\n"
        'int main(void) { printf("%ld %ld %ld %ld %ld\\n", (long)c[0], (long)c[1], (long)c[2], (long)c[3], (long)c[4]); return 0; }\n'
    )
    cc = compilers()[0]
    subprocess.run([cc, *STRICT, "-o", "m", "m.c", "pi32.c"], cwd=tmp_path, check=True)
    out = subprocess.run(["./m"], cwd=tmp_path, check=True, capture_output=True, text=True).stdout.split()
    assert [int(x) for x in out] == [0, 2048, 4095, 250, math.floor(-0.5 + 0.5)]
    assert (
        rendered.context["interface"]["digest"]
        != render(make_plan(realize_controller(design_all(config_from_dict({})), "pi"), 32)).context["interface"]["digest"]
    )


@pytest.mark.slow
@pytest.mark.parametrize("name, word", [("pi", 16), ("zoh_lqg", 32)])
def test_bumpless_start_from_counts_and_a_code(io_design, io_plans, name, word):
    """init_at(r, y counts..., u0 code): the C equals its bit-true model, and the next step
    writes u0's code (within a code)."""
    plan = io_plans[(name, word)]
    b = build(plan)
    st, inp, out = (b.ffi.new(f"{b.prefix}_{x} *") for x in ("state", "in", "out"))
    bt = BitTrue(plan)
    r = plan.formats["r"].to_int(0.3)
    counts = [150] * (len(plan.program.inputs) - 1)
    for u0 in (1000, 2048, 3500):
        want = init_at_ints(plan, init_plan(plan), [r, *counts], u0)
        getattr(b.lib, f"{b.prefix}_init_at")(st, r, *counts, u0)
        assert {s: getattr(st, s) for s in plan.program.states} == want
        for n, v in zip(plan.program.inputs, [r, *counts]):
            setattr(inp, n, v)
        getattr(b.lib, f"{b.prefix}_step")(st, inp, out)
        set_bittrue_state(bt, want)
        assert bt.step_int([r, *counts])[bt.outputs["u"]] == out.u and abs(out.u - u0) <= 1


@pytest.mark.parametrize(
    "io, key",
    [
        ({"adc_bits": 12.5}, "io.adc_bits"),
        ({"dac_bits": 1}, "io.dac_bits"),
        ({"counts_per_unit": 0.0}, "io.counts_per_unit"),
        ({"counts_per_unit": -500.0}, "io.counts_per_unit"),
        ({"counts_per_unit": [500.0, 500.0, 1.0]}, "io.counts_per_unit"),
        ({"dac_min": -5.0}, "io.dac_min"),
        ({"dac_max": 9.0}, "io.dac_max"),
        ({"dac_min": 10.0, "dac_max": 10.0}, "io.dac_min"),
        ({"adc_signed": 1}, "io.adc_signed"),
        ({"dac_gain": 3.0}, "io.dac_gain"),
        ({"dac_bits": None}, "io.dac_bits"),
    ],
)
def test_bad_io_is_one_line_naming_the_key(io, key):
    body = {k: v for k, v in (IO | io).items() if v is not None}
    with pytest.raises(ConfigError, match=re.escape(key)) as e:
        config_from_dict({"io": body})
    assert "\n" not in str(e.value)


@pytest.mark.parametrize(
    "io, key",
    [
        ({"counts_per_unit": 20000.0}, "io.counts_per_unit"),  # the proven y needs more counts than 12 bits
        ({"adc_bits": 16, "adc_signed": False}, "io.adc_bits"),  # 0..65535 does not fit int16
    ],
)
def test_io_the_plan_cannot_meet_exits_2_naming_the_key(tmp_path, capsys, io, key):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[io]\n" + "".join(f"{k} = {str(v).lower()}\n" for k, v in (IO | io).items()))
    assert main(["generate", "--config", str(cfg), "--controller", "pi", "--word", "16", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert key in err and "\n" not in err
    assert not (tmp_path / "out").exists()


def test_per_controller_io_and_unsigned_adc():
    """An io table in a [[controller]] applies to that loop only; an unsigned ADC reads 0 m at
    mid-scale, its zero count entering the sums as one integer constant."""
    io = IO | {"adc_signed": False}
    cfg = config_from_dict(
        {"controller": [{"name": "loop", "kind": "thesis_pi", "io": io}, {"name": "plain", "kind": "thesis_pi"}]}
    )
    d = design_all(cfg)
    a, b = make_plan(realize_controller(d, "loop"), 16), make_plan(realize_controller(d, "plain"), 16)
    assert a.formats["y"].zero == 2048 << 3 and not b.formats["y"].raw
    bt = BitTrue(a)
    assert bt.step_int([0, 2048])[bt.outputs["u"]] == 2048  # y = 0 m at count 2048: u = 0
