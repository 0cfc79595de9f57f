"""The campaign summary's plots: the worst failing run of each criterion (the C's before the
float program's), captions with the threshold, one plot per run."""

from __future__ import annotations

from types import SimpleNamespace

from ctrlgen.sil.campaign.summary import summarise


def _campaign(criteria: dict) -> SimpleNamespace:
    return SimpleNamespace(
        name="t",
        digest="d",
        n_variants=3,
        scenarios=("s",),
        controllers=("zoh_lqg", "pid"),
        words=("float", 32),
        criteria=criteria,
    )


def _rec(name: str, word, variant: int, rho: float, load_peak: float, max_error: float) -> dict:
    return {
        "id": f"{name}/{word}/s/{variant:05d}",
        "controller": name,
        "word": word,
        "scenario": "s",
        "variant": variant,
        "params": {"k": 0.1 * variant},
        "rho": rho,
        "load_peak": load_peak,
        "max_error": max_error,
        "pass": {"stable": rho < 1, "load_peak": load_peak <= 0.3},
    }


def test_the_worst_failing_run_of_each_criterion_is_plotted_and_captioned():
    recs = [
        _rec("zoh_lqg", "float", 0, 0.9, 0.1, 0.5),
        _rec("zoh_lqg", "float", 1, 1.02, 0.2, 0.4),  # float fails 'stable' too
        _rec("zoh_lqg", 32, 0, 0.9, 0.1, 2.0),  # the largest |y2 - r|, but passes
        _rec("zoh_lqg", 32, 1, 1.01, 0.2, 0.3),
        _rec("zoh_lqg", 32, 2, 1.05, 0.5, 0.2),  # the worst failing run: rho 1.05, and load_peak
        _rec("pid", "float", 0, 0.8, 0.1, 0.1),
        _rec("pid", 32, 0, 0.8, 0.1, 0.7),
        _rec("pid", 32, 1, 0.8, 0.2, 0.9),
    ]
    s = summarise(_campaign({"load_peak_max": 0.3}), recs)
    plots = {p["file"]: p for p in s["plots"]}
    assert list(plots) == ["plots/worst_zoh_lqg_32_s_00002.png", "plots/worst_pid_32_s_00001.png"]
    z = plots["plots/worst_zoh_lqg_32_s_00002.png"]
    assert z["criteria"] == ["load_peak", "stable"] and z["run"] == {
        "id": "zoh_lqg/32/s/00002",
        "controller": "zoh_lqg",
        "word": 32,
        "scenario": "s",
        "variant": 2,
    }
    assert z["caption"] == (
        "zoh_lqg: the worst of the 1 of 3 runs of the 32-bit C that fail 'load_peak' (load_peak <= 0.3): run zoh_lqg/32/s/00002, "
        "load_peak 0.5 (k +20.0%); the worst of the 2 of 3 runs of the 32-bit C that fail 'stable' (rho < 1): run zoh_lqg/32/s/00002, "
        "rho 1.05 (k +20.0%); also failing 'stable': float"
    )
    assert (
        plots["plots/worst_pid_32_s_00001.png"]["caption"]
        == "pid: no run fails; the run of largest |y2 - r|, pid/32/s/00001 (0.9)"
    )


def test_a_failure_of_the_float_program_alone_plots_its_run():
    recs = [_rec("zoh_lqg", "float", 0, 1.1, 0.1, 0.5), _rec("zoh_lqg", 32, 0, 0.9, 0.1, 0.5)]
    c = _campaign({})
    c.controllers = ("zoh_lqg",)
    s = summarise(c, recs)
    assert [p["file"] for p in s["plots"]] == ["plots/worst_zoh_lqg_float_s_00000.png"]
    assert "runs of the float program that fail 'stable' (rho < 1)" in s["plots"][0]["caption"]


def test_campaign_page_cells_line_up_with_their_headers_for_float_rows():
    import re

    from ctrlgen.sil.review.campaign_page import campaign_page

    c = {
        "name": "mc",
        "runs": 6,
        "variants": 2,
        "scenarios": ["s"],
        "criteria": {"load_peak_max": 0.3},
        "groups": {
            "zoh_lqg": {
                "float": {"runs": 3, "pass": {"load_peak": 1.0, "stable": 2 / 3}, "fail_count": {"load_peak": 0, "stable": 1}},
                "32": {
                    "runs": 3,
                    "pass": {"bittrue": 1.0, "load_peak": 1.0, "stable": 2 / 3, "within_bound": 1.0},
                    "fail_count": {"bittrue": 0, "load_peak": 0, "stable": 1, "within_bound": 0},
                },
            }
        },
        "plots": [{"file": "plots/worst_zoh_lqg_32_s_00001.png", "caption": "zoh_lqg: the worst of the 1 of 3 runs ..."}],
    }
    html = campaign_page(c, ["campaign/dist_rho.png", "campaign/worst_zoh_lqg_32_s_00001.png"])
    rows = [re.findall(r"<t[hd][^>]*>(.*?)</t[hd]>", r) for r in re.findall(r"<tr>(.*?)</tr>", html)]
    head, fl, c32 = rows
    assert head == ["controller", "word", "runs", "bittrue", "load_peak", "stable", "within_bound"]
    assert len(fl) == len(c32) == len(head)
    cell = dict(zip(head, fl))
    assert cell["word"] == "float" and "—" in cell["bittrue"] and "—" in cell["within_bound"]
    assert cell["load_peak"] == "100.0 %" and cell["stable"] == '<span class="bad">66.7 % (1 failing)</span>'
    assert "peak |y2 - r| after the load at most 0.3" in html
    assert html.index("worst_zoh_lqg") < html.index("dist_rho")  # the failing run first
    assert "<figcaption>zoh_lqg: the worst of the 1 of 3 runs ...</figcaption>" in html
