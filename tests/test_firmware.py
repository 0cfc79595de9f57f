"""The example firmware on the Cortex-M4 in QEMU: SysTick calls step every h, a second timer
writes the DAC M times a period, against the plant model compiled in; what it prints is the
SIL run of the same controller, bit for bit, for every controller."""

import pytest
from ctrlgen.design.designs import CONTROLLERS
from ctrlgen.sil.firmware import TARGET, example, expected_lines, hold_of, render_example, run_example
from ctrlgen.sil.scenario import THESIS
from ctrlgen.sil.sil import run_c
from ctrlgen.sil.target_toolchain import GENERATED

JOBS = [(n, w) for w in (32, 16) for n in CONTROLLERS]


def test_example_source_has_the_two_interrupts(nominal, plans32_16):
    src = render_example(example(nominal, plans32_16[("pfoh_lqg", 16)]))
    assert "void systick_handler(void)" in src and "void timer0_handler(void)" in src
    assert "pfoh_lqg16_ramp(&out, (uint16_t)j)" in src and "pfoh_lqg16_step(&ctrl, &in, &out);" in src
    zoh = render_example(example(nominal, plans32_16[("pi", 32)]))
    assert "_ramp(" not in zoh and "G_START[i] * v" in zoh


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
