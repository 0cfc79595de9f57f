"""Configuration: TOML in, frozen dataclasses out, validated once at the door.

Every key is optional; the defaults are the thesis's nominal designs (with the errata's
m2 = 2.544 kg and h = 0.0274 s). Unknown keys, wrong types, non-finite values and values out
of range raise :class:`ConfigError` with a one-line message naming ``section.key`` and, for
numbers, the accepted range.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from ctrlgen.errors import ConfigError
from ctrlgen.validate import MAX_INPUT_BYTES, as_float, choice, flag, integer, read_toml, show


@dataclass(frozen=True)
class PlantConfig:
    """ECP 210 parameters: spring (N/m), masses (kg), viscous frictions (N s/m)."""

    k: float = 175.0
    m1: float = 2.79
    m2: float = 2.544
    c1: float = 3.12
    c2: float = 3.73
    model: str = "two_mass"
    """"two_mass" (the keys above) or "statespace" (the keys below: continuous A n x n, B n x 1
    the control input, Bd n x 1 the load disturbance (default B), C p x n the measured outputs,
    tracked the 0-based row of C that follows r (default the last))."""
    A: tuple[tuple[float, ...], ...] | None = None
    B: tuple[tuple[float, ...], ...] | None = None
    Bd: tuple[tuple[float, ...], ...] | None = None
    C: tuple[tuple[float, ...], ...] | None = None
    tracked: int | None = None

    @property
    def outputs(self) -> int:
        return 2 if self.C is None else len(self.C)


@dataclass(frozen=True)
class ControllerConfig:
    """One ``[[controller]]`` table: its name (the C prefix, with the word length appended), its
    kind and the kind's keys (validated by :func:`ctrlgen.controller_config.controller_rules`)."""

    name: str
    kind: str
    values: tuple[tuple[str, Any], ...] = ()

    def get(self, key: str, default: Any = None) -> Any:
        return dict(self.values).get(key, default)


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
class IOConfig:
    """Raw converter words at the controller's boundary (all keys or none): with them ``step``
    takes the ADC counts of each measured output and returns the DAC code of u.

    ``counts_per_unit``: ADC counts per m of each measured output (one number for all, or one
    per output); ``adc_bits``, ``adc_signed``: the ADC word (unsigned: count 2^(bits-1) is 0 m).
    ``dac_bits``, ``dac_signed``: the DAC word; ``dac_min``..``dac_max``: the real u at its
    lowest and highest code (it must cover signals.u_min..u_max)."""

    counts_per_unit: tuple[float, ...] | None = None
    adc_bits: int | None = None
    adc_signed: bool = True
    dac_bits: int | None = None
    dac_signed: bool = False
    dac_min: float | None = None
    dac_max: float | None = None

    @property
    def enabled(self) -> bool:
        return self.counts_per_unit is not None

    def adc_range(self) -> tuple[int, int, int]:
        """(lowest count, highest count, the count of 0)."""
        return _code_range(self.adc_bits, self.adc_signed)

    def dac_range(self) -> tuple[int, int]:
        lo, hi, _ = _code_range(self.dac_bits, self.dac_signed)
        return lo, hi

    def dac_gain(self) -> float:
        """DAC codes per unit of u."""
        lo, hi = self.dac_range()
        return (hi - lo) / (self.dac_max - self.dac_min)

    def dac_zero(self) -> float:
        """The (real) code of u = 0: u = (code - zero) / gain, so that dac_min..dac_max is
        exactly the lowest..highest code (2047.5 for 12 bits over -10..10)."""
        lo, _ = self.dac_range()
        return lo - self.dac_min * self.dac_gain()

    def counts(self, outputs: int) -> tuple[float, ...]:
        c = self.counts_per_unit or ()
        return c * outputs if len(c) == 1 else c


def _code_range(bits: int | None, signed: bool) -> tuple[int, int, int]:
    b = bits or 0
    return (-(1 << (b - 1)), (1 << (b - 1)) - 1, 0) if signed else (0, (1 << b) - 1, 1 << (b - 1))


@dataclass(frozen=True)
class FixedConfig:
    """Word length of the generated C (32 or 16), the headroom bits above every guaranteed
    range, and the accuracy the application asks of the tracked output: ``max_error_y`` bounds
    |y2 - y2 of the ideal float design| (in the output's unit, m on the two-mass plant). The
    plan picks the cheapest offset-free realization whose proven bound meets it, or else the
    most accurate (0: always the most accurate)."""

    word: int = 32
    margin_bits: int = 1
    max_error_y: float = 1e-6


@dataclass(frozen=True)
class TargetConfig:
    """The core clock of the microcontroller the C runs on (Hz), for the review's CPU load per
    period; ``None``: each emulated board's clock. It changes no design, plan or C."""

    clock_hz: float | None = None


@dataclass(frozen=True)
class PrefixConfig:
    """Symbol prefix of each controller's C (functions, types, macros, file names); the word
    length is appended (``roll_pi`` -> ``roll_pi32``, ``roll_pi16``; ``loop2`` -> ``loop2_32``).
    ``None``: the controller's name (pi32, pid16, zoh_lqg32, pfoh_lqg16)."""

    pi: str | None = None
    pid: str | None = None
    zoh_lqg: str | None = None
    pfoh_lqg: str | None = None

    def base(self, controller: str) -> str:
        return (getattr(self, controller) if controller in PREFIX_KEYS else None) or controller


PREFIX_KEYS = ("pi", "pid", "zoh_lqg", "pfoh_lqg")


def c_prefix(base: str, word: int) -> str:
    """The symbol prefix of a controller's C: its base and the word length, with ``_`` between
    when the base ends in a digit (pi32, loop2_16)."""
    return f"{base}{'_' if base[-1].isdigit() else ''}{word}"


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
        if self.plant.model == "two_mass":
            out["plant"] = {k: v for k, v in out["plant"].items() if k not in matrices + ("model",)}
        else:
            out["plant"] = {"model": "statespace"} | {k: _lists(out["plant"][k]) for k in matrices}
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


def _number(key: str, value: Any) -> float:
    return as_float("config", key, value)


def _in(lo: float, hi: float, *, zero: bool = False, inf: bool = False, signed: bool = False):
    """A rule: a finite number in [lo, hi]; ``zero`` also accepts 0, ``inf`` +inf, and
    ``signed`` -x for every accepted x. The ranges are where the designs and the fixed-point
    plan are computed reliably in double precision; the message states them."""
    span = f"[{lo:g}, {hi:g}]"
    if signed:
        span = f"[{-hi:g}, {-lo:g}] or {span}"
    span += " or 0" if zero else ""
    span += " or inf" if inf else ""

    def rule(key: str, value: Any) -> float:
        x = _number(key, value)
        ok = lo <= (abs(x) if signed else x) <= hi or (zero and x == 0.0) or (inf and x == math.inf)
        if not ok:
            raise ConfigError(f"config: {key} = {show(value)}: must be in {span}")
        return x

    return rule


def _integer(key: str, value: Any, lo: int, hi: int) -> int:
    return integer("config", key, value, lo, hi)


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


def _choice(key: str, value: Any, choices: tuple[str, ...]) -> str:
    return choice("config", key, value, choices)


# C99 keeps 31 significant characters of an external name; the longest suffix ctrlgen adds to
# the base is the word length (up to 3 characters) and "_init_at" (8).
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
_WEIGHT = _in(1e-6, 1e6, zero=True)
_WEIGHT_ENTRY = _in(1e-6, 1e6, zero=True, signed=True)
_PERIOD = _in(1e-5, 10.0)
_TIME = _in(1e-6, 1e6)
_GAIN = _in(1e-6, 1e6)
_SETPOINT = _in(1e-6, 1e3, zero=True)

_TWO_MASS_KEYS = ("k", "m1", "m2", "c1", "c2")
_STATESPACE_KEYS = ("A", "B", "Bd", "C", "tracked")

_RULES: dict[str, dict[str, Any]] = {
    "plant": {
        "k": _in(1e-3, 1e6),
        "m1": _in(1e-3, 1e3),
        "m2": _in(1e-3, 1e3),
        "c1": _in(1e-6, 1e3),
        "c2": _in(1e-6, 1e3),
        "model": lambda k, v: _choice(k, v, ("two_mass", "statespace")),
        "A": lambda k, v: matrix(k, v),
        "B": lambda k, v: matrix(k, v, column=True),
        "Bd": lambda k, v: matrix(k, v, column=True),
        "C": lambda k, v: matrix(k, v),
        "tracked": lambda k, v: _integer(k, v, 0, 1000),
    },
    "sampling": {"h": _PERIOD},
    "pi": {"zeta": _in(1e-3, 1e3), "beta": _SETPOINT, "Tt": _TIME, "h": _PERIOD},
    "pid": {
        "Kc": _GAIN,
        "Td_a": _in(1e-6, 1e3),
        "N": _in(1e-3, 1e6, inf=True),
        "beta": _SETPOINT,
        "gamma": _SETPOINT,
        "Tt": _TIME,
        "h": _PERIOD,
    },
    "lqg": {
        "Q1c": _q1c,
        "Q12c": _vector4,
        "Q2c": _in(1e-6, 1e6),
        "sigma_v": _in(1e-6, 1e6),
        "sigma_e": _in(1e-12, 1e6),
        "alpha": _in(1e-3, 1e3),
        "beta": _in(1e-3, 1e3),
    },
    "pfoh": {
        "estimator_model": lambda k, v: _choice(k, v, ("thesis", "rederived")),
        "dac_updates": lambda k, v: _integer(k, v, 1, 1024),
    },
    "signals": {
        "r_max": _in(1e-6, 1e6),
        "d_max": _in(1e-6, 1e6, zero=True),
        "n_max": _in(1e-6, 1e6, zero=True),
        "u_min": _in(-1e6, -1e-6),
        "u_max": _in(1e-6, 1e6),
    },
    "fixed": {
        "word": _word,
        "margin_bits": lambda k, v: _integer(k, v, 0, 8),
        "max_error_y": _in(1e-12, 1e6, zero=True),
    },
    "prefix": {"pi": _prefix, "pid": _prefix, "zoh_lqg": _prefix, "pfoh_lqg": _prefix},
    "target": {"clock_hz": _in(1e3, 1e10)},
}


def _bits(key: str, value: Any) -> int:
    return _integer(key, value, 2, 31)


def _flag(key: str, value: Any) -> bool:
    return flag("config", key, value)


_COUNTS = _in(1e-6, 1e12)


def _counts(key: str, value: Any) -> tuple[float, ...]:
    if isinstance(value, list):
        if not value:
            raise ConfigError(f"config: {key} must be a number or a list of numbers (one per measured output)")
        return tuple(_COUNTS(f"{key}[{i}]", x) for i, x in enumerate(value))
    return (_COUNTS(key, value),)


_IO_RULES: dict[str, Any] = {
    "counts_per_unit": _counts,
    "adc_bits": _bits,
    "adc_signed": _flag,
    "dac_bits": _bits,
    "dac_signed": _flag,
    "dac_min": _in(1e-6, 1e6, zero=True, signed=True),
    "dac_max": _in(1e-6, 1e6, zero=True, signed=True),
}
_IO_REQUIRED = ("counts_per_unit", "adc_bits", "dac_bits", "dac_min", "dac_max")


def io_config(where: str, body: Any, signals: SignalsConfig, outputs: int) -> IOConfig:
    """Validate an [io] table (``where``: "io" or "controller.NAME.io") against the output
    limits and the plant's measured outputs."""
    if not isinstance(body, dict):
        raise ConfigError(f"config: {where} must be a table")
    values = {}
    for key, value in body.items():
        rule = _IO_RULES.get(key)
        if rule is None:
            raise ConfigError(f"config: unknown key {where}.{key} (known: {', '.join(_IO_RULES)})")
        values[key] = rule(f"{where}.{key}", value)
    for key in _IO_REQUIRED:
        if key not in values:
            raise ConfigError(f"config: {where}.{key} is required in [{where}] (its keys go together)")
    n = len(values["counts_per_unit"])
    if n not in (1, outputs):
        raise ConfigError(f"config: {where}.counts_per_unit has {n} entries: give one, or one per measured output ({outputs})")
    io = IOConfig(**values)
    if io.dac_min >= io.dac_max:
        raise ConfigError(f"config: {where}.dac_min ({io.dac_min!r}) must be < {where}.dac_max ({io.dac_max!r})")
    if io.dac_min > signals.u_min:
        raise ConfigError(f"config: {where}.dac_min = {io.dac_min!r}: the DAC must cover signals.u_min = {signals.u_min!r}")
    if io.dac_max < signals.u_max:
        raise ConfigError(f"config: {where}.dac_max = {io.dac_max!r}: the DAC must cover signals.u_max = {signals.u_max!r}")
    return io


_SECTION_TYPES = {f.name: f.default_factory for f in fields(Config) if f.name not in ("controllers", "io")}  # type: ignore[misc]

_MATRIX_ENTRY = _in(1e-12, 1e9, zero=True, signed=True)


def matrix(key: str, value: Any, *, column: bool = False) -> tuple[tuple[float, ...], ...]:
    """A real matrix: a list of equally long rows of finite numbers (|x| in [1e-12, 1e9] or 0).
    A flat list is one row, or with ``column`` one column."""
    if not isinstance(value, list) or not value:
        raise ConfigError(f"config: {key} must be a non-empty list of rows (a matrix)")
    if not any(isinstance(r, list) for r in value):
        value = [[x] for x in value] if column else [value]
    if not all(isinstance(r, list) and r for r in value):
        raise ConfigError(f"config: {key} must be a list of rows, each a non-empty list of numbers")
    if any(len(r) != len(value[0]) for r in value):
        raise ConfigError(f"config: {key}: rows of different lengths ({', '.join(str(len(r)) for r in value)})")
    return tuple(tuple(_MATRIX_ENTRY(f"{key}[{i}][{j}]", x) for j, x in enumerate(r)) for i, r in enumerate(value))


def shape_of(m: tuple[tuple[float, ...], ...] | None) -> tuple[int, int]:
    return (len(m), len(m[0])) if m else (0, 0)


def _check_plant(p: PlantConfig, given: set[str]) -> None:
    """The keys of the chosen model only, and the shapes of a state-space plant."""
    if p.model == "two_mass":
        extra = sorted(given & set(_STATESPACE_KEYS))
        if extra:
            raise ConfigError(f'config: plant.{extra[0]} needs plant.model = "statespace"')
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
            raise ConfigError(f"config: unknown section [{name}] (known: {', '.join(_RULES)}, io, [[controller]])")
        if not isinstance(body, dict):
            raise ConfigError(f"config: [{name}] must be a table")
        values = {}
        for key, value in body.items():
            rule = _RULES[name].get(key)
            if rule is None:
                raise ConfigError(f"config: unknown key {name}.{key} (known: {', '.join(_RULES[name])})")
            values[key] = rule(f"{name}.{key}", value)
        sections[name] = _SECTION_TYPES[name]().__class__(**values)
        if name == "plant":
            _check_plant(sections[name], set(values))
    s = sections.get("signals", SignalsConfig())
    if s.u_min >= s.u_max:
        raise ConfigError(f"config: signals.u_min ({s.u_min!r}) must be < signals.u_max ({s.u_max!r})")
    if not s.u_min < 0.0 < s.u_max:
        raise ConfigError("config: signals.u_min must be < 0 < signals.u_max (u = 0 must be reachable)")
    outputs = sections.get("plant", PlantConfig()).outputs
    if "io" in raw and raw["io"] != {}:
        sections["io"] = io_config("io", raw["io"], s, outputs)
    if "controller" in raw:
        from ctrlgen.controller_config import controller_configs  # local: it needs the plant's shape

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
