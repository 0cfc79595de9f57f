"""A campaign file (TOML): which controllers, words, scenarios and plant variants, and the
pass/fail criteria of each run.

    name = "monte carlo"
    config = "design.toml"            # optional: the design's config (path relative to this file)
    controllers = ["pi", "zoh_lqg"]       # default: the four thesis controllers
    words = ["float", 32, 16]
    scenarios = ["thesis"]            # library names or .toml/.csv files
    chunk = 100                       # plant variants per task (fixes the batching, so results
                                      # do not depend on --jobs)
    [plants]
    kind = "monte_carlo"              # or "grid"
    count = 1000
    seed = 1
    spread = {k = 0.2, m1 = 0.2, m2 = 0.2, c1 = 0.2, c2 = 0.2}   # uniform +- relative
    # grid: one list of relative changes per parameter, e.g. k = [-0.2, 0.0, 0.2]
    [effects]                         # optional: ctrlgen.sil.effects options for every run
    [criteria]                        # each optional; "stable" and the C checks always apply
    overshoot_max = 60.0              # %
    settling_time_max = 15.0          # s
    load_peak_max = 0.3
    u_within_limits = true            # the output limits never engage

Variant 0 is always the nominal plant; the "within the proven bound" criterion applies to it.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ctrlgen.config import load_config
from ctrlgen.design.designs import CONTROLLERS
from ctrlgen.errors import ConfigError
from ctrlgen.sil.effects import PARAMS, effects_from_dict
from ctrlgen.validate import (
    MAX_CSV_BYTES,
    MAX_INPUT_BYTES,
    choice,
    flag,
    integer,
    items,
    number,
    problem,
    read_bytes,
    read_toml,
    table,
    text,
)

WORDS = ("float", 32, 16)
MAX_VARIANTS = 10**6
"""Plant variants of a campaign (besides the nominal one): a Monte Carlo count or a grid's size."""
MAX_RUNS = 10**7
"""Runs of a campaign: variants x controllers x words x scenarios."""
MAX_SCENARIOS = 100
CRITERIA_LIMITS = ("overshoot_max", "settling_time_max", "load_peak_max")


@dataclass(frozen=True)
class Campaign:
    name: str
    config_path: Path | None
    controllers: tuple[str, ...]
    words: tuple[Any, ...]
    scenarios: tuple[str, ...]
    chunk: int
    plants: dict
    effects: dict
    criteria: dict
    digest: str
    base: Path

    @property
    def n_variants(self) -> int:
        """The number of plant variants, the nominal one included (no variant is made)."""
        return 1 + variant_count(self.plants)

    def variant(self, i: int) -> dict[str, float]:
        """Relative parameter changes of plant variant ``i`` (0: nominal)."""
        p = self.plants
        if i == 0:
            return {}
        if p["kind"] == "monte_carlo":
            draws = np.random.default_rng([p["seed"], i - 1]).uniform(-1.0, 1.0, size=len(PARAMS))
            return {k: float(p["spread"].get(k, 0.0) * x) for k, x in zip(PARAMS, draws) if k in p["spread"]}
        keys = [k for k in PARAMS if k in p["grid"]]
        out, rest = {}, i - 1
        for k in reversed(keys):  # the order of itertools.product: the last key varies fastest
            rest, j = divmod(rest, len(p["grid"][k]))
            out[k] = p["grid"][k][j]
        return {k: out[k] for k in keys}

    def variants(self) -> list[dict[str, float]]:
        """Relative parameter changes of every plant variant (0: nominal)."""
        return [self.variant(i) for i in range(self.n_variants)]

    @property
    def runs(self) -> int:
        return self.n_variants * len(self.controllers) * len(self.words) * len(self.scenarios)


def variant_count(plants: dict) -> int:
    if plants["kind"] == "monte_carlo":
        return plants["count"]
    return math.prod(len(v) for v in plants["grid"].values())


def _err(path: Path, field: str, msg: str) -> ConfigError:
    return problem(f"campaign {path}", field, msg)


def _controllers_of(path: Path, config: Path | None) -> tuple[str, ...]:
    """The controllers of the campaign's config (its [[controller]] tables, or the thesis's four)."""
    try:
        cfg = load_config(config)
    except ConfigError as exc:
        raise ConfigError(f"campaign {path}: config: {exc}") from None
    return tuple(c.name for c in cfg.controllers) or CONTROLLERS


def _list(path, field, v, allowed) -> tuple:
    if not isinstance(v, list) or not v:
        raise _err(path, field, "must be a non-empty list")
    for i, x in enumerate(v):
        choice(f"campaign {path}", f"{field}[{i}]", x, allowed)
    if len(set(v)) != len(v):
        raise _err(path, field, "has a repeated entry")
    return tuple(v)


def _plants(path: Path, raw: Any) -> dict:
    where = f"campaign {path}"
    table(where, "plants", raw)
    kind = choice(where, "plants.kind", raw.get("kind", "monte_carlo"), ("monte_carlo", "grid"))
    if kind == "monte_carlo":
        table(where, "plants", raw, ("kind", "count", "seed", "spread"))
        count = integer(where, "plants.count", raw.get("count", 100), 0, MAX_VARIANTS)
        seed = integer(where, "plants.seed", raw.get("seed", 0), 0, 2**63 - 1)
        spread = table(where, "plants.spread", raw.get("spread", {k: 0.2 for k in PARAMS}), PARAMS)
        spread = {k: number(where, f"plants.spread.{k}", v, 0.0, 0.9 - 1e-9, span="in [0, 0.9)") for k, v in spread.items()}
        return {"kind": kind, "count": count, "seed": seed, "spread": spread}
    table(where, "plants", raw, ("kind", *PARAMS))
    grid = {}
    for k, v in raw.items():
        if k == "kind":
            continue
        if not isinstance(v, list) or not v:
            raise _err(path, f"plants.{k}", "must be a non-empty list of relative changes in (-0.9, 9)")
        items(where, f"plants.{k}", v, MAX_VARIANTS)
        grid[k] = [number(where, f"plants.{k}[{i}]", x, -0.9 + 1e-9, 9 - 1e-9, span="in (-0.9, 9)") for i, x in enumerate(v)]
    if not grid:
        raise _err(path, "plants", "a grid needs at least one parameter list")
    n = math.prod(len(v) for v in grid.values())
    if n > MAX_VARIANTS:
        raise _err(
            path,
            "plants",
            f"grid has {n:.3g} variants ({' x '.join(str(len(v)) for v in grid.values())}): at most {MAX_VARIANTS:.0e}",
        )
    return {"kind": kind, "grid": grid}


def _criteria(path: Path, raw: Any) -> dict:
    where = f"campaign {path}"
    table(where, "criteria", raw, (*CRITERIA_LIMITS, "u_within_limits"))
    out: dict[str, Any] = {}
    for k, v in raw.items():
        if k in CRITERIA_LIMITS:
            out[k] = number(where, f"criteria.{k}", v, 1e-12, 1e12, span="a positive number")
        else:
            out[k] = flag(where, f"criteria.{k}", v)
    return out


def load_campaign(path: str | Path) -> Campaign:
    p = Path(path)
    where = f"campaign {p}"
    known = ("name", "config", "controllers", "words", "scenarios", "chunk", "plants", "effects", "criteria")
    raw = table(where, "", read_toml(p, where), known)
    name = text(where, "name", raw.get("name", p.stem))
    cfg = raw.get("config")
    if cfg is not None:
        text(where, "config", cfg, 4096)
    scen = raw.get("scenarios", ["thesis"])
    if not isinstance(scen, list) or not scen or not all(isinstance(s, str) and s for s in scen) or len(set(scen)) != len(scen):
        raise _err(p, "scenarios", "must be a non-empty list of distinct scenario names or files")
    items(where, "scenarios", scen, MAX_SCENARIOS)
    chunk = integer(where, "chunk", raw.get("chunk", 100), 1, 10000)
    effects = raw.get("effects", {})
    try:
        effects_from_dict(effects, "effects")
    except ConfigError as exc:
        raise ConfigError(f"campaign {p}: {exc}") from None
    if "mismatch" in effects:
        raise _err(p, "effects.mismatch", "is set by the plant variants ([plants]), not here")
    names = _controllers_of(p, (p.parent / cfg) if cfg else None)
    c = Campaign(
        name=name,
        config_path=(p.parent / cfg) if cfg else None,
        controllers=_list(p, "controllers", raw.get("controllers", list(names)), names),
        words=_list(p, "words", raw.get("words", list(WORDS)), WORDS),
        scenarios=tuple(scen),
        chunk=chunk,
        plants=_plants(p, raw.get("plants", {})),
        effects=effects,
        criteria=_criteria(p, raw.get("criteria", {})),
        digest="",
        base=p.parent,
    )
    if c.runs > MAX_RUNS:
        raise _err(
            p,
            "plants",
            f"make {c.runs:.3g} runs ({c.n_variants} variants x {len(c.controllers)} controllers x {len(c.words)} words x {len(scen)} scenarios): at most {MAX_RUNS:.0e}",
        )
    blob = json.dumps(
        {k: getattr(c, k) for k in ("name", "controllers", "words", "scenarios", "chunk", "plants", "effects", "criteria")}
        | {
            "config": _file_digest(c.config_path),
            "scenario_files": [_file_digest(c.base / s) if s.endswith((".toml", ".csv")) else s for s in scen],
        },
        sort_keys=True,
    )
    return Campaign(**{**c.__dict__, "digest": hashlib.sha256(blob.encode()).hexdigest()})


def _file_digest(path: Path | None) -> str | None:
    if path is None:
        return None
    limit = MAX_CSV_BYTES if path.suffix.lower() == ".csv" else MAX_INPUT_BYTES
    return hashlib.sha256(read_bytes(path, f"campaign: {path}", limit)).hexdigest()


def params_text(p: dict, nominal: str = "nominal plant") -> str:
    """A plant variant's parameters as their relative changes ("k -42.5%"), or ``nominal``."""
    return ", ".join(f"{k} {100 * v:+.1f}%" for k, v in p.items()) or nominal
