"""Hostile input on the surfaces added after the config: campaigns, reports, scenario and
effects files, [[controller]] tables, the Python API, sil --from.

For each: one line naming the file and the field (or the option, or the argument), exit 2
(or the documented exception of the API), no traceback, no hang (the cases that could block
run in a subprocess with a timeout), and a folder of the user's given as --out is left byte
for byte as it was.
"""

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import control
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from ctrlgen import api
from ctrlgen.cli import main
from ctrlgen.codegen.outdir import check_replaceable
from ctrlgen.errors import ConfigError
from ctrlgen.sil.campaign.spec import MAX_RUNS, MAX_VARIANTS, load_campaign
from ctrlgen.sil.effects import effects_from_dict
from ctrlgen.sil.scenario_file import MAX_STEPS, load_scenario_file

ROOT = Path(__file__).resolve().parent.parent
TIMEOUT = 120  # s: every subprocess case ends long before (they are refusals)

SHORT = 't_end = 6.0\n[[reference]]\nkind = "step"\nvalue = 1.0\n[[load]]\nkind = "step"\nt = 3.0\nvalue = -0.1\n'
TINY = 'name = "tiny"\ncontrollers = ["pi"]\nwords = ["float"]\nscenarios = ["short.toml"]\nchunk = 1\n[plants]\ncount = 1\n'
PID = {"kind": "pid", "Kc": 1.0, "Ti": 1.0}


def one_line(err: str, *names: str) -> bool:
    return err.count("\n") == 1 and err.startswith("ctrlgen: error: ") and "Traceback" not in err and all(n in err for n in names)


def cli(capsys, *args) -> tuple[int, str]:
    status = main([str(a) for a in args])
    return status, capsys.readouterr().err


def cli_sub(*args, timeout: float = TIMEOUT) -> tuple[int, str]:
    """The console command in a subprocess (a case that could block cannot hang the suite)."""
    cmd = [sys.executable, "-m", "ctrlgen.cli", *map(str, args)]
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL)
    return res.returncode, res.stderr


def snapshot(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): (p.read_bytes() if p.is_file() else None) for p in sorted(folder.rglob("*"))}


def users_folder(tmp_path: Path, *files: str) -> Path:
    d = tmp_path / "mine"
    for rel in files:
        (d / rel).parent.mkdir(parents=True, exist_ok=True)
        (d / rel).write_bytes(f"the user's {rel}\n".encode())
    return d


@pytest.fixture
def camp(tmp_path):
    """A one-run campaign and its scenario."""
    (tmp_path / "short.toml").write_text(SHORT)
    f = tmp_path / "c.toml"
    f.write_text(TINY)
    return f


def fifo(tmp_path: Path, name: str) -> Path:
    p = tmp_path / name
    os.mkfifo(p)
    return p


# ---------------------------------------------------------------------------------------
# Data loss: nothing of the user's is overwritten


def test_campaign_out_on_a_users_folder_is_refused_and_left_as_it_was(tmp_path, capsys, camp):
    mine = users_folder(tmp_path, "summary.txt", "plots/dist_rho.png")
    before = snapshot(mine)
    status, err = cli(capsys, "campaign", camp, "--out", mine, "--quiet")
    assert status == 2 and one_line(err, "--out", str(mine), "plots (a folder ctrlgen did not write) (and 1 more)"), err
    assert snapshot(mine) == before


@pytest.mark.slow
def test_campaign_folder_edited_summary_is_refused_by_name(tmp_path, capsys, camp):
    out = tmp_path / "out"
    assert cli(capsys, "campaign", camp, "--out", out, "--quiet")[0] == 0
    assert cli(capsys, "campaign", camp, "--out", out, "--quiet")[0] == 0  # its own folder: resumed
    (out / "summary.txt").write_text("my notes\n")
    before = snapshot(out)
    status, err = cli(capsys, "campaign", camp, "--out", out, "--quiet")
    assert status == 2 and one_line(err, "summary.txt", "edited"), err
    assert snapshot(out) == before


def test_report_out_on_a_users_folder_is_refused_before_any_work(tmp_path, capsys):
    mine = users_folder(tmp_path, "index.html")
    before = snapshot(mine)
    t0 = time.perf_counter()
    status, err = cli(capsys, "report", "--out", mine)
    assert status == 2 and one_line(err, "--out", "index.html"), err
    assert snapshot(mine) == before and time.perf_counter() - t0 < 30


def test_run_report_on_a_users_folder_is_refused_before_any_work(tmp_path, capsys):
    mine = users_folder(tmp_path, "summary.txt")
    before = snapshot(mine)
    status, err = cli(capsys, "run", "--report", mine)
    assert status == 2 and one_line(err, "--report", "summary.txt"), err
    assert snapshot(mine) == before


def test_report_folder_written_by_ctrlgen_is_replaceable_unless_edited(tmp_path):
    from ctrlgen.codegen.outdir import sha256_bytes

    site = tmp_path / "site"
    site.mkdir()
    (site / "index.html").write_text("<p>ctrlgen's</p>")
    manifest = {"generator": "ctrlgen 1", "files": {"index.html": sha256_bytes(b"<p>ctrlgen's</p>")}}
    (site / "manifest.json").write_text(json.dumps(manifest))
    check_replaceable(site)  # every entry is ctrlgen's
    (site / "index.html").write_text("<p>edited</p>")
    with pytest.raises(ConfigError, match=r"index\.html \(edited"):
        check_replaceable(site)


@pytest.mark.parametrize(
    "raw, both",
    [
        ({"controller": [{"name": "loop2"} | PID, {"name": "loop2_"} | PID]}, ("loop2", "loop2_", "loop2_16")),
        (
            {"controller": [{"name": "loop"} | PID, {"name": "pid", "kind": "thesis_pid"}], "prefix": {"pid": "LOOP"}},
            ("loop", "pid"),
        ),
        (
            {"controller": [{"name": "pid", "kind": "thesis_pid"}, {"name": "motor"} | PID], "prefix": {"pid": "motor"}},
            ("pid", "motor", "motor16"),
        ),
    ],
    ids=["loop2-loop2_", "prefix-case", "prefix-is-a-name"],
)
def test_colliding_c_names_are_refused_naming_both(tmp_path, capsys, raw, both):
    cfg = tmp_path / "c.toml"
    cfg.write_text(_toml(raw))
    out = tmp_path / "g"
    status, err = cli(capsys, "generate", "--config", cfg, "--out", out)
    assert status == 2 and one_line(err, *both), err
    assert not out.exists()


@pytest.mark.slow
def test_a_failed_campaign_leaves_no_claim(tmp_path, capsys, camp):
    out = tmp_path / "out"
    (tmp_path / "bad.toml").write_text("t_end = -1.0\n")
    camp.write_text(TINY.replace("short.toml", "bad.toml"))
    status, err = cli(capsys, "campaign", camp, "--out", out, "--quiet")
    assert status == 2 and one_line(err, "bad.toml", "t_end"), err
    assert not out.exists()
    camp.write_text(TINY)
    assert cli(capsys, "campaign", camp, "--out", out, "--quiet")[0] == 0


def test_a_campaign_failing_after_it_claimed_the_folder_removes_its_claim(tmp_path, camp, monkeypatch):
    from ctrlgen.sil.campaign import store as campaign

    def boom(*args):
        raise ConfigError("campaign: a worker failed")

    monkeypatch.setattr(campaign, "_pool_run", boom)
    out = tmp_path / "out"
    with pytest.raises(ConfigError):
        campaign.run_campaign(load_campaign(camp), out, 1, progress=False)
    assert not out.exists()
    out.mkdir()  # an empty folder of the user's stays
    with pytest.raises(ConfigError):
        campaign.run_campaign(load_campaign(camp), out, 1, progress=False)
    assert out.is_dir() and not any(out.iterdir())


@pytest.mark.slow
def test_the_claim_of_a_campaign_without_results_is_taken_over(tmp_path, capsys, camp):
    out = tmp_path / "out"
    out.mkdir()
    (out / "campaign.json").write_text(
        json.dumps({"generator": "ctrlgen 0", "name": "x", "digest": "other", "files": {}, "pending": []})
    )
    assert cli(capsys, "campaign", camp, "--out", out, "--quiet")[0] == 0
    assert json.loads((out / "campaign.json").read_text())["digest"] == load_campaign(camp).digest


# ---------------------------------------------------------------------------------------
# Hangs: pipes, huge files and sizes refused before any work


@pytest.mark.slow
def test_a_fifo_scenario_is_refused(tmp_path):
    p = fifo(tmp_path, "s.toml")
    status, err = cli_sub("sil", "--controller", "pi", "--scenario", p)
    assert status == 2 and one_line(err, str(p), "named pipe"), err


@pytest.mark.parametrize("which", ["file", "scenario", "config"])
def test_a_fifo_in_a_campaign_is_refused(tmp_path, which):
    (tmp_path / "short.toml").write_text(SHORT)
    f = tmp_path / "c.toml"
    if which == "file":
        f = fifo(tmp_path, "f.toml")
    elif which == "scenario":
        fifo(tmp_path, "p.toml")
        f.write_text(TINY.replace("short.toml", "p.toml"))
    else:
        fifo(tmp_path, "cfg.toml")
        f.write_text('config = "cfg.toml"\n' + TINY)
    status, err = cli_sub("campaign", f, "--out", tmp_path / "o", "--quiet")
    assert status == 2 and one_line(err, "named pipe"), err
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
@pytest.mark.parametrize("flag", ["--target-json", "--eva-json", "--misra-json", "--config"])
def test_a_fifo_given_to_report_is_refused(tmp_path, flag):
    p = fifo(tmp_path, "x.json")
    status, err = cli_sub("report", "--out", tmp_path / "site", flag, p)
    assert status == 2 and one_line(err, str(p), "named pipe"), err
    assert not (tmp_path / "site").exists()


@pytest.mark.slow
@pytest.mark.parametrize("command", ["generate", "sil", "report"])
def test_a_fifo_manifest_or_summary_is_refused(tmp_path, command):
    d = tmp_path / "g"
    d.mkdir()
    fifo(d, "summary.json" if command == "report" else "manifest.json")
    args = {
        "generate": ["generate", "--out", d, "--controller", "pi", "--word", "16"],
        "sil": ["sil", "--from", d, "--controller", "pi"],
        "report": ["report", "--out", tmp_path / "site", "--campaign", d],
    }[command]
    status, err = cli_sub(*args)
    assert status == 2 and one_line(err, str(d)), err


def test_a_ten_million_row_csv_is_refused_by_its_size(tmp_path):
    p = tmp_path / "big.csv"
    with open(p, "w") as f:
        f.write("r,d,n1,n2\n")
        f.write("1,0,0,0\n" * 10**7)
    t0 = time.perf_counter()
    status, err = cli_sub("sil", "--controller", "pi", "--scenario", p)
    assert status == 2 and one_line(err, str(p), "limit"), err
    assert time.perf_counter() - t0 < 60


def test_more_rows_than_the_limit_are_refused(tmp_path):
    p = tmp_path / "rows.csv"
    p.write_text("r,d,n1,n2\n" + "1,0,0,0\n" * (MAX_STEPS + 1))
    with pytest.raises(ConfigError, match=r"rows .*at most"):
        load_scenario_file(p)


def test_a_scenario_of_the_most_periods_builds_in_bounded_memory(tmp_path):
    p = tmp_path / "long.toml"
    p.write_text(
        't_end = 999.0\n[[load]]\nkind = "ramp"\nt = 1.0\nt_stop = 900.0\nslope = 1e-4\n[[load]]\nkind = "step"\nt = 3.0\nvalue = 0.1\n'
    )
    t0 = time.perf_counter()
    sc = load_scenario_file(p).build(1e-3)
    assert sc.d_table.shape == (999_001,) and time.perf_counter() - t0 < 30
    assert sc.d_table[-1] == pytest.approx(0.1 + 899e-4)
    with pytest.raises(ConfigError, match=r"t_end = 999 s is 1998001 periods of h = 0.0005 s: at most"):
        load_scenario_file(p).build(5e-4)


@pytest.mark.slow
def test_a_campaign_of_a_million_runs_records_its_first_run_soon(tmp_path):
    (tmp_path / "short.toml").write_text(SHORT)
    f = tmp_path / "m.toml"
    f.write_text(TINY.replace("chunk = 1", "chunk = 100").replace("count = 1", f"count = {MAX_VARIANTS}"))
    t0 = time.perf_counter()
    c = load_campaign(f)
    from ctrlgen.sil.campaign.tasks import tasks

    assert c.runs == MAX_VARIANTS + 1 and len(tasks(c)) == 10001 and time.perf_counter() - t0 < 10
    out = tmp_path / "o"
    cmd = [sys.executable, "-m", "ctrlgen.cli", "campaign", str(f), "--out", str(out), "--jobs", "1", "--quiet"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
    res = out / "results.jsonl"
    try:
        deadline = time.time() + TIMEOUT
        while time.time() < deadline and not (res.exists() and res.read_text().count("\n") >= 1):
            time.sleep(0.2)
        assert res.exists() and res.read_text().count("\n") >= 1
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        proc.communicate(timeout=60)


def test_a_ten_billion_variant_grid_is_refused_at_once(tmp_path, capsys):
    f = tmp_path / "g.toml"
    grid = "[" + ", ".join(str(x / 100) for x in range(100)) + "]"
    f.write_text("[plants]\nkind = 'grid'\n" + "".join(f"{k} = {grid}\n" for k in ("k", "m1", "m2", "c1", "c2")))
    t0 = time.perf_counter()
    status, err = cli(capsys, "campaign", f, "--out", tmp_path / "o")
    assert status == 2 and one_line(err, str(f), "plants", "at most"), err
    assert time.perf_counter() - t0 < 10 and not (tmp_path / "o").exists()


def test_too_many_runs_are_refused(tmp_path):
    f = tmp_path / "r.toml"
    f.write_text(f"scenarios = [{', '.join(repr(str(i) + '.toml') for i in range(12))}]\n[plants]\ncount = {MAX_VARIANTS}\n")
    with pytest.raises(ConfigError, match=re.escape(f"at most {MAX_RUNS:.0e}")):
        load_campaign(f)


@pytest.mark.slow
def test_plan_max_error_u_stops_at_the_first_word_that_meets_it(capsys):
    t0 = time.perf_counter()
    assert main(["plan", "--controller", "pi", "--max-error-u", "1e-6", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)["pi"]
    words = [int(w) for w in r["words"]]
    assert words == list(range(12, r["smallest_word"] + 1)) and r["smallest_word"] < 32
    assert time.perf_counter() - t0 < 300


# ---------------------------------------------------------------------------------------
# Tracebacks


FAULTS = [
    ('{sensor = "y1", kind = "stuck", t = -1.0}', "effects.faults[0].t"),
    ('{sensor = "y1", kind = "stuck", t = 5.0, t_stop = 2.0}', "effects.faults[0].t_stop"),
]


@pytest.mark.parametrize("fault, field", FAULTS, ids=["negative-t", "t_stop-before-t"])
def test_bad_fault_times_in_a_scenario(tmp_path, capsys, fault, field):
    p = tmp_path / "s.toml"
    p.write_text(SHORT + f"[effects]\nfaults = [{fault}]\n")
    status, err = cli(capsys, "sil", "--controller", "pi", "--scenario", p)
    assert status == 2 and one_line(err, str(p), field), err


@pytest.mark.parametrize("fault, field", FAULTS, ids=["negative-t", "t_stop-before-t"])
def test_bad_fault_times_in_a_campaign(tmp_path, capsys, camp, fault, field):
    camp.write_text(TINY + f"[effects]\nfaults = [{fault}]\n")
    status, err = cli(capsys, "campaign", camp, "--out", tmp_path / "o")
    assert status == 2 and one_line(err, str(camp), field), err


def test_a_csv_cell_beyond_the_csv_modules_limit(tmp_path, capsys):
    p = tmp_path / "wide.csv"
    p.write_text("r,d,n1,n2\n" + '"' + "1" * 140_000 + '",0,0,0\n0,0,0,0\n')
    status, err = cli(capsys, "sil", "--controller", "pi", "--scenario", p)
    assert status == 2 and one_line(err, str(p), "line 2"), err


def test_a_controller_named_base_is_an_ordinary_name(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(_toml({"controller": [{"name": "base"} | PID]}))
    assert main(["generate", "--config", str(cfg), "--out", str(tmp_path / "g"), "--word", "16"]) == 0
    assert (tmp_path / "g" / "int16" / "base16.c").is_file()


@pytest.mark.parametrize("flag", ["--misra-json", "--eva-json"])
@pytest.mark.parametrize(
    "row, field",
    [({"controller": {"a": 1}}, "rows[0].controller"), ([1, 2], "rows[0]"), ({"controller": ["pi32"]}, "rows[0].controller")],
)
def test_analysis_rows_that_are_tables_or_lists(tmp_path, capsys, flag, row, field):
    p = tmp_path / "a.json"
    p.write_text(json.dumps({"generated": "x", "rows": [row]}))
    status, err = cli(capsys, "report", "--out", tmp_path / "site", flag, p)
    assert status == 2 and one_line(err, flag, str(p), field), err
    assert not (tmp_path / "site").exists()


@pytest.mark.parametrize("command", ["generate", "sil"])
def test_a_manifest_that_is_a_json_list(tmp_path, capsys, command):
    d = tmp_path / "g"
    d.mkdir()
    (d / "manifest.json").write_text("[1, 2]\n")
    args = (
        ["generate", "--out", d, "--word", "16", "--controller", "pi"]
        if command == "generate"
        else ["sil", "--from", d, "--controller", "pi"]
    )
    status, err = cli(capsys, *args)
    assert status == 2 and one_line(err, str(d), "manifest"), err
    assert (d / "manifest.json").read_text() == "[1, 2]\n"


# ---------------------------------------------------------------------------------------
# Unclear messages: huge integers, nesting, devices, memory-sized inputs name the file and field


HUGE = "9" * 400


def _scenario_case(tmp_path, kind):
    p = tmp_path / "s.toml"
    if kind == "huge":
        p.write_text(f"t_end = {HUGE}\n")
        return p, "t_end"
    if kind == "deep":
        p.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
        return p, "nested too deeply"
    if kind == "dev":
        p.symlink_to("/dev/zero")
        return p, "not a regular file"
    p.write_text('t_end = 1e5\n[[load]]\nkind = "ramp"\nt = 0.0\nt_stop = 1e5\nslope = 1e-6\n')  # 3.6e6 periods
    return p, "t_end"


@pytest.mark.parametrize("kind", ["huge", "deep", "dev", "memory"])
def test_odd_scenarios_name_the_file_and_field(tmp_path, capsys, kind):
    p, words = _scenario_case(tmp_path, kind)
    status, err = cli(capsys, "sil", "--controller", "pi", "--scenario", p)
    assert status == 2 and one_line(err, str(p), words) and "numeric failure" not in err, err


def _campaign_case(tmp_path, kind):
    f = tmp_path / "c.toml"
    text = {
        "huge": f"[criteria]\novershoot_max = {HUGE}\n",
        "deep": "name = " + "[" * 5000 + "]" * 5000 + "\n",
        "memory": "[plants]\nkind = 'grid'\n" + "".join(f"{k} = [{', '.join(['0.1'] * 20000)}]\n" for k in ("k", "m1")),
        "effects": f"[effects]\ndelay = {HUGE}\n",
    }.get(kind)
    if text is None:
        f.symlink_to("/dev/zero")
        return f, "not a regular file"
    f.write_text(text)
    return f, {"huge": "criteria.overshoot_max", "deep": "nested too deeply", "memory": "plants", "effects": "effects.delay"}[
        kind
    ]


@pytest.mark.parametrize("kind", ["huge", "deep", "dev", "memory", "effects"])
def test_odd_campaigns_name_the_file_and_field(tmp_path, capsys, kind):
    f, words = _campaign_case(tmp_path, kind)
    status, err = cli(capsys, "campaign", f, "--out", tmp_path / "o")
    assert status == 2 and one_line(err, str(f), words) and "numeric failure" not in err, err
    assert not (tmp_path / "o").exists()


def _report_case(tmp_path, kind):
    p = tmp_path / "t.json"
    if kind == "huge":
        p.write_text('{"rows": [{"controller": "pi32", "instructions": {"mean": ' + "9" * 5000 + "}}]}")
        return p, "too long"
    if kind == "huge-float":
        p.write_text('{"rows": [{"controller": "pi32", "instructions": {"mean": ' + HUGE + "}}]}")
        return p, "rows[0].instructions.mean"
    if kind == "deep":
        p.write_text("[" * 100_000 + "]" * 100_000)
        return p, "nested too deeply"
    if kind == "dev":
        p.symlink_to("/dev/zero")
        return p, "not a regular file"
    p.write_text(json.dumps({"rows": [{"controller": "pi32"}] * 20_000}))
    return p, "at most"


@pytest.mark.parametrize("kind", ["huge", "huge-float", "deep", "dev", "memory"])
def test_odd_report_inputs_name_the_file_and_field(tmp_path, capsys, kind):
    p, words = _report_case(tmp_path, kind)
    status, err = cli(capsys, "report", "--out", tmp_path / "site", "--target-json", p)
    assert status == 2 and one_line(err, "--target-json", str(p), words) and "numeric failure" not in err, err
    assert not (tmp_path / "site").exists()


def test_a_campaign_summary_with_wrong_fields_is_one_line(tmp_path, capsys):
    d = tmp_path / "camp"
    d.mkdir()
    (d / "summary.json").write_text(json.dumps({"groups": {"pi": {"16": {"runs": 1, "pass": {"stable": "yes"}}}}}))
    status, err = cli(capsys, "report", "--out", tmp_path / "site", "--campaign", d)
    assert status == 2 and one_line(err, "--campaign", "groups.pi.16.pass.stable"), err


def test_a_static_gain_statespace_controller_is_refused_as_such(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    k = {"name": "gain", "kind": "statespace", "A": [[0.0]], "B": [[0.0, 0.0, 0.0]], "C": [[0.0]], "D": [[2.0, -2.0, 0.0]]}
    cfg.write_text(_toml({"controller": [k]}))
    status, err = cli(capsys, "plan", "--config", cfg)
    assert status == 2 and one_line(err, "controller.gain.C", "static gain") and "bumpless start" not in err, err


# ---------------------------------------------------------------------------------------
# The Python API checks its arguments at the door


PLANT = control.tf([1.0], [1.0, 1.0, 0.0])
K = control.ss([[1.0]], [[0.01, -0.01]], [[1.0]], [[2.0, -2.0]], 0.01)


@pytest.fixture(scope="module")
def api_design():
    return api.design(api.config_from(PLANT, {"k": K}))


def test_api_tracked_out_of_range():
    with pytest.raises(ValueError, match=r"tracked: must be in 0\.\.0"):
        api.config_from(PLANT, {"k": K}, tracked=11)
    with pytest.raises(TypeError, match="tracked"):
        api.config_from(PLANT, {"k": K}, tracked="0")


def test_api_design_of_a_dict():
    with pytest.raises(TypeError, match="cfg: must be a ctrlgen Config"):
        api.design({})


def test_api_improper_plant_names_the_argument():
    with pytest.raises(ConfigError, match="plant: .*non-proper"):
        api.config_from(control.tf([1.0, 0.0, 0.0], [1.0, 1.0]), {"k": K})
    with pytest.raises(TypeError, match="plant: must be a control"):
        api.config_from([[1.0]], {"k": K})
    with pytest.raises(TypeError, match="controllers"):
        api.config_from(PLANT, [K])


def test_api_generate_into_a_number(api_design):
    with pytest.raises(TypeError, match="out: must be a folder path"):
        api.generate(api_design, 3)


def test_api_plan_names_name_and_word(api_design):
    with pytest.raises(ValueError, match=r"name: 'motor' is not a controller of the design \(known: k\)"):
        api.plan(api_design, "motor", 16)
    with pytest.raises(TypeError, match="word: must be an integer 12..32, got str '16'"):
        api.plan(api_design, "k", "16")
    with pytest.raises(ValueError, match="word: must be in 12..32"):
        api.plan(api_design, "k", 64)
    with pytest.raises(TypeError, match="d: must be a Design"):
        api.plan({}, "k", 16)
    with pytest.raises(TypeError, match="p: must be a Plan"):
        api.to_statespace(None)
    from ctrlgen.sil import api as sil_api

    with pytest.raises(TypeError, match="p: must be a Plan"):
        sil_api.sil(api_design, "k")
    with pytest.raises(TypeError, match="scenario: must be"):
        sil_api.sil(api_design, api.plan(api_design, "k", 16), 3)


# ---------------------------------------------------------------------------------------
# Wrong result accepted


def test_sil_from_a_tree_of_another_config(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[pfoh]\ndac_updates = 4\n")
    out = tmp_path / "g"
    assert main(["generate", "--config", str(cfg), "--out", str(out), "--controller", "pi", "--word", "16"]) == 0
    capsys.readouterr()
    status, err = cli(capsys, "sil", "--from", out, "--controller", "pi", "--word", "16")
    assert status == 2 and one_line(err, "--from", "another config", "pfoh.dac_updates"), err


# ---------------------------------------------------------------------------------------
# Every value of the readers: accepted, or one line naming the field


VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**400), max_value=10**400),
    st.sampled_from([True, "x", [], {}, [1.0], {"a": 1}, -1e-300, 5e-324, 1e300]),
)
SCENARIO_FIELDS = (
    [("reference", "step", k) for k in ("t", "value")]
    + [("load", "ramp", k) for k in ("t", "t_stop", "slope")]
    + [
        ("noise", kind, k)
        for kind, keys in (("sine", ("amplitude", "frequency", "phase")), ("white", ("amplitude", "seed")), ("band", ("cutoff",)))
        for k in keys
    ]
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(field=st.sampled_from(SCENARIO_FIELDS), x=VALUES)
@example(field=("noise", "white", "amplitude"), x=-0.0)  # numpy's uniform(0.0, -0.0) raised
def test_every_scenario_field_validates_or_names_itself(tmp_path, field, x):
    section, kind, key = field
    item = {"kind": kind, "t": 1.0, "value": 1.0, "t_stop": 2.0, "slope": 0.1, "amplitude": 0.1, "frequency": 1.0, "cutoff": 1.0}
    keep = {
        "step": ("kind", "t", "value"),
        "ramp": ("kind", "t", "t_stop", "slope"),
        "sine": ("kind", "t", "amplitude", "frequency"),
        "white": ("kind", "t", "amplitude"),
        "band": ("kind", "t", "amplitude", "cutoff"),
    }[kind]
    item = {k: v for k, v in item.items() if k in keep} | {key: x}
    p = tmp_path / "h.toml"
    p.write_text(_toml({"t_end": 5.0, section: [item]}))
    try:
        spec = load_scenario_file(p)
    except ConfigError as exc:
        assert f"{section}[0]" in str(exc) and "\n" not in str(exc) and str(p) in str(exc)
        return
    sc = spec.build(0.01)
    assert math.isfinite(sc.t_end)


EFFECT_FIELDS = [
    "delay",
    "counts_per_m",
    "mismatch.k",
    "bumpers",
    "faults.t",
    "faults.t_stop",
    "faults.value",
    "faults.amplitude",
    "faults.times",
]


@settings(max_examples=150, deadline=None)
@given(field=st.sampled_from(EFFECT_FIELDS), x=VALUES)
def test_every_effects_field_validates_or_names_itself(field, x):
    raw: dict = {}
    if field.startswith("faults."):
        key = field.split(".")[1]
        raw["faults"] = [{"sensor": "y1", "kind": "spike", "t": 0.0, "times": [1.0]} | {key: [x] if key == "times" else x}]
    elif field == "mismatch.k":
        raw["mismatch"] = {"k": x}
    elif field == "bumpers":
        raw["bumpers"] = [[x, 1.0], [-1.0, 1.0]]
    else:
        raw[field] = x
    try:
        effects_from_dict(raw)
    except ConfigError as exc:
        assert field.split(".")[0] in str(exc) and "\n" not in str(exc)


CAMPAIGN_FIELDS = [
    "chunk",
    "plants.count",
    "plants.seed",
    "plants.spread.k",
    "criteria.overshoot_max",
    "criteria.u_within_limits",
    "grid.k",
]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(field=st.sampled_from(CAMPAIGN_FIELDS), x=VALUES)
def test_every_campaign_field_validates_or_names_itself(tmp_path, field, x):
    if field == "chunk":
        raw = {"chunk": x}
    elif field == "grid.k":
        raw = {"plants": {"kind": "grid", "k": [x]}}
    else:
        parts = field.split(".")
        raw = {parts[0]: {parts[1]: {parts[2]: x}} if len(parts) == 3 else {parts[1]: x}}
    f = tmp_path / "h.toml"
    f.write_text(_toml(raw))
    try:
        load_campaign(f)
    except ConfigError as exc:
        name = field.replace("grid.", "plants.")
        assert name.rsplit(".", 1)[0] in str(exc) and "\n" not in str(exc) and str(f) in str(exc)


CONTROLLER_FIELDS = ["Kc", "Ti", "Td", "N", "beta", "gamma", "Tt", "h", "name"]


@settings(max_examples=150, deadline=None)
@given(field=st.sampled_from(CONTROLLER_FIELDS), x=VALUES)
def test_every_controller_field_validates_or_names_itself(field, x):
    from ctrlgen.config import config_from_dict

    table = {"name": "loop", "kind": "pid", "Kc": 1.0, "Ti": 1.0, "Td": 0.1} | {field: x}
    try:
        config_from_dict({"controller": [table]})
    except ConfigError as exc:
        assert (f"controller.loop.{field}" if field != "name" else "controller[0].name") in str(exc) and "\n" not in str(exc)


# ---------------------------------------------------------------------------------------


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + "}"
    return str(v)


def _toml(raw: dict) -> str:
    """A small TOML writer: top-level scalars, tables, arrays of tables."""
    head, body = [], []
    for k, v in raw.items():
        if isinstance(v, dict):
            body.append(f"[{k}]\n" + "".join(f"{kk} = {_value(x)}\n" for kk, x in v.items()))
        elif isinstance(v, list) and v and all(isinstance(t, dict) for t in v):
            body += [f"[[{k}]]\n" + "".join(f"{kk} = {_value(x)}\n" for kk, x in t.items()) for t in v]
        else:
            head.append(f"{k} = {_value(v)}\n")
    return "".join(head + body)


@pytest.mark.parametrize(
    "lines, field",
    [
        ("pi32.c:12", "rows[0].findings[0].lines"),
        ([["pi32.c", 12]], "rows[0].findings[0].lines[0]"),
        ([{"file": "pi32.c", "line": 0}], "rows[0].findings[0].lines[0].line"),
        ([{"file": "", "line": 3}], "rows[0].findings[0].lines[0].file"),
        ([{"file": "pi32.c", "line": 1e400}], "rows[0].findings[0].lines[0].line"),
    ],
)
def test_misra_finding_lines_are_checked(tmp_path, capsys, lines, field):
    row = {"controller": "pi32", "mandatory": 0, "required": 1, "advisory": 0, "unjustified": 0}
    row["findings"] = [{"rule": "10.8", "category": "required", "justification": "why", "count": 1, "lines": lines}]
    p = tmp_path / "m.json"
    p.write_text(json.dumps({"generated": "x", "rows": [row]}))
    status, err = cli(capsys, "report", "--out", tmp_path / "site", "--misra-json", p)
    assert status == 2 and one_line(err, "--misra-json", str(p), field), err
    assert not (tmp_path / "site").exists()


@pytest.mark.parametrize(
    "lines, field",
    [
        ({"file": "pi32.c"}, "rows[0].alarm_lines"),
        ([{"file": "pi32.c", "line": -4, "text": "x"}], "rows[0].alarm_lines[0].line"),
        ([{"file": "pi32.c", "line": 4, "text": "x" * 600}], "rows[0].alarm_lines[0].text"),
    ],
)
def test_eva_alarm_lines_are_checked(tmp_path, capsys, lines, field):
    row = {"controller": "pi32", "machdep": "x86_32", "alarms": 1, "reached": 1, "statements": 1, "alarm_lines": lines}
    p = tmp_path / "e.json"
    p.write_text(json.dumps({"generated": "x", "rows": [row]}))
    status, err = cli(capsys, "report", "--out", tmp_path / "site", "--eva-json", p)
    assert status == 2 and one_line(err, "--eva-json", str(p), field), err
    assert not (tmp_path / "site").exists()
