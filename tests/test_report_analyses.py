"""Eva, MISRA and campaign results on the review pages: shown for the C they were computed on,
flagged as stale for any other tree, refused in one line when unreadable."""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

import pytest

from ctrlgen.cli import main

GENERATED = Path(__file__).resolve().parent.parent / "generated"
CAMPAIGN = """
name = "tiny"
controllers = ["pid"]
words = [16]
scenarios = ["short.toml"]
chunk = 3
[plants]
count = 3
seed = 11
spread = {k = 0.2}
[criteria]
load_peak_max = 0.3
"""
SHORT = """
t_end = 8.0
[[reference]]
kind = "step"
value = 1.0
[[load]]
kind = "step"
t = 4.0
value = -0.1
"""


def _digest() -> str:
    return hashlib.sha256((GENERATED / "manifest.json").read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    d = tmp_path_factory.mktemp("analyses")
    (d / "tiny.toml").write_text(CAMPAIGN)
    (d / "short.toml").write_text(SHORT)
    assert main(["campaign", str(d / "tiny.toml"), "--out", str(d / "camp"), "--jobs", "1", "--quiet"]) == 0
    eva = {
        "tool": "frama-c eva",
        "generated": _digest(),
        "ok": True,
        "rows": [
            {
                "controller": "pid16",
                "word": 16,
                "machdep": "x86_16",
                "alarms": 0,
                "reached": 70,
                "statements": 70,
                "broken_copies": {"shift": 1},
            },
            {
                "controller": "pi32",
                "word": 32,
                "machdep": "x86_32",
                "alarms": 2,
                "reached": 40,
                "statements": 41,
                "broken_copies": {"shift": 0},
            },
        ],
    }
    (d / "eva.json").write_text(json.dumps(eva))
    stale = {**eva, "generated": "0" * 64}
    (d / "misra.json").write_text(json.dumps(stale))
    out = d / "site"
    assert (
        main(
            [
                "report",
                "--out",
                str(out),
                "--eva-json",
                str(d / "eva.json"),
                "--misra-json",
                str(d / "misra.json"),
                "--campaign",
                str(d / "camp"),
            ]
        )
        == 0
    )
    return d, out


@pytest.mark.slow
@pytest.mark.xdist_group("report-analyses")
def test_eva_rows_appear_for_their_controllers(site):
    _d, out = site
    pid16 = (out / "pid16.html").read_text()
    assert "<h3>Frama-C Eva</h3>" in pid16 and '<td class="l">x86_16</td><td class="">0</td><td class="">70/70</td>' in pid16
    assert "shift MISSED (0)" in (out / "pi32.html").read_text()
    assert "Eva" not in (out / "zoh_lqg32.html").read_text().split('<h2 id="code">')[0]
    index = (out / "index.html").read_text()
    assert "Eva 0 alarms (1 models)" in index and "Eva 2 alarms" in index
    rows = {r["prefix"]: r for r in json.loads((out / "report.json").read_text())["rows"]}
    assert rows["pid16"]["eva_alarms"] == 0 and rows["pi32"]["eva_alarms"] == 2 and rows["pid32"]["eva_alarms"] is None
    assert all(not k.endswith("_html") for r in rows.values() for k in r)


@pytest.mark.slow
@pytest.mark.xdist_group("report-analyses")
def test_results_about_another_tree_are_stale_not_evidence(site):
    d, out = site
    index = (out / "index.html").read_text()
    assert (
        f"MISRA results {d / 'misra.json'} are about another tree (its manifest digest differs): not shown as evidence" in index
    )
    assert "MISRA required" not in index


@pytest.mark.slow
@pytest.mark.xdist_group("report-analyses")
def test_campaign_pass_fractions_and_plots_are_the_campaigns(site):
    d, out = site
    summary = json.loads((d / "camp" / "summary.json").read_text())
    g = summary["groups"]["pid"]["16"]
    page = (out / "campaign.html").read_text()
    for k, v in g["pass"].items():
        assert f"{100 * v:.1f} %" in page, k
    copied = sorted(p.name for p in (out / "campaign").glob("*.png"))
    assert copied == sorted(p.name for p in (d / "camp" / "plots").glob("*.png")) and copied
    assert all(f'src="campaign/{n}"' in page for n in copied)
    assert f"<h3>Campaign tiny</h3><p>{g['runs']} runs" in (out / "pid16.html").read_text()
    assert 'href="campaign.html"' in (out / "index.html").read_text()


@pytest.mark.slow
def test_unreadable_analysis_is_refused_before_anything_is_written(tmp_path, capsys):
    bad = tmp_path / "eva.json"
    bad.write_text("{not json")
    assert main(["report", "--out", str(tmp_path / "site"), "--eva-json", str(bad)]) == 2
    err = capsys.readouterr().err
    assert re.fullmatch(rf"ctrlgen: error: --eva-json {re.escape(str(bad))}: not a readable JSON file \(.*\)\n", err)
    assert not (tmp_path / "site").exists()
