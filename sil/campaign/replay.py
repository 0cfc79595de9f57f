"""Replay one run of a campaign by its id (``ctrlgen campaign FILE --replay ID``): the same
controller, word, scenario and plant variant, recomputed alone (so its numbers agree with the
stored record to rounding), and optionally its trajectories beside the float run's."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from ctrlgen.errors import ConfigError
from ctrlgen.sil.campaign import tasks as cr
from ctrlgen.sil.campaign.spec import Campaign, params_text
from ctrlgen.validate import show


def parse_id(c: Campaign, run: str) -> tuple[str, object, str, int]:
    parts = run.split("/")
    if len(parts) != 4 or not (parts[3].isascii() and parts[3].isdigit() and len(parts[3]) <= 12):
        raise ConfigError(f"--replay: {show(run)} is not a run id (controller/word/scenario/variant, e.g. pid/16/thesis/00042)")
    name, word, scen, i = parts[0], parts[1], parts[2], int(parts[3])
    word = word if word == "float" else int(word) if word.isdigit() else word
    if name not in c.controllers or word not in c.words or scen not in c.scenarios or i >= c.n_variants:
        raise ConfigError(f"--replay: {run!r} is not a run of campaign {c.name!r}")
    return name, word, scen, i


def replay(c: Campaign, run: str, plot: Path | None = None) -> dict:
    name, word, scen, i = parse_id(c, run)
    one = replace(c, chunk=1)
    cr.init_worker(one)
    rec = next(r for r in cr.run_task((name, scen, i)) if r["word"] == word)
    if plot is not None:
        plot_run_of(one, name, word, scen, i, plot / f"replay_{name}{word}_{i:05d}.png")
    return rec


def plot_run_of(c: Campaign, name: str, word, scen: str, i: int, path: Path) -> None:
    """Trajectories (between samples too) of one run and of the float program on its plant."""
    from ctrlgen.pipeline import realize
    from ctrlgen.realization.program import FloatProgram
    from ctrlgen.sil.effects import CStep, PlantEffects, effects_from_dict, run_effects
    from ctrlgen.sil.plots import plot_run
    from ctrlgen.sil.simulate import loop_spec

    cr.init_worker(c)
    d = cr._design()
    spec = loop_spec(d, name)
    sc = cr._scenario(scen, spec.h)
    rel = c.variant(i)
    e = replace(effects_from_dict(c.effects), mismatch=tuple(rel.items()))
    pl = PlantEffects(mismatch=tuple(rel.items())).plant(d.config.plant)
    traces = {}
    for w in ("float",) if word == "float" else ("float", word):
        ctl = FloatProgram(realize(d, name)) if w == "float" else CStep(cr._built(name, w))
        traces[str(w) if w == "float" else f"{w}-bit C"] = run_effects(
            pl, ctl, sc, spec.h, e, measure_both=spec.measure_all, hold=spec.hold
        )[0]
    path.parent.mkdir(parents=True, exist_ok=True)
    params = params_text(rel)
    plot_run(traces, path, f"{name}/{word}/{scen}/{i:05d}: {params}")
