"""Plants that are not the two-mass system, from a TOML config alone: design, plan, generate,
compile and SIL at 16 and 32 bits; closed-loop eigenvalues against python-control's."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import control
import lti_examples as ex
import numpy as np
import pytest

from ctrlgen.cli import main
from ctrlgen.config import config_from_dict, load_config
from ctrlgen.design.discrete_pid import pid_coefficients
from ctrlgen.errors import ConfigError
from ctrlgen.pipeline import design_all

CTRLGEN = str(Path(sys.executable).parent / "ctrlgen")
EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SHORT = EXAMPLES / "short_scenario.toml"


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([CTRLGEN, *args], capture_output=True, text=True, timeout=600)


def _match(z1: np.ndarray, z2: np.ndarray) -> float:
    """Largest distance between two eigenvalue sets, paired greedily (same count)."""
    assert len(z1) == len(z2)
    rest, worst = list(z2), 0.0
    for z in z1:
        k = int(np.argmin([abs(z - w) for w in rest]))
        worst = max(worst, abs(z - rest.pop(k)))
    return worst


def _nonzero(z: np.ndarray) -> np.ndarray:
    return np.array([x for x in z if abs(x) > 1e-9])


def test_examples_are_the_python_control_designs():
    for name, make in ex.CONFIGS.items():
        assert (EXAMPLES / name).read_text() == "# written by tests/lti_examples.py (python-control designs)\n" + make()


@pytest.mark.slow
@pytest.mark.parametrize("example", sorted(ex.CONFIGS))
def test_config_alone_through_generate_and_sil(example, tmp_path, capsys):
    cfg = EXAMPLES / example
    out = tmp_path / "gen"
    assert main(["generate", "--config", str(cfg), "--out", str(out)]) == 0
    d = design_all(load_config(cfg))
    (name,) = d.names
    for word in (16, 32):
        assert (out / f"int{word}" / f"{name}{word}.c").is_file()
        capsys.readouterr()
        status = main(["sil", "--config", str(cfg), "--word", str(word), "--from", str(out), "--scenario", str(SHORT), "--json"])
        captured = capsys.readouterr()
        assert status == 0, captured.err
        res = json.loads(captured.out)[name]
        assert res["max_abs_diff_bittrue"] == 0
        assert res["within_bounds"] is True
        assert res["declared_signals"] is True
        assert res["saturations"] == 0
        y = f"y{d.plant.tracked + 1}"
        assert 0.0 < res[f"max_abs_err_{y}"] <= res[f"error_bound_{y}"]


@pytest.mark.slow
def test_closed_loop_eigenvalues_match_python_control():
    r = _run("design", "--config", str(EXAMPLES / "maglev_observer.toml"), "--json")
    assert r.returncode == 0, r.stderr
    ours = np.array([complex(a, b) for a, b in json.loads(r.stdout)["controllers"]["maglev_obs"]["closed_loop_z"]])
    plant, _ = ex.maglev()
    k = ex.maglev_observer()
    z = _statespace_loop(plant, k, 0.01)
    assert _match(ours, z) < 1e-9
    assert max(abs(z)) < 1.0 < max(abs(np.linalg.eigvals(plant.A)))  # open-loop unstable, closed-loop stable
    d = design_all(load_config(EXAMPLES / "three_mass_lqg.toml"))
    from ctrlgen.kinds import closed_loop_poles

    assert _match(closed_loop_poles(d, "mass3_lqg"), _statespace_loop(ex.three_mass(), ex.three_mass_lqg(), 0.02)) < 1e-9


def _statespace_loop(plant, k, h) -> np.ndarray:
    """python-control's closed loop of the sampled plant with a controller [r, y, u_applied] -> u
    (limits inactive: the applied u is u, substituted)."""
    Pd = control.c2d(plant, h, "zoh")
    p = plant.noutputs
    A, B, C, D = (np.asarray(m) for m in (k.A, k.B, k.C, k.D))
    Bu = B[:, p + 1 :]
    Ky = control.ss(A + Bu @ C, (B[:, 1 : p + 1] + Bu @ D[:, 1 : p + 1]), C, D[:, 1 : p + 1], h)
    return control.feedback(Pd, Ky, sign=1).poles()


def test_pid_by_gains_eigenvalues_match_python_control():
    d = design_all(load_config(EXAMPLES / "dc_motor_pid.toml"))
    from ctrlgen.kinds import closed_loop_poles

    g, h = ex.MOTOR_PID, 0.01
    c = pid_coefficients(g["Kc"], g["Ti"], g["Td"], g["N"], g["beta"], 0.0, h, math.sqrt(g["Ti"] * g["Td"]))
    z = control.tf([1.0, 0.0], [1.0], h)
    # u = -(K + bi / (z - 1) + bd (z - 1) / (z - ad)) y  (from y; forward-Euler I, filtered D)
    fb = c.K + c.bi / (z - 1) + c.bd * (z - 1) / (z - c.ad)
    ref = control.feedback(control.c2d(ex.motor(), h, "zoh"), control.ss(fb), sign=-1).poles()
    ours = closed_loop_poles(d, "motor_pid")
    assert _match(_nonzero(ours), _nonzero(ref)) < 1e-9
    assert max(abs(ours)) < 1.0


def test_three_stiff_masses_are_refused_at_16_bits_with_the_reason_then_planned_in_the_schur_basis():
    from ctrlgen import api
    from ctrlgen.errors import PlanError
    from ctrlgen.fixed.plan import make_plan, plan_realizations
    from ctrlgen.pipeline import realize_controller

    plant = ex.three_mass(k=50.0)
    cfg = api.config_from(
        plant,
        {"m": ex.observer_lq(plant, 0.02, 1, 10.0, 0.1, 1.0)},
        tracked=1,
        h=0.02,
        signals=dict(ex.SIGNALS, u_min=-100.0, u_max=100.0),
    )
    d = design_all(cfg)
    reason = r"plan m \(16-bit, direct\): x_1_next: the term A\[1\]\[5\] \* x_5 .* rounds to 0"
    with pytest.raises(PlanError, match=reason):
        plan_realizations(realize_controller(d, "m"), 16)
    # the plan takes the real Schur basis of the controller's A, where its terms fit, and says why
    p16 = make_plan(realize_controller(d, "m"), 16, realization="direct")
    assert re.search(r"state basis: the real Schur form of A .*the plan failed: " + reason, p16.notes[-1])
    best = make_plan(realize_controller(d, "m"), 16)  # direct or delta: the more accurate
    assert (
        best.error_bound["y2"] + best.coefficient_error_bound["y2"] <= p16.error_bound["y2"] + p16.coefficient_error_bound["y2"]
    )
    assert p16.error_bound["y2"] + p16.coefficient_error_bound["y2"] < 0.01  # 0.0093
    # quasi upper triangular: x_i_next reads no x_j with j < i - 1
    targets = [a for a in p16.program.assigns if a.target.startswith("x_")]
    reads = [(int(a.target[2:-5]), int(t.var[2:])) for a in targets for t in a.terms if t.var.startswith("x_")]
    assert len(targets) == 7 and len(reads) > 20 and all(j >= i - 1 for i, j in reads)
    assert make_plan(realize_controller(d, "m"), 32).error_bound["y2"] < 1e-6


# --- bad input ---------------------------------------------------------------------------

PLANT = {"model": "statespace", "A": [[0.0, 1.0], [0.0, -2.0]], "B": [0.0, 4.0], "C": [[1.0, 0.0]]}
PID = {"name": "m", "kind": "pid", "Kc": 3.0, "Ti": 2.0}


@pytest.mark.parametrize(
    "plant, controller, message",
    [
        (PLANT | {"A": [[0.0, 1.0]]}, PID, "config: plant.A must be square, got 1x2"),
        (PLANT | {"B": [1.0]}, PID, "config: plant.B must be 2x1 (A is 2x2), got 1x1"),
        (PLANT | {"C": [[1.0, 0.0, 0.0]]}, PID, "config: plant.C must have 2 columns (A is 2x2), got 1x3"),
        (PLANT | {"tracked": 1}, PID, "config: plant.tracked = 1: C has 1 row(s) (0-based, at most 0)"),
        (PLANT | {"A": [[0.0, math.inf], [0.0, -2.0]]}, PID, "config: plant.A[0][1] = inf: must be in"),
        (PLANT | {"k": 3.0}, PID, 'config: plant.k belongs to plant.model = "two_mass"'),
        ({"A": [[1.0]]}, PID, 'config: plant.A needs plant.model = "statespace"'),
        (
            PLANT,
            PID | {"Kp": 1.0},
            "config: controller.m.Kp is not a known key for kind 'pid' (known: Kc, Ti, Td, N, beta, gamma, Tt, h)",
        ),
        (PLANT, PID | {"name": "Motor"}, "config: controller[0].name must be a C identifier"),
        (
            PLANT,
            {"name": "m", "kind": "statespace", "A": [[0.5]], "B": [[1.0, 1.0]], "C": [[1.0]], "D": [[0.0]]},
            "config: controller.m.D must be 1x2",
        ),
        (
            PLANT,
            {"name": "m", "kind": "zoh_lqg"},
            "config: controller.m.kind = 'zoh_lqg' is designed for plant.model = \"two_mass\" only",
        ),
        (PLANT, PID | {"Kc": -3.0}, "config: controller.m: the closed loop with the plant is unstable"),
    ],
)
def test_bad_matrices_name_the_key(plant, controller, message):
    with pytest.raises(ConfigError) as exc:
        design_all(config_from_dict({"plant": plant, "controller": [controller]}))
    assert str(exc.value).startswith(message)
    assert "\n" not in str(exc.value)


def test_unreachable_unstable_mode_is_named():
    # a second, unstable first-order state that u does not reach
    plant = {"model": "statespace", "A": [[-1.0, 0.0], [0.0, 0.5]], "B": [1.0, 0.0], "C": [[1.0, 1.0]]}
    with pytest.raises(ConfigError, match=r"unstable .*the plant mode z = 1\.014 is not controllable from plant\.B"):
        design_all(config_from_dict({"plant": plant, "controller": [PID]}))
    plant = {"model": "statespace", "A": [[-1.0, 0.0], [0.0, 0.5]], "B": [1.0, 1.0], "C": [[1.0, 0.0]]}
    with pytest.raises(ConfigError, match=r"the plant mode z = 1\.014 is not observable from the tracked output"):
        design_all(config_from_dict({"plant": plant, "controller": [PID]}))


@pytest.mark.slow
def test_cli_bad_matrix_is_one_line_exit_2(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text('[plant]\nmodel = "statespace"\nA = [[0.0, 1.0], [0.0]]\nB = [0.0, 1.0]\nC = [[1.0, 0.0]]\n')
    r = _run("plan", "--config", str(f))
    assert r.returncode == 2
    assert r.stderr == "ctrlgen: error: config: plant.A: rows of different lengths (2, 1)\n"
    assert not r.stdout


def test_statespace_plant_needs_controllers():
    with pytest.raises(ConfigError, match=r'plant.model = "statespace" needs \[\[controller\]\] tables'):
        design_all(config_from_dict({"plant": PLANT}))


def test_zero_coefficients_are_dropped_terms():
    from ctrlgen.fixed.arith import Format, arith_for
    from ctrlgen.fixed.scaling import plan_assign
    from ctrlgen.realization.program import Assign, Term

    fm = {"x": Format(16, 10), "y": Format(16, 12), "t": Format(16, 10)}
    pa = plan_assign(Assign("t", (Term(0.0, "y", "zero"), Term(0.5, "x", "half"))), fm, arith_for(16))
    # 0.5 on the coefficient grid: 2^14 at 2^-15 (the largest F that keeps it in int16)
    assert [(t.var, t.coef, t.frac) for t in pa.terms] == [("x", 16384, 15)]
    assert [(t.var, t.coef) for t in pa.dropped] == [("y", 0)]
    empty = plan_assign(Assign("t", (Term(0.0, "y", "zero"),)), fm, arith_for(16))
    assert (empty.terms, empty.shift) == ((), 0)


@pytest.mark.slow
def test_a_state_of_nothing_compiles_to_zero():
    """A controller state whose next value has no nonzero term: the C assigns 0, bit-exact."""
    from ctrlgen import api
    from ctrlgen.sil.api import sil

    k = ex.maglev_observer()
    A, B, C = np.zeros((4, 4)), np.zeros((4, 3)), np.zeros((1, 4))
    A[:3, :3], B[:3], C[:, :3] = k.A, k.B, k.C
    plant, Bd = ex.maglev()
    cfg = api.config_from(
        plant, {"m": control.ss(A, B, C, np.zeros((1, 3)), k.dt)}, Bd=Bd, signals=dict(ex.SIGNALS, u_min=-100.0, u_max=100.0)
    )
    d = api.design(cfg)
    from ctrlgen.fixed.plan import make_plan
    from ctrlgen.pipeline import realize_controller

    p = make_plan(realize_controller(d, "m"), 16, realization="direct")
    assert p.assign("x_3_next").terms == ()
    res = sil(d, p, str(SHORT))
    assert res.max_abs_diff_bittrue == 0 and res.within_bounds is True


@pytest.mark.slow
def test_thesis_kinds_mix_with_a_pid_by_gains():
    from ctrlgen.codegen.render import render
    from ctrlgen.config import Config
    from ctrlgen.fixed.plan import make_plan
    from ctrlgen.pipeline import realize_controller

    cfg = config_from_dict(
        {
            "controller": [
                {"name": "mypi", "kind": "thesis_pi"},
                {"name": "g", "kind": "pid", "Kc": 2.4, "Ti": 1.0 / 1.28451, "Td": 0.2 / 1.28451},
            ]
        }
    )
    d = design_all(cfg)
    assert d.names == ("mypi", "g")
    ours, thesis = make_plan(realize_controller(d, "mypi"), 16), make_plan(realize_controller(design_all(Config()), "pi"), 16)
    assert [(a.target, a.shift, [t.coef for t in a.terms]) for a in ours.assigns] == [
        (a.target, a.shift, [t.coef for t in a.terms]) for a in thesis.assigns
    ]
    r = render(ours)
    assert set(r.files) == {"mypi16.h", "mypi16.c"}
    assert "PI controller (thesis 3.1)" in r.files["mypi16.h"]
    # the PID by gains: bi = Kc h / Ti, bd = Kc Td / h (N = inf), on the thesis plant's y2
    g = make_plan(realize_controller(d, "g"), 32).program
    terms = {t.source: t.coef for a in g.assigns for t in a.terms}
    assert terms["bi"] == pytest.approx(2.4 * 0.0274 * 1.28451, rel=1e-12)
    assert terms["bd"] == pytest.approx(2.4 * (0.2 / 1.28451) / 0.0274, rel=1e-12)
    assert g.inputs == ("r", "y")


@pytest.mark.parametrize("command", ["robust", "run", "report"])
def test_thesis_only_commands_refuse_other_configs(command, capsys):
    assert main([command, "--config", str(EXAMPLES / "dc_motor_pid.toml")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"ctrlgen: error: {command}: ") and "made for the four thesis controllers" in err
    assert err.count("\n") == 1


def test_round_off_entries_are_taken_as_zero_with_a_note(tmp_path):
    """An entry 1e-12 below its matrix's largest is a basis change's rounding noise: taken as 0
    and named in the header; a small entry of a matrix of small entries is kept."""
    from ctrlgen.codegen.render import render
    from ctrlgen.pipeline import plan_controller

    text = (Path(__file__).resolve().parent.parent / "examples" / "maglev_observer.toml").read_text()
    noisy = text.replace(
        "A = [[0.33092669676829267, 0.010066800127054699, 0.0]", "A = [[0.33092669676829267, 0.010066800127054699, 2.3e-15]"
    )
    assert noisy != text
    f = tmp_path / "c.toml"
    f.write_text(noisy.replace("A = [[0.0, 1.0], [400.0, 0.0]]", "A = [[0.0, 1.0], [400.0, 4e-13]]"))
    d = design_all(load_config(f))
    assert d.controllers["maglev_obs"].params.A[0, 2] == 0.0 and d.plant.A[1, 1] == 0.0
    header = render(plan_controller(d, "maglev_obs", 16)).files["maglev_obs16.h"]
    assert "controller.maglev_obs.A[0][2] = 2.3e-15: below 1e-12 of the matrix's largest entry, taken as 0" in header
    assert "plant.A[1][1] = 4e-13: below 1e-12 of the matrix's largest entry, taken as 0" in header
    assert load_config(f).plant.A[1][1] == 4e-13  # the config keeps what was written
    # a small entry of a matrix of small entries is kept
    from ctrlgen.design.plant import round_off

    kept, notes = round_off([[0.0, 3e-13], [2e-13, -1e-25]], "B")
    assert kept.tolist() == [[0.0, 3e-13], [2e-13, 0.0]] and notes == (
        "B[1][1] = -1e-25: below 1e-12 of the matrix's largest entry, taken as 0 (rounding noise)",
    )
