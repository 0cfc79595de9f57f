"""The sections of a config as frozen dataclasses, with the thesis's defaults (the errata's
m2 = 2.544 kg and h = 0.0274 s). :mod:`ctrlgen.config` reads them from TOML."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any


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
    u: tuple[str, str] | None = None
    """The control input's (name, unit); None: the model's (the thesis's u in sqrt(N m), or an
    unnamed input of a state-space plant)."""
    load: tuple[str, str] | None = None
    """The load disturbance's (name, unit), as ``u``."""
    outputs: tuple[tuple[str, str], ...] | None = None
    """Each measured output's (name, unit), in the order of the rows of C, as ``u``."""

    @property
    def n_outputs(self) -> int:
        return 2 if self.C is None else len(self.C)

    @property
    def two_mass(self) -> bool:
        """The thesis's ECP 210 (model "two_mass"), not a state-space plant."""
        return self.model == "two_mass"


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


THESIS_CONTROLLERS = ("pi", "pid", "zoh_lqg", "pfoh_lqg")
"""The thesis controllers' names: a config without [[controller]] tables means these four."""
PREFIX_KEYS = THESIS_CONTROLLERS


def c_prefix(base: str, word: int) -> str:
    """The symbol prefix of a controller's C: its base and the word length, with ``_`` between
    when the base ends in a digit (pi32, loop2_16)."""
    return f"{base}{'_' if base[-1].isdigit() else ''}{word}"
