"""Hostile input: every key given huge, tiny, special and out-of-range values, CLI misuse,
odd files. Every case must exit 0, or exit 2 with one line naming the key (or the option, or
the path); never a traceback.
"""

import math
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ctrlgen.cli import main
from ctrlgen.config import _RULES, Config, config_from_dict
from ctrlgen.design.designs import CONTROLLERS
from ctrlgen.errors import ConfigError, PlanError
from ctrlgen.fixed.plan import make_plan
from ctrlgen.pipeline import design_all, realize_controller
from ctrlgen.sil.build import STRICT, compilers, write_sources

KEYS = [(s, k) for s, rules in _RULES.items() for k in rules if k != "estimator_model"]

# value classes: the whole float range, subnormals, specials, integers beyond the float range
FLOATS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e300, -1e300, 1e-300, -1e-300, 5e-324, 1e10, 1e-10, 0.0, -0.0, math.inf, -math.inf, math.nan]),
    st.integers(min_value=-(10**400), max_value=10**400),
    st.sampled_from([2**63, 2**64 + 1, 10**309, -(10**309)]),
    st.sampled_from([1e-12, 1e-6, 1e-3, 0.5, 10.0, 1e3, 1e6, -1e-6, -1e6]),  # the edges of the accepted ranges
)


def _toml(value) -> str:
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    return str(value)


def _value(key: str, x) -> str:
    if key == "Q1c":
        return f"[{_toml(x)}, 1, 1, 1]"
    if key == "Q12c":
        return f"[{_toml(x)}, 0, 0, 0]"
    return _toml(x)


def one_line_naming(err: str, name: str) -> bool:
    return err.count("\n") == 1 and err.startswith("ctrlgen: error: ") and name in err


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(key=st.sampled_from(KEYS), x=FLOATS)
def test_every_key_any_number_validates_or_names_the_key(key, x):
    section, name = key
    raw_value = [x, 1, 1, 1] if name == "Q1c" else [x, 0, 0, 0] if name == "Q12c" else x
    try:
        cfg = config_from_dict({section: {name: raw_value}})
    except ConfigError as exc:
        assert f"{section}.{name}" in str(exc) and "\n" not in str(exc)
        return
    value = getattr(getattr(cfg, section), name)
    flat = [v for row in value for v in (row if isinstance(row, tuple) else [row])] if isinstance(value, tuple) else [value]
    assert all(isinstance(v, (int, float)) and (math.isfinite(v) or v == math.inf) for v in flat)


@pytest.mark.slow
@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(key=st.sampled_from(KEYS), x=FLOATS, command=st.sampled_from(["design", "plan", "generate", "sil"]))
def test_commands_exit_0_or_2_naming_the_key(tmp_path_factory, capsys, key, x, command):
    section, name = key
    folder = tmp_path_factory.mktemp("c")
    cfg = folder / "c.toml"
    cfg.write_text(f"[{section}]\n{name} = {_value(name, x)}\n")
    extra = {"plan": ["--controller", "pi"], "generate": ["--out", str(folder / "g")], "sil": ["--controller", "pi"]}.get(
        command, []
    )
    rc = main([command, "--config", str(cfg), *extra])
    err = capsys.readouterr().err
    ok = rc == 0 or (rc == 2 and one_line_naming(err, f"{section}.{name}"))
    # sil: a run outside the bounds exits 1 with its table on stdout, no error
    assert ok or (command == "sil" and rc == 1 and err == ""), (rc, err)


@pytest.mark.parametrize(
    "text, key",
    [
        ("[signals]\nr_max = 1e10\n", "signals.r_max"),
        ("[signals]\nr_max = 1e-10\n", "signals.r_max"),
        ("[signals]\nd_max = 1e300\n", "signals.d_max"),
        ("[signals]\nn_max = 1e300\n", "signals.n_max"),
        ("[lqg]\nalpha = 1e300\n", "lqg.alpha"),
        (
            "[plant]\nk = 100000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000\n",
            "plant.k",
        ),
        ("[pi]\nbeta = 1e-300\n", "pi.beta"),
        ("[fixed]\nmax_error_y = -1e-6\n", "fixed.max_error_y"),
        ("[pfoh]\ndac_updates = " + "9" * 400 + "\n", "pfoh.dac_updates"),
    ],
)
def test_out_of_range_values_state_the_range(tmp_path, capsys, text, key):
    cfg = tmp_path / "c.toml"
    cfg.write_text(text)
    assert main(["design", "--config", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert one_line_naming(err, key) and "must be in [" in err, err


def test_odd_config_files_are_one_line(tmp_path, capsys):
    deep = tmp_path / "deep.toml"
    deep.write_text("[lqg]\nQ1c = " + "[" * 5000 + "]" * 5000 + "\n")
    digits = tmp_path / "digits.toml"
    digits.write_text("[pfoh]\ndac_updates = " + "9" * 5000 + "\n")
    for path, words in [(deep, "nested too deeply"), (digits, "too long"), (Path("/dev/zero"), "not a regular file")]:
        assert main(["design", "--config", str(path)]) == 2
        err = capsys.readouterr().err
        assert one_line_naming(err, str(path)) and words in err, err


@pytest.mark.parametrize("scenario", ["random:²", "random:" + "9" * 5000, "random:18446744073709551616"])
def test_bad_scenarios_are_refused_before_any_work(capsys, scenario):
    assert main(["sil", "--controller", "pi", "--scenario", scenario]) == 2
    err = capsys.readouterr().err
    assert one_line_naming(err, "--scenario") and len(err) < 300


def _compile_strict(d, plan, folder: Path) -> None:
    from ctrlgen.codegen.render import render_harness

    folder.mkdir()
    r = write_sources(plan, folder)
    harness, _ = render_harness(r)
    (folder / "sil_harness.c").write_text(harness)
    for cc in compilers():
        subprocess.run(
            [cc, *STRICT, "-O2", "-c", f"{r.prefix}.c", "-o", f"{r.prefix}.{cc}.o"], cwd=folder, check=True, capture_output=True
        )
    subprocess.run(["gcc", *STRICT, "-O2", "-c", "sil_harness.c", "-o", "h.o"], cwd=folder, check=True, capture_output=True)


def _log_uniform(lo: float, hi: float):
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda e: float(f"{10**e:.3g}"))


SIGNALS = st.fixed_dictionaries(
    {
        "r_max": _log_uniform(1e-6, 1e6),
        "d_max": st.one_of(st.just(0.0), _log_uniform(1e-6, 1e6)),
        "n_max": st.one_of(st.just(0.0), _log_uniform(1e-6, 1e6)),
        "u_min": _log_uniform(1e-6, 1e6).map(lambda x: -x),
        "u_max": _log_uniform(1e-6, 1e6),
    }
)


@pytest.mark.slow
@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(signals=SIGNALS, word=st.sampled_from([16, 32]), margin=st.integers(0, 8), controller=st.sampled_from(CONTROLLERS))
def test_accepted_signals_give_strict_c_or_a_one_line_refusal(tmp_path_factory, signals, word, margin, controller):
    """Every [signals] / [fixed] config that validates gives C (controller and harness) that
    compiles with the strict flags, or a plan refused in one line."""
    d = design_all(Config().with_(signals=signals, fixed={"word": word, "margin_bits": margin}))
    try:
        plan = make_plan(realize_controller(d, controller), word)
    except PlanError as exc:
        assert "\n" not in str(exc)
        return
    _compile_strict(d, plan, tmp_path_factory.mktemp("cc") / "b")


@pytest.mark.slow
@pytest.mark.parametrize(
    "signals, name, q",
    [
        ({"r_max": 1e-6}, "pfoh_lqg", None),  # every use of the feed-forward temporary rounds to 0
        ({"r_max": 1e4, "u_min": -1e6, "u_max": 1e6}, "pi", "Q20.-5"),  # u with -5 fraction bits
    ],
)
def test_edge_signals_that_broke_the_strict_build(tmp_path, signals, name, q):
    d = design_all(Config().with_(signals=signals))
    plan = make_plan(realize_controller(d, name), 16)
    assert q is None or plan.formats[plan.u_var].q == q
    _compile_strict(d, plan, tmp_path / "b")


@pytest.mark.slow
def test_no_traceback_from_the_console_script(tmp_path):
    exe = Path(sys.executable).with_name("ctrlgen")
    if not exe.exists():
        pytest.skip("console script not installed")
    cfg = tmp_path / "c.toml"
    cfg.write_text("[lqg]\nQ1c = " + "[" * 5000 + "]" * 5000 + "\n")
    res = subprocess.run([exe, "design", "--config", str(cfg)], capture_output=True, text=True)
    assert res.returncode == 2 and "Traceback" not in res.stderr and res.stderr.count("\n") == 1
