"""The example firmware on the Cortex-M4 in QEMU: SysTick calls step every h, a second timer
writes the DAC M times a period, against the plant model compiled in; what it prints is the
SIL run of the same controller, bit for bit, for every controller. The same on the ATmega328P
under simavr, with its IEEE binary64 arithmetic checked against the host's double."""

import re
import shutil
import subprocess

import pytest

from ctrlgen.codegen.templates import static_bytes, static_text
from ctrlgen.design.designs import CONTROLLERS
from ctrlgen.sil.compiled import run_c
from ctrlgen.sil.scenario import THESIS, Scenario
from ctrlgen.sil.target import firmware_avr as avr
from ctrlgen.sil.target.firmware import TARGET, example, expected_lines, hold_of, render_example, run_example
from ctrlgen.sil.target.toolchain import GENERATED, TargetError

JOBS = [(n, w) for w in (32, 16) for n in CONTROLLERS]


def test_example_source_has_the_two_interrupts(nominal, plans32_16):
    src = render_example(example(nominal, plans32_16[("pfoh_lqg", 16)]))
    assert "void systick_handler(void)" in src and "void timer0_handler(void)" in src
    assert "pfoh_lqg16_ramp(&out, (uint16_t)j)" in src and "pfoh_lqg16_step(&ctrl, &in, &out);" in src
    zoh = render_example(example(nominal, plans32_16[("pi", 32)]))
    assert "_ramp(" not in zoh and "G_START[i] * v" in zoh


@pytest.mark.slow
@pytest.mark.parametrize("job", JOBS, ids=lambda j: f"{j[0]}{j[1]}")
def test_firmware_prints_the_sil_trajectory(job, built, nominal):
    reason = TARGET.skip_reason(emulate=True)
    if reason:
        pytest.skip(reason)
    b = built[job]
    plan = b.plan
    run = run_c(b, THESIS, hold=hold_of(plan))
    got = run_example(example(nominal, plan), GENERATED / f"int{plan.word}")
    want = expected_lines(run)
    assert len(want) == 2191 + 2
    assert got == want  # every input and output integer of all 2191 steps, and no missed DAC update


# --------------------------------------------------------------------------- the ATmega328P example

# a load step and a reference step inside periods (36 and 54), 59 samples
SHORT = Scenario(t_end=1.6, r_steps=((0.0, 1.0), (1.5, 0.5)), d_steps=((1.0, -0.1),), noise_amp=0.0, name="short quiet")


def _f64_check(tmp_path, header: str, n: int) -> tuple[int, int]:
    """Build the host check of f64.h with gcc and run it on n rounds; (operations, mismatches)."""
    if shutil.which("gcc") is None:
        pytest.skip("gcc not available")
    (tmp_path / "f64.h").write_text(header)
    (tmp_path / "f64_check.c").write_bytes(static_bytes("f64_check.c"))
    strict = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Wconversion", "-Werror", "-O2"]
    subprocess.run(["gcc", *strict, "f64_check.c", "-o", "f64_check", "-lm"], cwd=tmp_path, check=True)
    res = subprocess.run(["./f64_check", str(n), "12345"], cwd=tmp_path, capture_output=True, text=True)
    ops, bad = re.search(r"ops (\d+) mismatches (\d+)", res.stdout).groups()
    assert (res.returncode == 0) == (bad == "0")
    return int(ops), int(bad)


@pytest.mark.slow
def test_f64_equals_the_host_double(tmp_path):
    """add, mul, int32 conversion and sil_to_q of f64.h against x86-64 doubles, bit for bit:
    random patterns, close exponents, under/overflowing products, ties, every edge pair."""
    ops, bad = _f64_check(tmp_path, static_text("f64.h"), 250_000)
    assert ops == 2 * (22 * 22 + 3 * 22) + 3 + 20 * 250_000  # 5,001,103 operations
    assert bad == 0


@pytest.mark.slow
@pytest.mark.parametrize(
    "old, new",
    [
        ("if (round_bits == 0x200u)", "if (round_bits == 0x201u)"),  # ties away from even
        ("shift = ea; /* a subnormal result */", "shift = 0;"),  # subnormal difference unscaled
        ("return 0u; /* x - x", "return F64_SIGN; /* x - x"),  # x - x = -0
    ],
)
def test_f64_check_finds_a_wrong_rounding(tmp_path, old, new):
    header = static_text("f64.h")
    assert old in header
    assert _f64_check(tmp_path, header.replace(old, new), 50_000)[1] > 0


def test_avr_example_source(nominal, plans32_16):
    src = avr.render_avr_example(nominal, plans32_16[("pfoh_lqg", 16)])
    assert "ISR(TIMER1_COMPA_vect)" in src and "ISR(TIMER2_COMPA_vect)" in src
    assert "pfoh_lqg16_ramp(&out, (uint16_t)j)" in src and "OCR1A = 54799u;" in src  # 0.0274 s x 16 MHz / 8
    assert "OCR2A = 213u;" in src and "TCCR2B = 6u; /* clk/256 */" in src  # h/8 = 214 x 256 clocks
    # the load -0.1 from sample 730 on; its step at 20 s lies inside period 729 (20 / 0.0274 = 729.9)
    assert "{ 730u, UINT64_C(0xBFB999999999999A) /* -0.1 */ }," in src
    assert re.search(r"static const inside_t W_INSIDE\[\] PROGMEM = \{\n    \{ 729u, ", src)
    pi = avr.render_avr_example(nominal, plans32_16[("pi", 32)])
    assert "ISR(TIMER2_COMPA_vect)" not in pi and "dac[0] = out.u;" in pi


def test_avr_example_refuses_measurement_noise(nominal, plans32_16):
    with pytest.raises(TargetError, match="without measurement noise"):
        avr.render_avr_example(nominal, plans32_16[("pi", 32)], THESIS)


@pytest.mark.slow
@pytest.mark.parametrize("job", JOBS, ids=lambda j: f"{j[0]}{j[1]}")
def test_avr_firmware_prints_the_sil_trajectory(job, built, nominal):
    reason = avr.TARGET.skip_reason(emulate=True)
    if reason:
        pytest.skip(reason)
    b = built[job]
    plan = b.plan
    got = avr.run_avr_example(nominal, plan, GENERATED / f"int{plan.word}", SHORT)
    want = expected_lines(run_c(b, SHORT, hold=hold_of(plan)))
    assert len(want) == 59 + 2
    assert got.lines == want  # every input and output integer, no missed sample or DAC slot
    assert got.fits and 0 < got.stack < 1024
    assert 0 < got.step_cycles <= got.isr_cycles < got.plant_cycles < 438_400  # inputs ready before the next sample


def test_firmware_command_refuses_bad_input(capsys):
    from ctrlgen.sil.target.examples import main

    assert main(["--mcu", "atmega8"]) == 2
    assert main(["--mcu", "atmega328p", "pi64"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("firmware: --mcu 'atmega8': must be one of cortex-m4, atmega328p")
    assert err[1].startswith("firmware: 'pi64': not a controller (pfoh_lqg16, pfoh_lqg32, pi16")
    assert len(err) == 2  # one line each, no traceback


@pytest.mark.slow
@pytest.mark.target
@pytest.mark.parametrize("example_file, name", [("dc_motor_pid.toml", "motor_pid"), ("maglev_observer.toml", "maglev_obs")])
def test_a_plant_of_ones_own_runs_on_the_m4_as_in_the_sil(example_file, name, tmp_path):
    """The example firmware of a plant of one's own: its states and outputs compiled in, its
    default scenario (the loop's own), bit for bit the SIL run."""
    from ctrlgen.codegen.generate import write_tree
    from ctrlgen.config import load_config
    from ctrlgen.pipeline import design_all, generate_files, plan_controller
    from ctrlgen.sil.build import build
    from ctrlgen.sil.scenario import scenario_for

    reason = TARGET.skip_reason(emulate=True)
    if reason:
        pytest.skip(reason)
    d = design_all(load_config(GENERATED.parent / "examples" / example_file))
    write_tree(generate_files(d.config, d, controllers=[name], words=[16])[0], tmp_path / "gen")
    plan = plan_controller(d, name, 16)
    ex = example(d, plan)
    source = render_example(ex)
    assert f"#define N_X {d.plant.n}u" in source and f"#define N_Y {d.plant.p}u" in source
    run = run_c(build(plan, source_dir=tmp_path / "gen" / "int16"), scenario_for(plan), hold=hold_of(plan))
    assert run_example(ex, tmp_path / "gen" / "int16") == expected_lines(run) and len(run.ins) == ex.steps > 200
