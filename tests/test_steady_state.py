"""The steady state after the load step against the float design: DC error and limit cycle
apart, and the floor the input quantization sets with exact arithmetic."""

from __future__ import annotations

import numpy as np
import pytest

from ctrlgen.fixed.arith import Format
from ctrlgen.sil.steady import InputQuantizer, deviation, steady_state


def test_deviation_separates_offset_and_cycle():
    class T:
        pass

    ref, tr = T(), T()
    ref.t = np.arange(0.0, 61.0, 0.5)
    ref.y = np.zeros((len(ref.t), 2))
    tr.y = ref.y.copy()
    tr.y[:, 1] = 0.3 + 0.2 * np.sin(ref.t * 3.0)  # an offset of 3 LSB and a cycle of 2 (LSB 0.1)
    d = deviation(tr, ref, 0.1, 1)
    assert d["mean_lsb"] == pytest.approx(3.0, abs=0.05)
    assert d["cycle_lsb"] == pytest.approx(2.0, abs=0.01)
    assert d["max_lsb"] == pytest.approx(5.0, abs=0.01)


def test_input_quantizer_rounds_halves_up():
    seen = []

    class Echo:
        def step(self, r, y):
            seen.append((r, y))
            return 0.0

    InputQuantizer(Echo(), [Format(16, 2), Format(16, 1), Format(16, 1)]).step(0.125, [0.25, -0.25])
    assert seen[0][0] == 0.25 and list(seen[0][1]) == [0.5, 0.0]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["zoh_lqg", "pfoh_lqg"])
def test_state_feedback_16_steady_state_is_a_cycle_not_an_offset(nominal, plans32_16, name):
    """The offset-free 16-bit state feedback: over 50-60 s the mean of y2 - float is within
    0.2 LSB of the y2 input, the rest is a limit cycle; the float design with only its inputs
    rounded already cycles (the floor), by more than 1 LSB for the ZOH loop."""
    s = steady_state(nominal, plans32_16[(name, 16)])
    m, f = s["measured"], s["floor"]
    assert abs(m["mean_lsb"]) < 0.2 and m["cycle_lsb"] > 5.0 * abs(m["mean_lsb"])
    assert abs(f["mean_lsb"]) < 0.2 and f["max_lsb"] > 0.3
    if name == "zoh_lqg":
        assert f["max_lsb"] > 1.0


@pytest.mark.parametrize("name", ["pi", "pid", "zoh_lqg", "pfoh_lqg"])
def test_16_bit_steady_state_within_1_lsb_or_the_floor(nominal, plans32_16, name):
    """Every 16-bit controller is within 1 LSB of the y2 input of the float loop over 50-60 s
    (measured: PI 0.20, PID 0.96, PFOH 0.96, with floors 0.28, 0.60, 0.67), except the ZOH,
    whose floor is above 1 LSB (1.49): it stays within its floor (1.44)."""
    s = steady_state(nominal, plans32_16[(name, 16)])
    m, f = s["measured"], s["floor"]
    if name == "zoh_lqg":
        assert 1.0 < m["max_lsb"] <= f["max_lsb"]
    else:
        assert f["max_lsb"] < 1.0 and m["max_lsb"] <= 1.0


def test_the_floor_follows_the_input_lsb(nominal, plans32_16):
    """Input formats 4 bits finer: the ZOH floor falls with the LSB (below 0.15 of the planned
    LSB) but stays above 1 LSB of its own: the cycle is set by the quantization, whatever the
    format, so no 16-bit input format brings this loop within 1 LSB."""
    plan = plans32_16[("zoh_lqg", 16)]
    fine = steady_state(nominal, plan, finer_bits=4)["floor"]
    assert fine["max_lsb"] > 1.0
    assert fine["max_lsb"] / 16.0 < 0.15


@pytest.mark.slow
def test_32_bit_steady_state_within_1e_6(nominal, plans32_16):
    for name in ("zoh_lqg", "pfoh_lqg"):
        s = steady_state(nominal, plans32_16[(name, 32)])
        assert s["measured"]["max_lsb"] * s["lsb"] < 1e-6
