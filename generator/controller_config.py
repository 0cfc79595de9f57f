"""The ``[[controller]]`` tables of a config: names, kinds and each kind's keys.

Without any table the config means the four thesis controllers. With them, exactly the listed
controllers, each ``name`` (the C prefix, with the word length appended) and ``kind``:

- ``thesis_pi``, ``thesis_pid``, ``zoh_lqg``, ``pfoh_lqg``: designed from [pi], [pid], [lqg],
  [pfoh] (the two-mass plant only); no further keys.
- ``pid``: gains directly: Kc, Ti (required), Td (0), N (inf), beta (1), gamma (0),
  Tt (sqrt(Ti Td), or Ti without D), h (sampling.h); it measures the tracked output.
- ``statespace``: a discrete controller x+ = A x + B w, u = C x + D w with w = [r, y_1 .. y_p]
  and period h (default sampling.h). B may have one column more than D: it multiplies the
  applied (limited) u of the step, the input the next state sees as the previous step's u
  (how an observer-based controller avoids windup).

Shapes are checked here against the plant (p outputs); stability of the closed loop is
checked by the design (:mod:`ctrlgen.kinds`).
"""

from __future__ import annotations

import math
import re
from typing import Any

from ctrlgen.config_rules import PERIOD, in_range, io_config, matrix, one_of, shape_of
from ctrlgen.config_sections import ControllerConfig, PlantConfig, SignalsConfig
from ctrlgen.errors import ConfigError
from ctrlgen.validate import unknown_key

THESIS_KINDS = ("thesis_pi", "thesis_pid", "zoh_lqg", "pfoh_lqg")
KINDS = THESIS_KINDS + ("pid", "statespace")

MAX_CONTROLLERS = 64
_NAME = re.compile(r"[a-z][a-z0-9_]{0,23}\Z")
_GAIN = in_range(1e-6, 1e6, signed=True)
_TIME = in_range(1e-6, 1e6)
_SETPOINT = in_range(1e-6, 1e3, zero=True)

_RULES: dict[str, dict[str, Any]] = {
    "pid": {
        "Kc": _GAIN,
        "Ti": _TIME,
        "Td": in_range(1e-6, 1e6, zero=True),
        "N": in_range(1e-3, 1e6, inf=True),
        "beta": _SETPOINT,
        "gamma": _SETPOINT,
        "Tt": _TIME,
        "h": PERIOD,
    },
    "statespace": {"A": matrix, "B": matrix, "C": matrix, "D": matrix, "h": PERIOD},
} | {k: {} for k in THESIS_KINDS}

_REQUIRED = {"pid": ("Kc", "Ti"), "statespace": ("A", "B", "C", "D")}


def controller_configs(raw: Any, plant: PlantConfig, signals: SignalsConfig | None = None) -> tuple[ControllerConfig, ...]:
    """Validate the ``[[controller]]`` array of tables."""
    if not isinstance(raw, list) or not raw or not all(isinstance(t, dict) for t in raw):
        raise ConfigError("config: controller must be an array of tables ([[controller]] with name and kind)")
    if len(raw) > MAX_CONTROLLERS:
        raise ConfigError(f"config: controller: {len(raw)} [[controller]] tables, at most {MAX_CONTROLLERS}")
    out: list[ControllerConfig] = []
    for i, table in enumerate(raw):
        where = f"controller[{i}]"
        name = table.get("name")
        if not isinstance(name, str) or not _NAME.match(name):
            raise ConfigError(
                f"config: {where}.name must be a C identifier: a lowercase letter, then up to 23 letters, digits or _ "
                f"(got {name!r})"
            )
        if any(c.name == name for c in out):
            raise ConfigError(f"config: {where}.name = {name!r} is used twice")
        where = f"controller.{name}"
        kind = one_of(f"{where}.kind", table.get("kind"), KINDS)
        if kind in THESIS_KINDS and plant.model != "two_mass":
            raise ConfigError(f'config: {where}.kind = {kind!r} is designed for plant.model = "two_mass" only')
        rules = _RULES[kind]
        values = {}
        for key, value in table.items():
            if key in ("name", "kind"):
                continue
            if key == "io":  # the converter words of this loop (as [io])
                values[key] = io_config(f"{where}.io", value, signals or SignalsConfig(), plant.n_outputs)
                continue
            if key not in rules:
                raise unknown_key("config", where, key, rules, f" for kind {kind!r}")
            values[key] = rules[key](f"{where}.{key}", value)
        for key in _REQUIRED.get(kind, ()):
            if key not in values:
                raise ConfigError(f"config: {where}.{key} is required for kind {kind!r}")
        if kind == "statespace":
            check_statespace_shapes(where, values["A"], values["B"], values["C"], values["D"], plant.n_outputs)
            if not any(x != 0.0 for x in values["C"][0]):
                raise ConfigError(
                    f"config: {where}.C is zero: u = D w does not depend on the state, so init_at cannot start it bumplessly;"
                    " a static gain is not supported (give u a state to depend on, e.g. a PI)"
                )
        if kind == "pid":
            _check_pid(where, values)
        out.append(ControllerConfig(name=name, kind=kind, values=tuple(values.items())))
    return tuple(out)


def _check_pid(where: str, v: dict[str, Any]) -> None:
    if v.get("Td", 0.0) == 0.0 and "N" in v and not math.isinf(v["N"]):
        raise ConfigError(f"config: {where}.N needs {where}.Td > 0 (a derivative to filter)")


def check_statespace_shapes(where: str, A, B, C, D, p: int) -> None:
    """A m x m, B m x (p+1) or m x (p+2) (the applied u last), C 1 x m, D 1 x (p+1)."""
    m, m2 = shape_of(A)
    if m != m2:
        raise ConfigError(f"config: {where}.A must be square, got {m}x{m2}")
    rb, cb = shape_of(B)
    if rb != m or cb not in (p + 1, p + 2):
        raise ConfigError(
            f"config: {where}.B must be {m}x{p + 1} (w = [r, y_1..y_{p}]) or {m}x{p + 2} (and the applied u), got {rb}x{cb}"
        )
    rc, cc = shape_of(C)
    if (rc, cc) != (1, m):
        raise ConfigError(f"config: {where}.C must be 1x{m} (one output u), got {rc}x{cc}")
    rd, cd = shape_of(D)
    if (rd, cd) != (1, p + 1):
        raise ConfigError(f"config: {where}.D must be 1x{p + 1} (w = [r, y_1..y_{p}]), got {rd}x{cd}")
