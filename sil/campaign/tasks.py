"""The runs of a campaign: one task is one controller on one scenario for a chunk of plant
variants, at every word length of the campaign.

Without plant effects other than the mismatch, the float program runs against all the chunk's
plants at once (ctrlgen.sil.batch) and the C runs in its harness (ctrlgen.sil.compiled.run_c) against each plant,
with the recorded integers replayed through the bit-true model for all plants at once. With
effects (bumpers, encoder, delay, faults) every run goes through ctrlgen.sil.effects step by step.
Metrics are measured at the samples (``ctrlgen sil`` measures them between samples too).
"""

from __future__ import annotations

from dataclasses import replace
from functools import cache

import numpy as np

from ctrlgen.config import load_config
from ctrlgen.errors import ConfigError
from ctrlgen.pipeline import design_all, plan_controller, realize
from ctrlgen.realization.program import FloatProgram
from ctrlgen.sil.batch import LoopRadius, batch_bittrue, batch_float
from ctrlgen.sil.campaign.spec import Campaign
from ctrlgen.sil.effects import CStep, PlantEffects, effects_from_dict, run_effects
from ctrlgen.sil.loop import Trace
from ctrlgen.sil.metrics import scenario_metrics
from ctrlgen.sil.scenario_file import resolve_scenario
from ctrlgen.sil.simulate import loop_spec

_CAMPAIGN: Campaign | None = None


def init_worker(c: Campaign) -> None:
    """Per process: the campaign (designs, plans and builds are made on first use)."""
    global _CAMPAIGN
    _CAMPAIGN = c
    for f in (_design, _plan, _built, _radius, _scenario):
        f.cache_clear()


@cache
def _design():
    return design_all(load_config(_CAMPAIGN.config_path))


@cache
def _plan(name: str, word: int):
    return plan_controller(_design(), name, word)


@cache
def _built(name: str, word: int):
    from ctrlgen.sil.build import build

    return build(_plan(name, word))


@cache
def _radius(name: str, word):
    d = _design()
    p = realize(d, name) if word == "float" else _plan(name, word).quantized_program()
    return LoopRadius(p, d.plant)


@cache
def _scenario(text: str, h: float):
    path = _CAMPAIGN.base / text
    return resolve_scenario(str(path) if text.endswith((".toml", ".csv")) else text, h, _design().config.signals)


def check_campaign(c: Campaign) -> None:
    """What a worker would refuse, refused here before any work: the config, that it designs
    the campaign's controllers, and every scenario at each controller's period."""
    init_worker(c)
    d = _design()
    if not d.plant.thesis:
        raise ConfigError(
            "campaign: config: its plant variants are relative changes of the two-mass plant's k, m1, m2, c1, c2; "
            "a state-space plant's campaign is not supported"
        )
    for name in c.controllers:
        if name not in d.controllers:
            raise ConfigError(f"campaign: controllers: {name} is not a controller of its config (known: {', '.join(d.names)})")
        h = loop_spec(d, name).h
        for sc in c.scenarios:
            try:
                _scenario(sc, h)
            except ConfigError as exc:
                raise ConfigError(f"campaign: scenarios: {exc}") from None


def tasks(c: Campaign) -> list[tuple[str, str, int]]:
    n = c.n_variants
    return [(name, sc, j) for name in c.controllers for sc in c.scenarios for j in range((n + c.chunk - 1) // c.chunk)]


def run_ids(c: Campaign, task: tuple[str, str, int]) -> list[str]:
    name, sc, j = task
    n = c.n_variants
    return [run_id(name, w, sc, i) for i in range(j * c.chunk, min(n, (j + 1) * c.chunk)) for w in c.words]


def run_id(name: str, word, scenario: str, variant: int) -> str:
    return f"{name}/{word}/{scenario}/{variant:05d}"


def run_task(task: tuple[str, str, int]) -> list[dict]:
    """Every run of one task, as JSON-ready records."""
    name, scen, j = task
    c = _CAMPAIGN
    d = _design()
    spec = loop_spec(d, name)
    sc = _scenario(scen, spec.h)
    idx = list(range(j * c.chunk, min(c.n_variants, (j + 1) * c.chunk)))
    rels = [c.variant(i) for i in idx]
    base = effects_from_dict(c.effects)
    plants = [PlantEffects(mismatch=tuple(r.items())).plant(d.config.plant) for r in rels]
    if base.nominal:
        traces = _fast(d, name, sc, plants)
    else:
        traces = _with_effects(d, name, sc, plants, base, rels)
    records = []
    for word in c.words:
        for n, (i, rel, pl) in enumerate(zip(idx, rels, plants)):
            tr = traces[word][n]
            rec = {
                "id": run_id(name, word, scen, i),
                "controller": name,
                "word": word,
                "scenario": scen,
                "variant": i,
                "params": rel,
                "rho": _radius(name, word)(pl),
                "steps": len(tr["t"]),
            }
            rec |= _measure(d, name, word, sc, tr, traces["float"][n], i == 0 and base.nominal)
            rec["pass"] = _criteria(c.criteria, rec)
            records.append(rec)
    return records


def _fast(d, name, sc, plants) -> dict:
    from ctrlgen.sil.compiled import disturbance_effect, run_c

    c = _CAMPAIGN
    spec = loop_spec(d, name)
    K = int(round(sc.t_end / spec.h)) + 1
    t = np.arange(K) * spec.h
    w = np.array([disturbance_effect(pl, spec.h, sc, K) for pl in plants])
    y, u = batch_float(realize(d, name), plants, sc.r(t), sc.noise(t, np.arange(K)), w, spec.measure_all)
    out: dict = {"float": [{"t": t, "y": y[n], "u": u[n]} for n in range(len(plants))]}
    for word in (x for x in c.words if x != "float"):
        plan = _plan(name, word)
        runs = [run_c(_built(name, word), sc, plant=pl) for pl in plants]
        outs, states, sats, clamps = batch_bittrue(plan, np.array([r.ins for r in runs], dtype=np.int64))
        out[word] = [
            {
                "t": t,
                "y": r.y,
                "u": r.u,
                "bittrue_diff": int(max(np.abs(outs[n] - r.outs).max(), np.abs(states[n] - r.states).max(initial=0))),
                "saturations": int(sats[n]),
                "limit_clamps": int(clamps[n]),
            }
            for n, r in enumerate(runs)
        ]
    return out


def _with_effects(d, name, sc, plants, base: PlantEffects, rels) -> dict:
    c = _CAMPAIGN
    spec = loop_spec(d, name)
    out: dict = {w: [] for w in c.words} | {"float": []}
    for rel, pl in zip(rels, plants):
        e = replace(base, mismatch=tuple(rel.items()))
        for word in ("float", *(x for x in c.words if x != "float")):
            ctl = FloatProgram(realize(d, name)) if word == "float" else CStep(_built(name, word))
            tr, _ = run_effects(pl, ctl, sc, spec.h, e, measure_both=spec.measure_all, hold=spec.hold, substeps=1)
            run = {"t": tr.t, "y": tr.y, "u": tr.u}
            if word != "float":
                from ctrlgen.fixed.bittrue import BitTrue

                bt = BitTrue(_plan(name, word))
                run["bittrue_diff"] = ctl.bittrue_diff()
                for ins in ctl.ins:
                    bt.step_int(ins)
                run["saturations"] = sum(bt.saturations.values())
                run["limit_clamps"] = sum(bt.clamps.values())
            out[word].append(run)
    return out


def _measure(d, name, word, sc, tr: dict, ref: dict, nominal: bool) -> dict:
    t, y, u = tr["t"], tr["y"], tr["u"]
    r = sc.r(t)
    s = d.config.signals
    e = np.abs(y[:, 1] - r)
    tail = t >= t[-1] - 5.0
    out = {
        "peak_u": float(np.abs(u).max()),
        "max_error": float(e.max()),
        "final_error": float(e[tail].max()),
        "err_u_vs_float": float(np.abs(u - ref["u"]).max()),
    }
    if sc.r_steps and sc.d_steps and 0.0 < sc.d_steps[0][0] < sc.t_end:
        trace = Trace(t=t, r=r, y=y, y_meas=y, u=u, t_fine=t, y_fine=y, u_fine=u)
        m = scenario_metrics(trace, sc)
        out |= {k: m[k] for k in ("overshoot", "settling_time", "load_peak") if k in m}
    if word == "float":
        out["limit_clamps"] = int(np.count_nonzero((u <= s.u_min) | (u >= s.u_max)))
        return out
    out |= {k: tr[k] for k in ("bittrue_diff", "saturations", "limit_clamps")}
    if nominal:
        plan = _plan(name, word)
        eb, cb = plan.error_bound, plan.coefficient_error_bound
        out["within_bound"] = bool(
            out["err_u_vs_float"] <= eb["u"] + cb["u"] and float(np.abs(y[:, 1] - ref["y"][:, 1]).max()) <= eb["y2"] + cb["y2"]
        )
    return out


def _criteria(crit: dict, rec: dict) -> dict:
    """Pass (True) / fail (False) of each criterion that applies to the run."""
    # stable: the eigenvalues of this plant's closed loop with these coefficients (what the run
    # then does -- limits, saturations -- is what the other criteria judge)
    p = {"stable": bool(rec["rho"] < 1.0)}
    for key, metric in (("overshoot_max", "overshoot"), ("settling_time_max", "settling_time"), ("load_peak_max", "load_peak")):
        if key in crit and metric in rec:
            p[metric] = bool(rec[metric] <= crit[key])
    if crit.get("u_within_limits"):
        p["u_within_limits"] = rec["limit_clamps"] == 0
    if rec["word"] != "float":
        p["no_saturation"] = rec["saturations"] == 0
        p["bittrue"] = rec["bittrue_diff"] == 0
        if "within_bound" in rec:
            p["within_bound"] = rec["within_bound"]
    return p
