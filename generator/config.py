"""Configuration: TOML in, frozen dataclasses out, validated once at the door.

Every key is optional; the defaults are the thesis's nominal designs (with the errata's
m2 = 2.544 kg and h = 0.0274 s). Unknown keys, wrong types, non-finite values and values out
of range raise :class:`ConfigError` with a one-line message naming ``section.key``.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from .errors import ConfigError


@dataclass(frozen=True)
class PlantConfig:
    """ECP 210 parameters: spring (N/m), masses (kg), viscous frictions (N s/m)."""

    k: float = 175.0
    m1: float = 2.79
    m2: float = 2.544
    c1: float = 3.12
    c2: float = 3.73


@dataclass(frozen=True)
class SamplingConfig:
    h: float = 0.0274


@dataclass(frozen=True)
class PIConfig:
    """PI design of thesis 3.1. ``Tt`` (tracking time) defaults to Ti, ``h`` to sampling.h."""

    zeta: float = 0.5
    beta: float = 1.0
    Tt: float | None = None
    h: float | None = None


@dataclass(frozen=True)
class PIDConfig:
    """PID design of thesis 3.2: Td = Td_a / a; N may be inf. ``Tt`` defaults to sqrt(Ti Td)."""

    Kc: float = 2.4
    Td_a: float = 0.2
    N: float = math.inf
    beta: float = 0.0
    gamma: float = 0.0
    Tt: float | None = None
    h: float | None = None


@dataclass(frozen=True)
class LQGConfig:
    """State-feedback design of thesis 4.3/4.4.

    ``sigma_e`` is the thesis's printed measurement-noise parameter; the thesis's numbers
    require it to be used as the discrete variance, R2 = sigma_e * I (see the errata).
    """

    Q1c: tuple[tuple[float, ...], ...] = (
        (1.0, 0.0, 0.0, 0.0),
        (0.0, 1.0, 0.0, 0.0),
        (0.0, 0.0, 1.0, 0.0),
        (0.0, 0.0, 0.0, 1.0),
    )
    Q12c: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    Q2c: float = 1.0
    sigma_v: float = 1.0
    sigma_e: float = 1e-5
    alpha: float = 2.0
    beta: float = 4.0


@dataclass(frozen=True)
class PFOHConfig:
    """``estimator_model``: "thesis" (as printed, reproduces the printed poles) or
    "rederived" (sign and W corrected). ``dac_updates``: DAC updates per period used by the
    generated C to realise the first-order hold as a staircase."""

    estimator_model: str = "thesis"
    dac_updates: int = 8


@dataclass(frozen=True)
class SignalsConfig:
    """Declared bounds of the exogenous signals and the controller output limits.

    |r| <= r_max, |d| <= d_max (load disturbance on the plant input), |n| <= n_max
    (measurement noise on each measured position), u_min <= u <= u_max.
    """

    r_max: float = 1.0
    d_max: float = 0.1
    n_max: float = 0.01
    u_min: float = -10.0
    u_max: float = 10.0


@dataclass(frozen=True)
class FixedConfig:
    """Word length of the generated C (32 or 16) and the headroom bits above every
    guaranteed range."""

    word: int = 32
    margin_bits: int = 1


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

    def to_dict(self) -> dict[str, Any]:
        """Plain, JSON-friendly form (inf stays a float; ``None`` means "default")."""
        out = asdict(self)
        out["lqg"]["Q1c"] = [list(r) for r in self.lqg.Q1c]
        out["lqg"]["Q12c"] = list(self.lqg.Q12c)
        return out

    def with_(self, **sections: Any) -> Config:
        """A copy with some sections replaced by dicts of overrides (validated)."""
        raw = self.to_dict()
        for name, overrides in sections.items():
            raw.setdefault(name, {}).update(overrides)
        return config_from_dict(_strip_none(raw))


def _strip_none(raw: dict[str, Any]) -> dict[str, Any]:
    return {s: {k: v for k, v in d.items() if v is not None} for s, d in raw.items()}


# ---------------------------------------------------------------------------------------
# Validation. One rule per key; a rule returns the normalised value or raises.


def _number(key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"config: {key} must be a number, got {type(value).__name__} {value!r}")
    return float(value)


def _finite(key: str, value: Any) -> float:
    x = _number(key, value)
    if not math.isfinite(x):
        raise ConfigError(f"config: {key} must be finite, got {x!r}")
    return x


def _positive(key: str, value: Any) -> float:
    x = _finite(key, value)
    if x <= 0.0:
        raise ConfigError(f"config: {key} must be > 0, got {x!r}")
    return x


def _nonnegative(key: str, value: Any) -> float:
    x = _finite(key, value)
    if x < 0.0:
        raise ConfigError(f"config: {key} must be >= 0, got {x!r}")
    return x


def _positive_or_inf(key: str, value: Any) -> float:
    x = _number(key, value)
    if math.isnan(x) or x <= 0.0:
        raise ConfigError(f"config: {key} must be > 0 (inf allowed), got {x!r}")
    return x


def _integer(key: str, value: Any, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"config: {key} must be an integer, got {type(value).__name__} {value!r}")
    if not lo <= value <= hi:
        raise ConfigError(f"config: {key} must be in [{lo}, {hi}], got {value}")
    return value


def _q1c(key: str, value: Any) -> tuple[tuple[float, ...], ...]:
    if not isinstance(value, list) or not value:
        raise ConfigError(f"config: {key} must be a list of 4 numbers or a 4x4 matrix")
    if all(isinstance(r, list) for r in value):
        if len(value) != 4 or any(len(r) != 4 for r in value):
            raise ConfigError(f"config: {key} must be 4x4, got {len(value)} rows")
        m = [[_finite(f"{key}[{i}][{j}]", x) for j, x in enumerate(r)] for i, r in enumerate(value)]
    else:
        if len(value) != 4:
            raise ConfigError(f"config: {key} diagonal must have 4 entries, got {len(value)}")
        d = [_nonnegative(f"{key}[{i}]", x) for i, x in enumerate(value)]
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
    return tuple(_finite(f"{key}[{i}]", x) for i, x in enumerate(value))


def _choice(key: str, value: Any, choices: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in choices:
        raise ConfigError(f"config: {key} must be one of {', '.join(map(repr, choices))}, got {value!r}")
    return value


def _word(key: str, value: Any) -> int:
    if isinstance(value, bool) or value not in (16, 32):
        raise ConfigError(f"config: {key} must be 16 or 32, got {value!r}")
    return int(value)


_RULES: dict[str, dict[str, Any]] = {
    "plant": {k: _positive for k in ("k", "m1", "m2", "c1", "c2")},
    "sampling": {"h": _positive},
    "pi": {"zeta": _positive, "beta": _nonnegative, "Tt": _positive, "h": _positive},
    "pid": {
        "Kc": _positive,
        "Td_a": _positive,
        "N": _positive_or_inf,
        "beta": _nonnegative,
        "gamma": _nonnegative,
        "Tt": _positive,
        "h": _positive,
    },
    "lqg": {
        "Q1c": _q1c,
        "Q12c": _vector4,
        "Q2c": _positive,
        "sigma_v": _positive,
        "sigma_e": _positive,
        "alpha": _positive,
        "beta": _positive,
    },
    "pfoh": {
        "estimator_model": lambda k, v: _choice(k, v, ("thesis", "rederived")),
        "dac_updates": lambda k, v: _integer(k, v, 1, 1024),
    },
    "signals": {
        "r_max": _positive,
        "d_max": _nonnegative,
        "n_max": _nonnegative,
        "u_min": _finite,
        "u_max": _finite,
    },
    "fixed": {
        "word": _word,
        "margin_bits": lambda k, v: _integer(k, v, 0, 8),
    },
}

_SECTION_TYPES = {f.name: f.default_factory for f in fields(Config)}  # type: ignore[misc]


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
        if name not in _RULES:
            raise ConfigError(f"config: unknown section [{name}] (known: {', '.join(_RULES)})")
        if not isinstance(body, dict):
            raise ConfigError(f"config: [{name}] must be a table")
        values = {}
        for key, value in body.items():
            rule = _RULES[name].get(key)
            if rule is None:
                raise ConfigError(f"config: unknown key {name}.{key} (known: {', '.join(_RULES[name])})")
            values[key] = rule(f"{name}.{key}", value)
        sections[name] = _SECTION_TYPES[name]().__class__(**values)
    cfg = Config(**sections)
    s = cfg.signals
    if s.u_min >= s.u_max:
        raise ConfigError(f"config: signals.u_min ({s.u_min!r}) must be < signals.u_max ({s.u_max!r})")
    if not s.u_min < 0.0 < s.u_max:
        raise ConfigError("config: signals.u_min must be < 0 < signals.u_max (u = 0 must be reachable)")
    return cfg


def load_config(path: str | Path | None) -> Config:
    """Read a TOML file (``None``: the thesis defaults)."""
    if path is None:
        return Config()
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"config: cannot read {p}: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"config: {p} is not UTF-8 text (byte {exc.start})") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config: {p} is not valid TOML: {exc}") from None
    return config_from_dict(raw)
