"""The plan is the complete hand-off: a plan written out and read back renders the same C and
runs the SIL with no design, config, kind registry or realization at hand."""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import pytest

from ctrlgen.codegen.render import render
from ctrlgen.config import Config, load_config
from ctrlgen.fixed.plan import make_plan
from ctrlgen.fixed.plan_json import plan_to_json
from ctrlgen.pipeline import design_all, realize_controller

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _refuse(*args, **kwargs):
    raise AssertionError("a stage before the plan was consulted")


def _without_earlier_stages(monkeypatch) -> None:
    import ctrlgen.config
    import ctrlgen.design.designs
    import ctrlgen.kinds
    import ctrlgen.pipeline
    import ctrlgen.sil.simulate

    monkeypatch.setattr(ctrlgen.kinds, "KINDS", {})
    for module, names in (
        (ctrlgen.kinds, ("kind_of", "controller_spec", "header_lines", "realize", "design_entries")),
        (ctrlgen.sil.simulate, ("kind_of", "controller_spec", "loop_spec", "float_controller")),
        (ctrlgen.design.designs, ("design_models",)),
        (ctrlgen.config, ("load_config",)),
        (ctrlgen.pipeline, ("design_all", "realize", "realize_controller", "plan_controller", "make_plans")),
    ):
        for name in names:
            monkeypatch.setattr(module, name, _refuse)
    monkeypatch.setattr(ctrlgen.design.designs.Design, "entry", _refuse)


@pytest.mark.slow
@pytest.mark.parametrize(
    "config, name, word",
    [(None, "pfoh_lqg", 16), (EXAMPLES / "maglev_observer.toml", "maglev_obs", 32)],
)
def test_render_and_sil_from_a_plan_read_back(monkeypatch, config, name, word):
    from ctrlgen.sil.build import build
    from ctrlgen.sil.compiled import sil_check
    from ctrlgen.sil.scenario_file import resolve_scenario

    cfg = Config() if config is None else load_config(config)
    d = design_all(cfg)
    plan = make_plan(realize_controller(d, name), word)
    files = render(plan).files
    scenario = resolve_scenario(str(EXAMPLES / "short_scenario.toml"), plan.program.h, cfg.signals)
    blob = pickle.dumps(plan)
    del d, plan

    _without_earlier_stages(monkeypatch)
    back = pickle.loads(blob)
    assert render(back).files == files
    res = sil_check(build(back), scenario)
    assert res.max_abs_diff_bittrue == 0 and res.within_bounds
    # the JSON of the result: u, every plant output, the tracked one against the ideal design
    out = json.loads(json.dumps(res.to_json()))
    p = back.spec.plant.p
    assert {f"max_abs_err_y{i + 1}" for i in range(p)} <= set(out)
    assert out[f"bound_{back.tracked}_ideal"] == back.error_bound[back.tracked] + back.coefficient_error_bound[back.tracked]
    assert out["steps"] == round(scenario.t_end / back.program.h) + 1
    assert out["within_bounds"] is True and "traces" not in out and "_traces" not in out
    assert plan_to_json(back)["bounds"] == {
        "r_max": cfg.signals.r_max,
        "d_max": cfg.signals.d_max,
        "n_max": cfg.signals.n_max,
        "u_min": cfg.signals.u_min,
        "u_max": cfg.signals.u_max,
    }
