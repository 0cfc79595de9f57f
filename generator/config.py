"""Configuration: TOML in, frozen dataclasses out, validated once at the door.

Every key is optional; the defaults are the thesis's nominal designs (with the errata's
m2 = 2.544 kg and h = 0.0274 s). Unknown keys, wrong types, non-finite values and values out
of range raise :class:`ConfigError` with a one-line message naming ``section.key`` and, for
numbers, the accepted range.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from ctrlgen.config_rules import PERIOD, in_range, integer_rule, io_config, matrix, one_of, shape_of, signal, signals
from ctrlgen.config_sections import (
    PREFIX_KEYS,
    ControllerConfig,
    FixedConfig,
    IOConfig,
    LQGConfig,
    PFOHConfig,
    PIConfig,
    PIDConfig,
    PlantConfig,
    PrefixConfig,
    SamplingConfig,
    SignalsConfig,
    TargetConfig,
    c_prefix,
)
from ctrlgen.controller_config import controller_configs
from ctrlgen.errors import ConfigError
from ctrlgen.validate import MAX_INPUT_BYTES, read_toml, show, unknown_key


@dataclass(frozen=True)
class Config:
    plant: PlantConfig = field(default_factory=PlantConfig)
    sampling: SamplingConfig = field(default_factory=SamplingConfig)
    pi: PIConfig = field(default_factory=PIConfig)
    pid: PIDConfig = field(default_factory=PIDConfig)
    lqg: LQGConfig = field(default_factory=LQGConfig)
    pfoh: PFOHConfig = field(default_factory=PFOHConfig)
    signals: SignalsConfig = field(default_factory=SignalsConfig)
    fixed: FixedConfig = field(default_factory=FixedConfig)
    controllers: tuple[ControllerConfig, ...] = ()
    """The ``[[controller]]`` tables; none: the four thesis controllers."""
    prefix: PrefixConfig = field(default_factory=PrefixConfig)
    io: IOConfig = field(default_factory=IOConfig)
    target: TargetConfig = field(default_factory=TargetConfig)

    def io_for(self, controller: str) -> IOConfig:
        """The [io] of a controller: its [[controller]] table's ``io``, else the global one."""
        for c in self.controllers:
            if c.name == controller and c.get("io") is not None:
                return c.get("io")
        return self.io

    def to_dict(self) -> dict[str, Any]:
        """Plain, JSON-friendly form (inf stays a float; ``None`` means "default"). The keys of
        the other plant model, and an empty controller list, are left out."""
        out = asdict(self)
        out["lqg"]["Q1c"] = [list(r) for r in self.lqg.Q1c]
        out["lqg"]["Q12c"] = list(self.lqg.Q12c)
        del out["controllers"]
        del out["io"]
        if self.io.enabled:
            out["io"] = _io_dict(self.io)
        if self.target.clock_hz is None:  # absent: the configs (and their digests) of before
            del out["target"]
        matrices = ("A", "B", "Bd", "C", "tracked")
        named = {k: _signal_dict(getattr(self.plant, k)) for k in ("u", "load", "outputs") if getattr(self.plant, k) is not None}
        if self.plant.model == "two_mass":
            out["plant"] = {k: v for k, v in out["plant"].items() if k not in matrices + ("model", "u", "load", "outputs")}
        else:
            out["plant"] = {"model": "statespace"} | {k: _lists(out["plant"][k]) for k in matrices}
        out["plant"] |= named
        if self.controllers:
            out["controller"] = [
                {"name": c.name, "kind": c.kind} | {k: _io_dict(v) if k == "io" else _lists(v) for k, v in c.values}
                for c in self.controllers
            ]
        return out

    def with_(self, **sections: Any) -> Config:
        """A copy with some sections replaced by dicts of overrides (validated)."""
        raw = self.to_dict()
        for name, overrides in sections.items():
            raw.setdefault(name, {}).update(overrides)
        return config_from_dict(_strip_none(raw))


def _io_dict(io: IOConfig) -> dict[str, Any]:
    """[io] as plain values; {} when absent (the keys go together)."""
    if not io.enabled:
        return {}
    return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(io).items()}


def _signal_dict(v: Any) -> Any:
    """A (name, unit) as its table, a tuple of them as a list of tables (as the TOML gives them)."""
    if isinstance(v[0], str):
        return {"name": v[0], "unit": v[1]}
    return [_signal_dict(x) for x in v]


def _lists(v: Any) -> Any:
    return [_lists(x) for x in v] if isinstance(v, (tuple, list)) else v


def changed_keys(cfg: Config) -> list[str]:
    """'section.key = value' for every key that differs from the thesis default."""
    out = []
    default = Config().to_dict()
    for section, body in cfg.to_dict().items():
        if section == "controller":
            out += [f"controller.{c['name']} (kind {c['kind']})" for c in body]
            continue
        for key, value in body.items():
            if value != default.get(section, {}).get(key):
                is_matrix = isinstance(value, list) and value and isinstance(value[0], list)
                out.append(f"{section}.{key} ({len(value)}x{len(value[0])})" if is_matrix else f"{section}.{key} = {show(value)}")
    return out


def blame(cfg: Config | None, message: str) -> str:
    """``message``, followed by the changed config keys when it names none of them."""
    changed = changed_keys(cfg) if cfg is not None else []
    if not changed or any(c.split(" ")[0] in message for c in changed):
        return message
    more = f", and {len(changed) - 4} more" if len(changed) > 4 else ""
    return f"{message} (config: {', '.join(changed[:4])}{more}; other keys at the thesis defaults)"


def _strip_none(raw: dict[str, Any]) -> dict[str, Any]:
    return {s: {k: v for k, v in d.items() if v is not None} if isinstance(d, dict) else d for s, d in raw.items()}


# ---------------------------------------------------------------------------------------
# Validation. One rule per key; a rule returns the normalised value or raises.


def _q1c(key: str, value: Any) -> tuple[tuple[float, ...], ...]:
    if not isinstance(value, list) or not value:
        raise ConfigError(f"config: {key} must be a list of 4 numbers or a 4x4 matrix")
    if all(isinstance(r, list) for r in value):
        if len(value) != 4 or any(len(r) != 4 for r in value):
            raise ConfigError(f"config: {key} must be 4x4, got {len(value)} rows")
        m = [[_WEIGHT_ENTRY(f"{key}[{i}][{j}]", x) for j, x in enumerate(r)] for i, r in enumerate(value)]
    else:
        if len(value) != 4:
            raise ConfigError(f"config: {key} diagonal must have 4 entries, got {len(value)}")
        d = [_WEIGHT(f"{key}[{i}]", x) for i, x in enumerate(value)]
        m = [[d[i] if i == j else 0.0 for j in range(4)] for i in range(4)]
    import numpy as np  # local: keep config import light

    q = np.array(m)
    if not np.allclose(q, q.T, rtol=0, atol=1e-12 * max(1.0, float(abs(q).max()))):
        raise ConfigError(f"config: {key} must be symmetric")
    if float(np.linalg.eigvalsh(q).min()) < -1e-12 * max(1.0, float(abs(q).max())):
        raise ConfigError(f"config: {key} must be positive semidefinite")
    return tuple(tuple(r) for r in m)


def _vector4(key: str, value: Any) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != 4:
        raise ConfigError(f"config: {key} must be a list of 4 numbers")
    return tuple(_WEIGHT_ENTRY(f"{key}[{i}]", x) for i, x in enumerate(value))


PREFIX_MAX = 20
_RESERVED_BASES = ("ctrlgen",)


def _prefix(key: str, value: Any) -> str:
    import re

    if not isinstance(value, str) or not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", value):
        raise ConfigError(f"config: {key} must be a C identifier (a letter, then letters, digits or _), got {show(value)}")
    if len(value) > PREFIX_MAX or value.lower().startswith(_RESERVED_BASES):
        raise ConfigError(
            f"config: {key} = {show(value)}: at most {PREFIX_MAX} characters, not starting with 'ctrlgen' (the helpers' prefix)"
        )
    return value


def _distinct_prefixes(p: PrefixConfig) -> None:
    """Two controllers with one prefix (case folded: the macros are upper case) would define
    the same symbols."""
    seen: dict[str, str] = {}
    for name in PREFIX_KEYS:
        base = p.base(name).lower()
        if base in seen:
            raise ConfigError(
                f"config: prefix.{name} = {p.base(name)!r} is also the prefix of {seen[base]}; each controller needs its own"
            )
        seen[base] = name


def _distinct_c_names(cfg: Config) -> None:
    """Two controllers whose C prefixes (the word length appended) are equal ignoring case
    would define the same symbols, macros and files."""
    owner: dict[str, str] = {}  # C prefix (lower case) -> controller
    for name in [c.name for c in cfg.controllers] or list(PREFIX_KEYS):
        for word in (16, 32):
            p = c_prefix(cfg.prefix.base(name), word)
            other = owner.setdefault(p.lower(), name)
            if other != name:
                raise ConfigError(
                    f"config: controllers {other} and {name} both get the C prefix {p} (case ignored): rename one, or give it a [prefix]"
                )


def _word(key: str, value: Any) -> int:
    if isinstance(value, bool) or value not in (16, 32):
        raise ConfigError(f"config: {key} must be 16 or 32, got {show(value)}")
    return int(value)


# Ranges: physical parameters over six decades around the ECP 210, periods from 1 ms to 10 s,
# gains, times and weights over about twelve decades; beyond them the double-precision designs
# (matrix exponentials, Riccati equations, l1 norms) lose their meaning before they fail.
_WEIGHT = in_range(1e-6, 1e6, zero=True)
_WEIGHT_ENTRY = in_range(1e-6, 1e6, zero=True, signed=True)
_TIME = in_range(1e-6, 1e6)
_GAIN = in_range(1e-6, 1e6)
_SETPOINT = in_range(1e-6, 1e3, zero=True)

_TWO_MASS_KEYS = ("k", "m1", "m2", "c1", "c2")
_STATESPACE_KEYS = ("A", "B", "Bd", "C", "tracked")

_RULES: dict[str, dict[str, Any]] = {
    "plant": {
        "k": in_range(1e-3, 1e6),
        "m1": in_range(1e-3, 1e3),
        "m2": in_range(1e-3, 1e3),
        "c1": in_range(1e-6, 1e3),
        "c2": in_range(1e-6, 1e3),
        "model": lambda k, v: one_of(k, v, ("two_mass", "statespace")),
        "A": lambda k, v: matrix(k, v),
        "B": lambda k, v: matrix(k, v, column=True),
        "Bd": lambda k, v: matrix(k, v, column=True),
        "C": lambda k, v: matrix(k, v),
        "tracked": lambda k, v: integer_rule(k, v, 0, 1000),
        "u": signal,
        "load": signal,
        "outputs": signals,
    },
    "sampling": {"h": PERIOD},
    "pi": {"zeta": in_range(1e-3, 1e3), "beta": _SETPOINT, "Tt": _TIME, "h": PERIOD},
    "pid": {
        "Kc": _GAIN,
        "Td_a": in_range(1e-6, 1e3),
        "N": in_range(1e-3, 1e6, inf=True),
        "beta": _SETPOINT,
        "gamma": _SETPOINT,
        "Tt": _TIME,
        "h": PERIOD,
    },
    "lqg": {
        "Q1c": _q1c,
        "Q12c": _vector4,
        "Q2c": in_range(1e-6, 1e6),
        "sigma_v": in_range(1e-6, 1e6),
        "sigma_e": in_range(1e-12, 1e6),
        "alpha": in_range(1e-3, 1e3),
        "beta": in_range(1e-3, 1e3),
    },
    "pfoh": {
        "estimator_model": lambda k, v: one_of(k, v, ("thesis", "rederived")),
        "dac_updates": lambda k, v: integer_rule(k, v, 1, 1024),
    },
    "signals": {
        "r_max": in_range(1e-6, 1e6),
        "d_max": in_range(1e-6, 1e6, zero=True),
        "n_max": in_range(1e-6, 1e6, zero=True),
        "u_min": in_range(-1e6, -1e-6),
        "u_max": in_range(1e-6, 1e6),
    },
    "fixed": {
        "word": _word,
        "margin_bits": lambda k, v: integer_rule(k, v, 0, 8),
        "max_error_y": in_range(1e-12, 1e6, zero=True),
    },
    "prefix": {"pi": _prefix, "pid": _prefix, "zoh_lqg": _prefix, "pfoh_lqg": _prefix},
    "target": {"clock_hz": in_range(1e3, 1e10)},
}


_SECTION_TYPES = {f.name: f.default_factory for f in fields(Config) if f.name not in ("controllers", "io")}  # type: ignore[misc]


def _check_plant(p: PlantConfig, given: set[str]) -> None:
    """The keys of the chosen model only, and the shapes of a state-space plant."""
    if p.model == "two_mass":
        extra = sorted(given & set(_STATESPACE_KEYS))
        if extra:
            raise ConfigError(f'config: plant.{extra[0]} needs plant.model = "statespace"')
        _check_outputs(p)
        return
    extra = sorted(given & set(_TWO_MASS_KEYS))
    if extra:
        raise ConfigError(
            f'config: plant.{extra[0]} belongs to plant.model = "two_mass" (a state-space plant takes A, B, Bd, C, tracked)'
        )
    for key in ("A", "B", "C"):
        if key not in given:
            raise ConfigError(f'config: plant.{key} is required with plant.model = "statespace"')
    n, m = shape_of(p.A)
    if n != m:
        raise ConfigError(f"config: plant.A must be square, got {n}x{m}")
    for key, want in (("B", (n, 1)), ("Bd", (n, 1))):
        got = shape_of(getattr(p, key))
        if key in given and got != want:
            raise ConfigError(f"config: plant.{key} must be {n}x1 (A is {n}x{n}), got {got[0]}x{got[1]}")
    rows, cols = shape_of(p.C)
    if cols != n:
        raise ConfigError(f"config: plant.C must have {n} columns (A is {n}x{n}), got {rows}x{cols}")
    if p.tracked is not None and p.tracked >= rows:
        raise ConfigError(f"config: plant.tracked = {p.tracked}: C has {rows} row(s) (0-based, at most {rows - 1})")
    _check_outputs(p)


def _check_outputs(p: PlantConfig) -> None:
    """One name per measured output, each its own."""
    if p.outputs is None:
        return
    if len(p.outputs) != p.n_outputs:
        raise ConfigError(f"config: plant.outputs names {len(p.outputs)} output(s): the plant has {p.n_outputs}")
    names = [n for n, _ in p.outputs]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ConfigError(f"config: plant.outputs: the name {twice[0]!r} is given twice")


def config_from_dict(raw: dict[str, Any]) -> Config:
    """Validate a parsed TOML document and build a :class:`Config`.

    Raises
    ------
    ConfigError
        One line naming the offending key.
    """
    if not isinstance(raw, dict):
        raise ConfigError("config: the document must be a table")
    sections: dict[str, Any] = {}
    for name, body in raw.items():
        if name in ("controller", "io"):
            continue
        if name not in _RULES:
            known = (*(f"[{s}]" for s in _RULES), "[io]", "[[controller]]")
            raise unknown_key("config", "", f"[{name}]", known, what="section")
        if not isinstance(body, dict):
            raise ConfigError(f"config: [{name}] must be a table")
        values = {}
        for key, value in body.items():
            rule = _RULES[name].get(key)
            if rule is None:
                raise unknown_key("config", name, key, _RULES[name])
            values[key] = rule(f"{name}.{key}", value)
        sections[name] = _SECTION_TYPES[name]().__class__(**values)
        if name == "plant":
            _check_plant(sections[name], set(values))
    s = sections.get("signals", SignalsConfig())
    if s.u_min >= s.u_max:
        raise ConfigError(f"config: signals.u_min ({s.u_min!r}) must be < signals.u_max ({s.u_max!r})")
    if not s.u_min < 0.0 < s.u_max:
        raise ConfigError("config: signals.u_min must be < 0 < signals.u_max (u = 0 must be reachable)")
    outputs = sections.get("plant", PlantConfig()).n_outputs
    if "io" in raw and raw["io"] != {}:
        sections["io"] = io_config("io", raw["io"], s, outputs)
    if "controller" in raw:
        sections["controllers"] = controller_configs(raw["controller"], sections.get("plant", PlantConfig()), s)
    cfg = Config(**sections)
    _distinct_prefixes(cfg.prefix)
    _distinct_c_names(cfg)
    return cfg


MAX_CONFIG_BYTES = MAX_INPUT_BYTES


def load_config(path: str | Path | None) -> Config:
    """Read a TOML file (``None``: the thesis defaults): a regular file of at most 1 MiB (a
    config is a few hundred bytes; this keeps /dev/zero, a pipe or a wrong file out)."""
    if path is None:
        return Config()
    return config_from_dict(read_toml(path, f"config {path}"))
