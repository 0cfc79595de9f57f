"""A campaign file (TOML): which controllers, words, scenarios and plant variants, and the
pass/fail criteria of each run.

    name = "monte carlo"
    config = "design.toml"            # optional: the design's config (path relative to this file)
    controllers = ["pi", "pid", "zoh_lqg", "pfoh_lqg"]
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
import itertools
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from ctrlgen.design.designs import CONTROLLERS
from ctrlgen.errors import ConfigError
from ctrlgen.sil.effects import PARAMS, effects_from_dict

WORDS = ("float", 32, 16)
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

    def variants(self) -> list[dict[str, float]]:
        """Relative parameter changes of every plant variant (0: nominal)."""
        p = self.plants
        out = [{}]
        if p["kind"] == "monte_carlo":
            for i in range(p["count"]):
                rng = np.random.default_rng([p["seed"], i])
                draws = rng.uniform(-1.0, 1.0, size=len(PARAMS))
                out.append({k: float(p["spread"].get(k, 0.0) * x) for k, x in zip(PARAMS, draws) if k in p["spread"]})
        else:
            keys = [k for k in PARAMS if k in p["grid"]]
            for combo in itertools.product(*(p["grid"][k] for k in keys)):
                out.append(dict(zip(keys, combo)))
        return out


def _err(path: Path, field: str, msg: str) -> ConfigError:
    return ConfigError(f"campaign {path}: {field} {msg}")


def _list(path, field, v, allowed) -> tuple:
    if not isinstance(v, list) or not v:
        raise _err(path, field, "must be a non-empty list")
    for x in v:
        if x not in allowed or isinstance(x, bool):
            raise _err(path, field, f"entries must be among {', '.join(map(repr, allowed))}, got {x!r}")
    if len(set(v)) != len(v):
        raise _err(path, field, "has a repeated entry")
    return tuple(v)


def _plants(path: Path, raw: Any) -> dict:
    if not isinstance(raw, dict):
        raise _err(path, "plants", "must be a table")
    kind = raw.get("kind", "monte_carlo")
    if kind == "monte_carlo":
        for k in raw:
            if k not in ("kind", "count", "seed", "spread"):
                raise _err(path, f"plants.{k}", "is not a key of a monte_carlo (known: count, seed, spread)")
        count, seed = raw.get("count", 100), raw.get("seed", 0)
        for key, v, hi in (("count", count, 10**6), ("seed", seed, 2**63 - 1)):
            if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= hi:
                raise _err(path, f"plants.{key}", f"must be an integer in [0, {hi}], got {v!r}")
        spread = raw.get("spread", {k: 0.2 for k in PARAMS})
        if not isinstance(spread, dict):
            raise _err(path, "plants.spread", "must be a table of relative spreads")
        for k, v in spread.items():
            if k not in PARAMS:
                raise _err(path, f"plants.spread.{k}", f"is not a plant parameter (known: {', '.join(PARAMS)})")
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v < 0.9:
                raise _err(path, f"plants.spread.{k}", f"must be a number in [0, 0.9), got {v!r}")
        return {"kind": kind, "count": count, "seed": seed, "spread": {k: float(v) for k, v in spread.items()}}
    if kind == "grid":
        grid = {}
        for k, v in raw.items():
            if k == "kind":
                continue
            if k not in PARAMS:
                raise _err(path, f"plants.{k}", f"is not a plant parameter (known: {', '.join(PARAMS)})")
            if not isinstance(v, list) or not v or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not -0.9 < x < 9 for x in v):
                raise _err(path, f"plants.{k}", "must be a non-empty list of relative changes in (-0.9, 9)")
            grid[k] = [float(x) for x in v]
        if not grid:
            raise _err(path, "plants", "a grid needs at least one parameter list")
        return {"kind": kind, "grid": grid}
    raise _err(path, "plants.kind", f"must be 'monte_carlo' or 'grid', got {kind!r}")


def _criteria(path: Path, raw: Any) -> dict:
    if not isinstance(raw, dict):
        raise _err(path, "criteria", "must be a table")
    out: dict[str, Any] = {}
    for k, v in raw.items():
        if k in CRITERIA_LIMITS:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (v > 0 and math.isfinite(v)):
                raise _err(path, f"criteria.{k}", f"must be a positive number, got {v!r}")
            out[k] = float(v)
        elif k == "u_within_limits":
            if not isinstance(v, bool):
                raise _err(path, f"criteria.{k}", f"must be true or false, got {v!r}")
            out[k] = v
        else:
            raise _err(path, f"criteria.{k}", f"is not a criterion (known: {', '.join(CRITERIA_LIMITS)}, u_within_limits)")
    return out


def load_campaign(path: str | Path) -> Campaign:
    p = Path(path)
    try:
        raw = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"campaign {p}: cannot read: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"campaign {p}: not UTF-8 text (byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"campaign {p}: not valid TOML: {exc}") from None
    known = ("name", "config", "controllers", "words", "scenarios", "chunk", "plants", "effects", "criteria")
    for k in raw:
        if k not in known:
            raise _err(p, k, f"is not a campaign key (known: {', '.join(known)})")
    name = raw.get("name", p.stem)
    if not isinstance(name, str) or not name.strip():
        raise _err(p, "name", f"must be a non-empty string, got {name!r}")
    cfg = raw.get("config")
    if cfg is not None and not isinstance(cfg, str):
        raise _err(p, "config", f"must be a path, got {cfg!r}")
    scen = raw.get("scenarios", ["thesis"])
    if not isinstance(scen, list) or not scen or not all(isinstance(s, str) and s for s in scen) or len(set(scen)) != len(scen):
        raise _err(p, "scenarios", "must be a non-empty list of distinct scenario names or files")
    chunk = raw.get("chunk", 100)
    if isinstance(chunk, bool) or not isinstance(chunk, int) or not 1 <= chunk <= 10000:
        raise _err(p, "chunk", f"must be an integer in [1, 10000], got {chunk!r}")
    effects = raw.get("effects", {})
    try:
        effects_from_dict(effects, "effects")
    except ConfigError as exc:
        raise ConfigError(f"campaign {p}: {exc}") from None
    if "mismatch" in effects:
        raise _err(p, "effects.mismatch", "is set by the plant variants ([plants]), not here")
    c = Campaign(
        name=name,
        config_path=(p.parent / cfg) if cfg else None,
        controllers=_list(p, "controllers", raw.get("controllers", list(CONTROLLERS)), CONTROLLERS),
        words=_list(p, "words", raw.get("words", list(WORDS)), WORDS),
        scenarios=tuple(scen),
        chunk=chunk,
        plants=_plants(p, raw.get("plants", {})),
        effects=effects,
        criteria=_criteria(p, raw.get("criteria", {})),
        digest="",
        base=p.parent,
    )
    blob = json.dumps(
        {k: getattr(c, k) for k in ("name", "controllers", "words", "scenarios", "chunk", "plants", "effects", "criteria")}
        | {"config": _file_digest(c.config_path), "scenario_files": [_file_digest(c.base / s) if s.endswith((".toml", ".csv")) else s for s in scen]},
        sort_keys=True,
    )
    return Campaign(**{**c.__dict__, "digest": hashlib.sha256(blob.encode()).hexdigest()})


def _file_digest(path: Path | None) -> str | None:
    if path is None:
        return None
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError as exc:
        raise ConfigError(f"campaign: cannot read {path}: {exc.strerror}") from None
