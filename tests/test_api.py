"""The Python API: python-control systems in, plan, C and SIL, the quantized controller out."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import control
import lti_examples as ex
import numpy as np
import pytest

import ctrlgen.sil.api
from ctrlgen import api
from ctrlgen.errors import ConfigError
from ctrlgen.fixed.linear import loop_model

ROOT = Path(__file__).resolve().parent.parent
SHORT = str(ROOT / "examples" / "short_scenario.toml")


def _cases():
    h = 0.01
    s = control.tf([1.0, 0.0], [1.0])
    g = ex.MOTOR_PID
    pid = control.c2d(g["Kc"] * (1 + 1 / (g["Ti"] * s) + g["Td"] * s / (1 + g["Td"] / g["N"] * s)), h, "tustin")
    motor_tf = control.tf(ex.motor())
    plant, Bd = ex.maglev()
    maglev_2in = control.ss(plant.A, np.hstack([plant.B, Bd]), plant.C, np.zeros((1, 2)))
    return {
        "motor": (motor_tf, pid, {"h": h}),
        "mass3": (ex.three_mass(), ex.three_mass_lqg(), {"tracked": 1}),
        "maglev": (maglev_2in, ex.maglev_observer(), {}),
    }


CASES = _cases()


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(CASES))
def test_python_control_objects_through_plan_sil_and_back(case):
    plant, ctl, kw = CASES[case]
    cfg = api.config_from(plant, {case: ctl}, signals=dict(ex.SIGNALS, u_min=-100.0, u_max=100.0), **kw)
    d = api.design(cfg)
    p16 = api.plan(d, case, 16)
    res = ctrlgen.sil.api.sil(d, p16, SHORT)
    assert res.max_abs_diff_bittrue == 0
    assert res.within_bounds is True
    # the intersample response of the C run restarts from the harness's plant state each
    # period (replayed open loop, the maglev's unstable pole would blow up rounding drift)
    fixed, ideal = res.traces["fixed"], res.traces["float"]
    assert np.isfinite(fixed.y_fine).all()
    it = d.plant.tracked
    assert np.abs(fixed.y[:, it] - ideal.y[:, it]).max() <= res.bound_tracked_ideal
    p32 = api.plan(d, case, 32)
    k = api.to_statespace(p32)
    assert k.dt == p32.program.h == ctl.dt
    # the quantized controller, closed with the sampled plant by python-control, has the
    # eigenvalues of the plan's quantized loop
    P = control.ss(plant)  # (the conversion the config was made with)
    Pu = control.ss(P.A, np.asarray(P.B)[:, :1], P.C, np.zeros((P.noutputs, 1)))
    Pd = control.c2d(Pu, k.dt, "zoh")
    Ky = control.ss(k.A, np.asarray(k.B)[:, 1:], k.C, np.asarray(k.D)[:, 1:], k.dt)
    z = control.feedback(Pd, Ky, sign=1).poles()
    zq = np.linalg.eigvals(loop_model(p32.quantized_program(), d.plant).A)
    keep = lambda v: np.sort_complex(np.array([x for x in v if abs(x) > 1e-6]))  # noqa: E731
    assert np.allclose(keep(z), keep(zq), atol=1e-8)
    # and its frequency response is the designed controller's to 32-bit precision
    w = np.array([0.1, 1.0, 10.0])
    ref = ctl if ctl.ninputs == k.ninputs else None
    if ref is not None:
        assert np.allclose(k(np.exp(1j * w * k.dt)), ref(np.exp(1j * w * k.dt)), rtol=1e-5, atol=1e-6)


def test_quantized_pid_is_the_integer_coefficients():
    plant, ctl, kw = CASES["motor"]
    d = api.design(api.config_from(plant, {"motor": {"kind": "pid", **ex.MOTOR_PID}}, **kw))
    p = api.plan(d, "motor", 16)
    k = api.to_statespace(p)
    # D from y is -(K + bd) (N finite: D_next feeds v): the real values of the plan's integers
    v = p.assign("v")
    real = {t.source: t.real for t in v.terms}
    dn = {t.source: t.real for t in p.assign("D_next").terms}
    assert k.D[0, 1] == pytest.approx(real["-K"] + dn["-bd"], rel=0, abs=1e-15)
    assert k.D[0, 0] == pytest.approx(real["K*beta"], rel=0, abs=1e-15)


def test_bad_objects_are_refused_by_name():
    plant, ctl, _ = CASES["mass3"]
    with pytest.raises(ConfigError, match=r"controller.m: must be discrete"):
        api.config_from(plant, {"m": control.ss(ctl.A, ctl.B, ctl.C, ctl.D)}, tracked=1)
    with pytest.raises(ConfigError, match=r"plant: must be continuous"):
        api.config_from(control.c2d(plant, 0.02), {"m": ctl})
    with pytest.raises(ConfigError, match=r"config: controller.m.B must be 7x3 .* or 7x4"):
        api.config_from(plant, {"m": control.ss(ctl.A, ctl.B[:, :2], ctl.C, ctl.D[:, :2], 0.02)}, tracked=1)


@pytest.mark.slow
def test_docs_api_example_runs_as_written(tmp_path, monkeypatch, capsys):
    text = (ROOT / "docs" / "any-plant.md").read_text()
    code = re.search(r"<!-- api-example -->\n```python\n(.*?)```", text, re.S).group(1)
    assert len(code.strip().splitlines()) <= 16
    (tmp_path / "examples").mkdir()
    shutil.copy(ROOT / "examples" / "short_scenario.toml", tmp_path / "examples")
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "docs/any-plant.md", "exec"), {})
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "16 0 True" and out[1] == "32 0 True"
    assert sorted(p.name for p in (tmp_path / "motor_c" / "int16").iterdir()) == [
        "CMakeLists.txt",
        "ctrlgen.mk",
        "ctrlgen_acsl.h",
        "ctrlgen_fixed.h",
        "motor16.c",
        "motor16.h",
    ]


def test_generate_takes_a_word_and_a_controller(tmp_path):
    plant, ctl, kw = CASES["maglev"]
    d = api.design(api.config_from(plant, {"maglev": ctl}, signals=dict(ex.SIGNALS, u_min=-100.0, u_max=100.0), **kw))
    name = "maglev"
    files = api.generate(d, tmp_path / "one", word=16, controller=name)
    assert [f for f in files if f.endswith((".c", ".h")) and name in f] == [f"int16/{name}16.c", f"int16/{name}16.h"]
    assert not any(f.startswith("int32/") for f in files)
    with pytest.raises(ValueError, match=r"^word: must be 16 or 32 \(or None: both\), got 24$"):
        api.generate(d, tmp_path / "two", word=24)
    with pytest.raises(ValueError, match=r"^controller: must be one of .*, got 'nope'$"):
        api.generate(d, tmp_path / "two", controller="nope")
    assert not (tmp_path / "two").exists()
