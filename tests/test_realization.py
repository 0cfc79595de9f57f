import json

import numpy as np
import pytest

from ctrlgen.config import Config
from ctrlgen.design.designs import CONTROLLERS
from ctrlgen.pipeline import design_all, realize
from ctrlgen.realization.program import FloatProgram
from ctrlgen.sil.loop import run_loop
from ctrlgen.sil.scenario import THESIS
from ctrlgen.sil.simulate import float_controller, loop_spec


def _both(d, name):
    spec = loop_spec(d, name)

    def run(ctrl):
        return run_loop(d.plant, ctrl, THESIS, spec.h, measure_both=spec.measure_all, hold=spec.hold, substeps=1)

    return run(FloatProgram(realize(d, name))), run(float_controller(d, name))


@pytest.mark.parametrize("name", CONTROLLERS)
def test_program_equals_design_reference(nominal, name):
    a, b = _both(nominal, name)
    assert np.abs(a.u - b.u).max() < 1e-12
    assert np.abs(a.y - b.y).max() < 1e-12


@pytest.mark.parametrize("name", CONTROLLERS)
def test_program_equals_reference_with_active_limits(name):
    """The limited case too: PI/PID anti-windup, the estimators told the applied u."""
    d = design_all(Config().with_(signals={"u_min": -0.25, "u_max": 0.3}))
    a, b = _both(d, name)
    assert a.u.max() == pytest.approx(0.3)  # the limit engages
    assert np.abs(a.u - b.u).max() < 1e-12
    assert np.abs(a.y - b.y).max() < 1e-12


def test_programs_are_plain_data(nominal):
    for name in CONTROLLERS:
        p = realize(nominal, name)
        j = json.loads(json.dumps(p.to_json()))
        assert j["controller"] == name
        assert all(t["coef"] != 0.0 for a in j["assigns"] for t in a["terms"])
        assert {s + "_next" for s in p.states} <= set(p.temps)


def test_pid_with_filter_keeps_d_as_a_state():
    d = design_all(Config().with_(pid={"N": 10.0, "gamma": 0.5}))
    p = realize(d, "pid")
    assert set(p.states) == {"I", "D", "y_old", "r_old"}
    a, b = _both(d, "pid")
    assert np.abs(a.u - b.u).max() < 1e-12
