"""Plans made once: from the cache (:mod:`ctrlgen.cache`) when a plan of the same realized
controller and options exists, the missing ones in parallel over the cores.

A plan is a pure function of the realized controller (its spec and programs), the options of
:func:`ctrlgen.fixed.plan.make_plan`, the source of the stages up to the plan, and the
planner's module constants (so that a changed tolerance makes new plans, also when a test
changes one at run time).
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable, Sequence
from typing import Any

from ctrlgen import cache
from ctrlgen.fixed.plan import Plan, make_plan
from ctrlgen.pool import ordered_map
from ctrlgen.realization.spec import Realized

PLAN_CODE = ("ctrlgen", "ctrlgen.design", "ctrlgen.realization", "ctrlgen.fixed")
"""The packages whose source a plan depends on (``ctrlgen``: its top-level modules)."""

_TUNED = ("ctrlgen.fixed", "ctrlgen.realization")


def _constants() -> dict[str, Any]:
    """The planner's module-level constants (UPPER_CASE numbers, strings and tuples), read at
    call time."""
    out: dict[str, Any] = {}
    for pkg in _TUNED:
        for info in sorted(pkgutil.iter_modules(importlib.import_module(pkg).__path__), key=lambda m: m.name):
            mod = importlib.import_module(f"{pkg}.{info.name}")
            for k, v in sorted(vars(mod).items()):
                if k.isupper() and isinstance(v, int | float | str | tuple):
                    out[f"{mod.__name__}.{k}"] = v
    return out


def plan_key(realized: Realized, word: int | None = None, **options: Any) -> str:
    """The cache key of ``make_plan(realized, word, **options)`` (an option given as None is
    its default, and so is the config's word)."""
    given = sorted((k, v) for k, v in options.items() if v is not None)
    return cache.entry_key("plan", PLAN_CODE, realized, word or realized.spec.word, given, _constants())


def cached_plan(realized: Realized, word: int | None = None, **options: Any) -> Plan:
    """:func:`make_plan` of these arguments, computed once (``options``: ``margin_bits``,
    ``realization``, ``max_error_y``)."""
    return cache.cached("plan", plan_key(realized, word, **options), lambda: make_plan(realized, word, **options))


_JOBS: dict[str, Any] = {}
"""The realized controllers the forked workers plan (set before they fork)."""


def _plan_job(job: tuple[str, int | None]) -> Plan:
    return make_plan(_JOBS["realized"][job[0]], job[1], **_JOBS["options"])


def plan_all(
    realized: dict[str, Realized],
    jobs: Sequence[tuple[str, int | None]],
    progress: Callable[[str], None] | None = None,
    **options: Any,
) -> dict[tuple[str, int | None], Plan]:
    """The plan of each (controller, word) of ``jobs`` from its realized controller, in that
    order (``options``: those of :func:`cached_plan`): stored ones from the cache, the others
    made in parallel. ``progress(text)`` hears of each plan that is made."""
    keys = {job: plan_key(realized[job[0]], job[1], **options) for job in jobs}
    plans = {job: cache.load("plan", keys[job]) for job in jobs}
    todo = [job for job in jobs if plans[job] is None]
    _JOBS.clear()
    _JOBS.update(realized=realized, options=options)
    try:
        for i, (job, plan) in enumerate(zip(todo, ordered_map(_plan_job, todo))):
            if progress is not None:
                progress(f"plan {job[0]}{job[1] or ''} ({i + 1}/{len(todo)})")
            cache.store("plan", keys[job], plan)
            plans[job] = plan
    finally:
        _JOBS.clear()
    return {job: plans[job] for job in jobs}
