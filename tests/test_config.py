import math

import pytest

from ctrlgen.cli import main
from ctrlgen.config import Config, config_from_dict, load_config
from ctrlgen.errors import ConfigError


def test_defaults_are_the_thesis_nominal_designs():
    c = Config()
    assert (c.plant.k, c.plant.m1, c.plant.m2, c.plant.c1, c.plant.c2) == (175.0, 2.79, 2.544, 3.12, 3.73)
    assert c.sampling.h == 0.0274
    assert (c.pi.zeta, c.pid.Kc, c.pid.Td_a, c.pid.N) == (0.5, 2.4, 0.2, math.inf)
    assert (c.pid.beta, c.pid.gamma) == (0.0, 0.0)
    assert (c.lqg.Q2c, c.lqg.sigma_v, c.lqg.sigma_e, c.lqg.alpha, c.lqg.beta) == (1.0, 1.0, 1e-5, 2.0, 4.0)
    assert c.lqg.Q1c == tuple(tuple(1.0 if i == j else 0.0 for j in range(4)) for i in range(4))
    assert c.pfoh.estimator_model == "thesis"


def test_max_error_y_reaches_the_plan(tmp_path):
    """[fixed] max_error_y: 1e-6 (m on the thesis plant) by default, carried by each
    controller's spec to the plan's choice of realization."""
    from ctrlgen.pipeline import design_all, realize_controller

    assert Config().fixed.max_error_y == 1e-6
    p = tmp_path / "c.toml"
    p.write_text("[fixed]\nmax_error_y = 2.5e-8\n")
    spec = realize_controller(design_all(load_config(p)), "pid").spec
    assert spec.max_error_y == 2.5e-8
    assert config_from_dict({"fixed": {"max_error_y": 0}}).fixed.max_error_y == 0.0


def test_toml_round_trip(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text('[pid]\nN = inf\nKc = 1.5\n[lqg]\nQ1c = [2, 1, 1, 1]\n[pfoh]\nestimator_model = "rederived"\n')
    c = load_config(p)
    assert math.isinf(c.pid.N) and c.pid.Kc == 1.5
    assert c.lqg.Q1c[0][0] == 2.0 and c.lqg.Q1c[0][1] == 0.0
    assert c.pfoh.estimator_model == "rederived"
    assert config_from_dict({"lqg": {"Q1c": [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}}).lqg == c.lqg


@pytest.mark.parametrize(
    "raw, key",
    [
        ({"plant": {"kk": 1.0}}, "plant.kk"),
        ({"plnt": {"k": 1.0}}, r"\[plnt\]"),
        ({"plant": {"k": "175"}}, "plant.k"),
        ({"plant": {"m1": True}}, "plant.m1"),
        ({"plant": {"m2": 0.0}}, "plant.m2"),
        ({"plant": {"c1": -3.0}}, "plant.c1"),
        ({"plant": {"k": math.inf}}, "plant.k"),
        ({"plant": {"k": math.nan}}, "plant.k"),
        ({"sampling": {"h": 0}}, "sampling.h"),
        ({"pid": {"N": -1.0}}, "pid.N"),
        ({"pid": {"N": math.nan}}, "pid.N"),
        ({"pi": {"beta": -0.5}}, "pi.beta"),
        ({"lqg": {"Q1c": [1, 1, 1]}}, "lqg.Q1c"),
        ({"lqg": {"Q1c": [[1, 2, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}}, "lqg.Q1c"),
        ({"lqg": {"Q1c": [1, -1, 1, 1]}}, r"lqg.Q1c\[1\]"),
        ({"lqg": {"sigma_e": 0}}, "lqg.sigma_e"),
        ({"pfoh": {"estimator_model": "mine"}}, "pfoh.estimator_model"),
        ({"fixed": {"word": 24}}, "fixed.word"),
        ({"fixed": {"max_error_y": -1e-6}}, "fixed.max_error_y"),
        ({"fixed": {"max_error_y": 1e9}}, "fixed.max_error_y"),
        ({"fixed": {"max_error_y": math.nan}}, "fixed.max_error_y"),
        ({"fixed": {"max_error_y": "1e-6"}}, "fixed.max_error_y"),
        ({"signals": {"u_min": 2.0, "u_max": 1.0}}, "signals.u_min"),
        ({"plant": 3}, r"\[plant\]"),
    ],
)
def test_bad_values_name_the_key(raw, key):
    with pytest.raises(ConfigError, match=key) as exc:
        config_from_dict(raw)
    assert "\n" not in str(exc.value)


def test_cli_bad_config_exits_2_with_one_line(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_text("[plant]\nm1 = -2.79\n")
    assert main(["design", "--config", str(p)]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.count("\n") == 1 and "plant.m1" in err


def test_cli_unreadable_and_invalid_toml(tmp_path, capsys):
    assert main(["design", "--config", str(tmp_path / "missing.toml")]) == 2
    p = tmp_path / "broken.toml"
    p.write_text("[plant\nk = 1")
    assert main(["design", "--config", str(p)]) == 2
    err = capsys.readouterr().err
    assert "cannot read" in err and "not valid TOML" in err


def test_cli_non_utf8_config_and_usage_errors_are_one_line(tmp_path, capsys):
    p = tmp_path / "latin1.toml"
    p.write_bytes(b"[plant]\n# m\xe4ss\nk = 175.0\n")
    assert main(["design", "--config", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not UTF-8" in err
    assert main(["plan", "--word", "40"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--word" in err


def test_a_weight_that_leaves_the_rigid_body_free_is_refused(tmp_path, capsys):
    p = tmp_path / "q0.toml"
    p.write_text("[lqg]\nQ1c = [0, 0, 0, 0]\n")
    assert main(["design", "--config", str(p)]) == 2
    assert "lqg.Q1c" in capsys.readouterr().err
