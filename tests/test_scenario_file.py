"""Scenarios as data: TOML and CSV files, their validation, the library."""

import json

import numpy as np
import pytest

from ctrlgen.cli import main
from ctrlgen.config import Config
from ctrlgen.errors import ConfigError
from ctrlgen.sil.scenario import THESIS
from ctrlgen.sil.scenario_file import builtin_scenario, load_scenario_file, resolve_scenario

H = 0.0274
SIG = Config().signals

THESIS_TOML = """
name = "thesis as data"
t_end = 60.0
[[reference]]
kind = "step"
value = 1.0
[[load]]
kind = "step"
t = 20.0
value = -0.1
[[noise]]
kind = "sine"
t = 40.0
amplitude = 0.01
frequency = 20.0
"""


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_thesis_written_as_toml_is_the_thesis_scenario(tmp_path):
    sc = load_scenario_file(_write(tmp_path, "t.toml", THESIS_TOML)).build(H)
    t = np.arange(int(round(60 / H)) + 1) * H
    assert np.array_equal(sc.r(t), THESIS.r(t))
    assert np.array_equal(sc.d(t), THESIS.d(t)) and sc.events() == THESIS.events()
    assert np.allclose(sc.noise(t, np.arange(len(t))), THESIS.noise(t), atol=1e-15)


def test_ramps_white_and_csv(tmp_path):
    toml = """t_end = 10.0
[[reference]]
kind = "ramp"
t = 1.0
t_stop = 3.0
slope = 0.5
[[load]]
kind = "ramp"
t = 0.0
t_stop = 10.0
slope = 0.01
[[noise]]
kind = "white"
amplitude = 0.002
sensor = "y1"
seed = 4
"""
    sc = load_scenario_file(_write(tmp_path, "r.toml", toml)).build(H)
    t = np.arange(int(round(10 / H)) + 1) * H
    assert np.allclose(sc.r(t), 0.5 * (np.clip(t, 1.0, 3.0) - 1.0), atol=1e-12)
    # the load ramp is held at its mean over each period: 0.01 (kh + h/2)
    assert sc.d(5 * H) == pytest.approx(0.01 * 5.5 * H)
    n = sc.noise(t, np.arange(len(t)))
    assert np.abs(n[:, 0]).max() <= 0.002 and np.abs(n[:, 0]).max() > 0.0019 and not n[:, 1].any()
    csv = "r,d,n1,n2\n" + "".join(f"{k / 10},{-k / 100},0.001,-0.001\n" for k in range(5))
    sc = load_scenario_file(_write(tmp_path, "c.csv", csv)).build(H)
    assert sc.t_end == pytest.approx(4 * H)
    assert sc.r(3 * H) == pytest.approx(0.3) and sc.d(3.5 * H) == pytest.approx(-0.03)
    assert sc.noise(t[:5], np.arange(5))[2].tolist() == [0.001, -0.001]


BAD = [
    ("a.toml", "t_end = 'long'", "t_end"),
    ("b.toml", "t_end = -1.0", "t_end"),
    ("c.toml", "durations = 3", "durations"),
    ("d.toml", "[[reference]]\nkind = 'pulse'", "reference[0].kind"),
    ("e.toml", "[[reference]]\nkind = 'step'", "reference[0].value"),
    ("f.toml", "[[reference]]\nkind = 'step'\nvalue = 'one'", "reference[0].value"),
    ("g.toml", "[[load]]\nkind = 'ramp'\nslope = 1.0", "load[0].t_stop"),
    ("h.toml", "[[load]]\nkind = 'ramp'\nt = 5.0\nt_stop = 2.0\nslope = 1.0", "load[0].t_stop"),
    ("i.toml", "[[noise]]\nkind = 'sine'\namplitude = -0.1\nfrequency = 2.0", "noise[0].amplitude"),
    ("j.toml", "[[noise]]\nkind = 'white'\namplitude = 0.1\nseed = -3", "noise[0].seed"),
    ("k.toml", "[[noise]]\nkind = 'band'\namplitude = 0.1\ncutoff = 0.0", "noise[0].cutoff"),
    ("l.toml", "[[noise]]\nkind = 'white'\namplitude = 0.1\nsensor = 'y3'", "noise[0].sensor"),
    ("m.toml", "[[noise]]\nkind = 'sine'\namplitude = 0.1\nfrequency = nan", "noise[0].frequency"),
    ("n.toml", "[[reference]]\nkind = 'step'\nvalue = 1\ncolour = 'red'", "reference[0].colour"),
    ("o.toml", "t_end = 5.0\n[[load]]\nkind = 'step'\nt = 9.0\nvalue = 1", "load[0].t"),
    ("p.toml", "reference = 3", "reference"),
    ("q.toml", "t_end = = 3", "not valid TOML"),
    ("r.csv", "r,d,n\n1,2,3\n", "header"),
    ("s.csv", "r,d,n1,n2\n1,2,x,0\n0,0,0,0\n", "line 2 column n1"),
    ("t.csv", "r,d,n1,n2\n1,2,3\n0,0,0,0\n", "line 2"),
]


@pytest.mark.parametrize("name, text, field", BAD, ids=[b[0] for b in BAD])
def test_malformed_scenarios_get_one_line_naming_the_field(tmp_path, capsys, name, text, field):
    p = _write(tmp_path, name, text + "\n")
    with pytest.raises(ConfigError) as exc:
        load_scenario_file(p)
    msg = str(exc.value)
    assert field in msg and "\n" not in msg and str(p) in msg
    assert main(["sil", "--controller", "pi", "--scenario", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and field in err and "Traceback" not in err


def test_unknown_scenario_names_the_choices():
    with pytest.raises(ConfigError, match="large_load"):
        resolve_scenario("nope", H, SIG)
    with pytest.raises(ConfigError, match="cannot read"):
        resolve_scenario("/nonexistent/x.toml", H, SIG)


def test_library_scenarios_within_their_promises():
    wn = builtin_scenario("white_noise", H, SIG)
    t = np.arange(int(round(wn.t_end / H)) + 1) * H
    n = wn.noise(t, np.arange(len(t)))
    assert np.abs(n).max() <= SIG.n_max and np.abs(n).max() > 0.99 * SIG.n_max
    big = builtin_scenario("large_load", H, SIG)
    assert big.d(big.t_end) == pytest.approx(-0.8 * min(-SIG.u_min, SIG.u_max))
    sat = builtin_scenario("saturating_step", H, SIG)
    assert sat.r(1.0) == SIG.r_max and sat.r(25.0) == -SIG.r_max


@pytest.mark.slow
def test_toml_and_csv_run_through_ctrlgen_sil(tmp_path, capsys):
    p = _write(tmp_path, "t.toml", THESIS_TOML.replace("60.0", "20.0").replace("t = 40.0", "t = 10.0"))
    assert main(["sil", "--controller", "zoh_lqg", "--word", "16", "--scenario", str(p), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)["zoh_lqg"]
    assert r["scenario"] == "thesis as data" and r["steps"] == 731 and r["max_abs_diff_bittrue"] == 0
    csv = "r,d,n1,n2\n" + "".join(f"1.0,{-0.1 if k > 300 else 0.0},0.0,0.0\n" for k in range(500))
    p = _write(tmp_path, "c.csv", csv)
    assert main(["sil", "--controller", "pi", "--scenario", str(p), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)["pi"]
    assert r["steps"] == 500 and r["within_bounds"] and r["declared_signals"]


@pytest.mark.slow
def test_saturating_step_anti_windup_matches_the_float_controller(tmp_path, capsys):
    """With u limited to +-0.5 the swing drives every controller into its limits; the C's
    anti-windup follows the float controller's within the plan's bounds."""
    cfg = _write(tmp_path, "tight.toml", "[signals]\nu_min = -0.5\nu_max = 0.5\n")
    assert main(["sil", "--config", str(cfg), "--scenario", "saturating_step", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    for name, r in res.items():
        assert r["limit_clamps"] > 0, name
        assert r["within_bounds"] and r["max_abs_diff_bittrue"] == 0, name


@pytest.mark.slow
def test_scenario_effects_run_through_ctrlgen_sil(tmp_path, capsys):
    """A scenario's [effects] table: the C is driven step by step against the plant with its
    bumper, still equal to its bit-true model; the bumper stops mass 2 at 1.2."""
    text = THESIS_TOML.replace("60.0", "12.0").replace("t = 20.0", "t = 8.0").replace("t = 40.0", "t = 10.0")
    p = _write(tmp_path, "b.toml", text + "[effects]\nbumpers = [[-2.0, 2.0], [-2.0, 1.2]]\ndelay = 0.1\n")
    assert main(["sil", "--controller", "pi", "--scenario", str(p), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)["pi"]
    assert r["effects"] == ["bumpers", "delay 0.1 h"] and r["bumper_contacts"] >= 1
    assert r["max_abs_diff_bittrue"] == 0 and r["max_abs_diff_u_float"] < 1e-6
    bad = _write(tmp_path, "e.toml", "[effects]\ndelay = -1.0\n")
    with pytest.raises(ConfigError, match=r"scenario .*e\.toml: effects\.delay"):
        load_scenario_file(bad)
