"""The pipeline, once for every caller (the command line, the Python API, the main job, the
tests): config -> design -> realization -> plan -> C, each step a function of the one before.

The registry (:mod:`ctrlgen.kinds`) answers for each controller's kind, from above: the
stages below it are given what they need. The SIL steps (build and run the C against the
plant) follow in :mod:`ctrlgen.sil`, which takes the plans made here.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from ctrlgen.codegen.generate import WORD_DIRS, tree_files
from ctrlgen.config import Config
from ctrlgen.design.designs import Design, design_models
from ctrlgen.design.designs import design_to_json as models_to_json
from ctrlgen.errors import DesignError, numeric_stage
from ctrlgen.fixed.plan import Plan, make_plan
from ctrlgen.fixed.plans import plan_all
from ctrlgen.kinds import controller_spec, controllers_to_json, design_entries, realize
from ctrlgen.realization.program import realizations_for
from ctrlgen.realization.spec import Realized

__all__ = ["design_all", "design_to_json", "generate_files", "make_plans", "plan_controller", "realize", "realize_controller"]


@numeric_stage("design", DesignError)
def design_all(cfg: Config) -> Design:
    """Run every design of ``cfg``: the thesis designs on the two-mass plant, and the
    controllers of the [[controller]] tables (default: the four thesis controllers)."""
    return design_entries(design_models(cfg))


def design_to_json(d: Design) -> dict[str, Any]:
    """The designs as plain values, with each [[controller]]'s kind, period and closed loop."""
    out = models_to_json(d)
    return out | {"controllers": controllers_to_json(d)} if d.config.controllers else out


def realize_controller(d: Design, name: str) -> Realized:
    """Controller ``name`` of design ``d`` realized in every realization that applies to its
    plant, with its spec."""
    available = realizations_for(d, name)
    programs = {n: realize(d, name, n) for n in available if n != "difference+feedback"}
    return Realized(spec=controller_spec(d, name), realizations=available, programs=programs)


def plan_controller(d: Design, name: str, word: int | None = None, **options: Any) -> Plan:
    """The plan of controller ``name`` of ``d`` at ``word`` bits (default: the config's)."""
    return make_plan(realize_controller(d, name), word, **options)


def make_plans(
    d: Design, jobs: Sequence[tuple[str, int | None]], progress: Callable[[str], None] | None = None, **options: Any
) -> dict[tuple[str, int | None], Plan]:
    """The plan of each (controller, word) of ``jobs``: stored ones from the cache, the others
    made in parallel (:func:`ctrlgen.fixed.plans.plan_all`)."""
    return plan_all({name: realize_controller(d, name) for name, _ in jobs}, jobs, progress, **options)


def generate_files(
    cfg: Config,
    design: Design | None = None,
    plans: dict | None = None,
    progress=None,
    controllers: Sequence[str] | None = None,
    words: Sequence[int] | None = None,
) -> tuple[dict[str, str], dict[tuple[str, int], Plan]]:
    """All files of the generated tree (relative path -> text) and the plans they came from:
    every controller at both word lengths, or only ``controllers`` at ``words``. The missing
    plans come from :func:`make_plans`; ``progress(text)``, if given, hears of each one made."""
    d = design or design_all(cfg)
    plans = dict(plans or {})
    names = list(controllers or d.names)
    picked = list(words or WORD_DIRS)
    missing = [(name, word) for word in picked for name in names if (name, word) not in plans]
    plans |= make_plans(d, missing, progress)
    return tree_files(cfg, plans, names, picked), plans
