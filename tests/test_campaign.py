"""Campaigns: the matrix, criteria against independent computations, resume, lock, errors."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ctrlgen.cli import main
from ctrlgen.errors import ConfigError
from ctrlgen.fixed.linear import loop_model
from ctrlgen.pipeline import realize
from ctrlgen.sil.campaign.spec import load_campaign
from ctrlgen.sil.campaign.store import Store
from ctrlgen.sil.effects import PlantEffects

ROOT = Path(__file__).resolve().parent.parent

SHORT = """
t_end = 12.0
[[reference]]
kind = "step"
value = 1.0
[[load]]
kind = "step"
t = 6.0
value = -0.1
"""

SMALL = """
name = "small"
controllers = ["pi", "zoh_lqg"]
words = ["float", 16]
scenarios = ["short.toml"]
chunk = 4
[plants]
count = 8
seed = 7
spread = {k = 0.25, m2 = 0.2}
[criteria]
load_peak_max = 0.3
"""


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    d = tmp_path_factory.mktemp("camp")
    f = d / "small.toml"
    f.write_text(SMALL)
    (d / "short.toml").write_text(SHORT)
    out = d / "out"
    assert main(["campaign", str(f), "--out", str(out), "--jobs", "2", "--quiet"]) == 0
    return f, out


@pytest.mark.slow
@pytest.mark.xdist_group("campaign-small")
def test_campaign_matrix_and_stability_from_eigenvalues(small, nominal):
    f, out = small
    recs = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    assert len(recs) == 2 * 2 * 9 and len({r["id"] for r in recs}) == len(recs)
    c = load_campaign(f)
    variants = c.variants()
    assert variants[0] == {} and set(variants[1]) == {"k", "m2"} and all(abs(v["k"]) <= 0.25 for v in variants[1:])
    for r in recs:
        if r["word"] != "float":
            assert r["pass"]["bittrue"], r["id"]
        # independent: the eigenvalues of the perturbed closed loop (ctrlgen.fixed.linear)
        if r["word"] == "float":
            plant = PlantEffects(mismatch=tuple(variants[r["variant"]].items())).plant(nominal.config.plant)
            rho = max(abs(np.linalg.eigvals(loop_model(realize(nominal, r["controller"]), plant).A)))
            assert r["rho"] == pytest.approx(rho, rel=1e-12)
    nominal16 = [r for r in recs if r["variant"] == 0 and r["word"] == 16]
    assert all(r["pass"]["within_bound"] and r["pass"]["stable"] for r in nominal16)
    s = json.loads((out / "summary.json").read_text())
    for name in ("pi", "zoh_lqg"):
        for word in ("float", "16"):
            mine = [r for r in recs if r["controller"] == name and str(r["word"]) == word]
            frac = sum(r["pass"]["stable"] for r in mine) / len(mine)
            assert s["groups"][name][word]["pass"]["stable"] == frac
    # the ZOH state feedback loses the soft-spring plants (rho > 1), the PI none
    assert s["groups"]["pi"]["16"]["pass"]["stable"] == 1.0
    zoh = [r for r in recs if r["controller"] == "zoh_lqg" and r["word"] == "float"]
    assert any(not r["pass"]["stable"] for r in zoh)
    assert all(variants[r["variant"]]["k"] < 0 for r in zoh if not r["pass"]["stable"])
    assert (out / "plots" / "dist_rho.png").stat().st_size > 0 and any((out / "plots").glob("worst_zoh_lqg_*.png"))


@pytest.mark.slow
@pytest.mark.xdist_group("campaign-small")
def test_rerun_skips_everything_and_a_second_run_is_refused(small, capsys):
    f, out = small
    before = (out / "results.jsonl").read_bytes()
    assert main(["campaign", str(f), "--out", str(out), "--quiet", "--json"]) == 0
    assert (out / "results.jsonl").read_bytes() == before
    s = load_campaign(f)
    store = Store(out, s)  # holds the folder's lock, as a running campaign does
    try:
        capsys.readouterr()
        assert main(["campaign", str(f), "--out", str(out), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert "in use by another running campaign" in err and err.count("\n") == 1
    finally:
        store.close()
    other = f.with_name("other.toml")
    other.write_text(SMALL.replace("seed = 7", "seed = 8"))
    assert main(["campaign", str(other), "--out", str(out), "--quiet"]) == 2
    assert "another campaign" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.xdist_group("campaign-small")
def test_replay_reproduces_the_stored_run(small, capsys):
    f, out = small
    recs = {json.loads(x)["id"]: json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()}
    rid = "zoh_lqg/16/short.toml/00003"
    assert main(["campaign", str(f), "--replay", rid]) == 0
    r = json.loads(capsys.readouterr().out)
    for k in ("rho", "load_peak", "max_error", "peak_u"):
        assert r[k] == pytest.approx(recs[rid][k], rel=1e-9, abs=1e-12), k
    assert r["pass"] == recs[rid]["pass"]
    assert main(["campaign", str(f), "--replay", "zoh_lqg/8/short.toml/00003"]) == 2


KILL = """
name = "kill"
controllers = ["pid"]
words = ["float"]
scenarios = ["short.toml"]
chunk = 1
[plants]
count = 39
seed = 3
"""


@pytest.mark.slow
def test_kill_and_rerun_gives_the_uninterrupted_summary(tmp_path):
    f = tmp_path / "kill.toml"
    f.write_text(KILL)
    (tmp_path / "short.toml").write_text(SHORT)
    cmd = [sys.executable, "-m", "ctrlgen.cli", "campaign", str(f), "--jobs", "1", "--quiet", "--json"]
    full = tmp_path / "full"
    subprocess.run(cmd + ["--out", str(full)], check=True, cwd=ROOT, capture_output=True)
    part = tmp_path / "part"
    proc = subprocess.Popen(
        cmd + ["--out", str(part)], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    res = part / "results.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline and not (res.exists() and res.read_text().count("\n") >= 3):
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    n_before = res.read_text().count("\n")
    assert 2 <= n_before < 40  # interrupted with some, not all, runs done
    with open(res, "a") as fh:  # as if the kill had cut a line in half
        fh.write('{"id": "pid/float/thes')
    subprocess.run(cmd + ["--out", str(part)], check=True, cwd=ROOT, capture_output=True)
    assert (part / "summary.json").read_text() == (full / "summary.json").read_text()
    lines = res.read_text().splitlines()
    assert len(lines) == 40 and len({json.loads(x)["id"] for x in lines}) == 40


@pytest.mark.parametrize(
    "text, field",
    [
        ("controllers = ['lqr']", "controllers"),
        ("words = [8]", "words"),
        ("[plants]\nkind = 'sobol'", "plants.kind"),
        ("[plants]\ncount = -1", "plants.count"),
        ("[plants]\nspread = {q = 0.1}", "plants.spread.q"),
        ("[plants]\nkind = 'grid'\nk = []", "plants.k"),
        ("[criteria]\nfastness = 1", "criteria.fastness"),
        ("[effects]\ndelay = 2.0", "effects.delay"),
        ("chunk = 0", "chunk"),
        ("speed = 1", "speed"),
    ],
)
def test_malformed_campaigns_name_the_field(tmp_path, capsys, text, field):
    f = tmp_path / "bad.toml"
    f.write_text(text + "\n")
    with pytest.raises(ConfigError, match=field.replace("[", r"\[")):
        load_campaign(f)
    assert main(["campaign", str(f), "--out", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists()
    assert capsys.readouterr().err.count("\n") == 1


@pytest.mark.slow
def test_grid_variants(tmp_path):
    f = tmp_path / "g.toml"
    f.write_text("[plants]\nkind = 'grid'\nk = [-0.2, 0.0, 0.2]\nm2 = [-0.1, 0.1]\n")
    v = load_campaign(f).variants()
    assert v[0] == {} and len(v) == 7 and v[1] == {"k": -0.2, "m2": -0.1} and v[6] == {"k": 0.2, "m2": 0.1}


@pytest.mark.slow
def test_ctrl_c_stops_at_once_keeps_the_finished_runs_and_resumes(tmp_path):
    f = tmp_path / "kill.toml"
    f.write_text(KILL)
    (tmp_path / "short.toml").write_text(SHORT)
    out = tmp_path / "o"
    cmd = [sys.executable, "-m", "ctrlgen.cli", "campaign", str(f), "--out", str(out), "--jobs", "2", "--quiet"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
    res = out / "results.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline and not (res.exists() and res.read_text().count("\n") >= 3):
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    done = res.read_text().count("\n")
    if done < 40:  # interrupted before the end (else it finished first: nothing to test)
        assert proc.returncode == 130 and "rerun to resume" in err and err.count("\n") == 1
    assert main(["campaign", str(f), "--out", str(out), "--quiet", "--json"]) == 0
    assert res.read_text().count("\n") == 40


def test_a_campaign_names_the_controllers_of_its_config(tmp_path, capsys):
    config = ROOT / "examples" / "dc_motor_pid.toml"
    f = tmp_path / "c.toml"
    f.write_text(f'config = "{config}"\ncontrollers = ["pi"]\n[plants]\ncount = 0\n')
    assert main(["campaign", str(f), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert "controllers[0] must be one of 'motor_pid', got 'pi'" in capsys.readouterr().err
    f.write_text(f'config = "{config}"\n[plants]\ncount = 0\n')  # default: the config's controllers
    assert main(["campaign", str(f), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith("a state-space plant's campaign is not supported") and "\n" not in err
    assert not (tmp_path / "o").exists()
