"""Scenarios as data: TOML or CSV files, and the built-in library.

TOML (every table optional; times in s, amplitudes in the signal's units)::

    name = "my test"
    t_end = 30.0
    [[reference]]                      # steps and ramps, added up
    kind = "step"                      # value from t on
    t = 0.0
    value = 1.0
    [[reference]]
    kind = "ramp"                      # slope (units/s) from t to t_stop, then held
    t = 10.0
    t_stop = 15.0
    slope = -0.1
    [[load]]                           # the load disturbance on the plant input, same kinds
    kind = "step"
    t = 20.0
    value = -0.1
    [[noise]]                          # measurement noise, added up; sensor "y1", "y2" or "both"
    kind = "sine"                      # amplitude sin(frequency (t - t) + phase), frequency in rad/s
    amplitude = 0.01
    frequency = 20.0
    t = 40.0
    [[noise]]
    kind = "white"                     # uniform in [-amplitude, amplitude] at each sample, seeded
    amplitude = 0.01
    seed = 1
    [[noise]]
    kind = "band"                      # white noise through a 2nd-order Butterworth low-pass at
    amplitude = 0.01                   # cutoff (Hz), scaled to an rms of amplitude, seeded
    cutoff = 2.0
    seed = 2

    [effects]                          # options of the SIL plant (ctrlgen.sil.effects), all off by default
    mismatch = {k = -0.1}              # the simulated plant's spring 10 % softer
    bumpers = [[-0.05, 0.05], [-0.05, 0.05]]   # position limits of each mass (m)
    counts_per_m = 20000.0             # encoder resolution
    delay = 0.3                        # computation delay, fraction of h
    faults = [{sensor = "y1", kind = "stuck", t = 5.0, t_stop = 6.0}]

Load steps stay steps (simulated exactly inside a period); with a load ramp the load is held at
its mean over each controller period. Noise matters only at the samples.

CSV: a header row ``r,d,n1,n2`` and one row per controller period (d held over the period).

Library (``builtin_scenario``): ``thesis``, ``random:SEED``, ``large_load`` (a load step of 80 %
of the actuator's range, which the integral action can still reject), ``saturating_step`` (steps to
r_max and, at 20 s, to -r_max: within the declared signals, it drives u into its limits when
they lie below the loop's peak |u| -- with the thesis gains, u_max below about 3 --, so the C's
anti-windup is compared with the float controller's), ``white_noise`` (the thesis's reference step with uniform white noise at n_max on
both sensors).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import numpy as np

from ctrlgen.errors import ConfigError
from ctrlgen.sil.scenario import THESIS, Scenario, random_scenario
from ctrlgen.validate import (
    MAX_CSV_BYTES,
    choice,
    integer,
    items,
    number,
    parse_toml,
    problem,
    range_text,
    read_text,
    refuse,
    show,
    table,
    text,
)

KINDS = {"reference": ("step", "ramp"), "load": ("step", "ramp"), "noise": ("sine", "white", "band")}
_KEYS = {
    "step": {"kind", "t", "value"},
    "ramp": {"kind", "t", "t_stop", "slope"},
    "sine": {"kind", "t", "t_stop", "amplitude", "frequency", "phase", "sensor"},
    "white": {"kind", "t", "t_stop", "amplitude", "seed", "sensor"},
    "band": {"kind", "t", "t_stop", "amplitude", "cutoff", "seed", "sensor"},
}
_REQUIRED = {
    "step": {"value"},
    "ramp": {"t_stop", "slope"},
    "sine": {"amplitude", "frequency"},
    "white": {"amplitude"},
    "band": {"amplitude", "cutoff"},
}
_TOP = {"name", "t_end", "reference", "load", "noise", "effects"}
MAX_STEPS = 10**6
"""The periods of one scenario (rows of a CSV, t_end / h of a TOML scenario)."""
MAX_ITEMS = 1000
"""Entries of each of [[reference]], [[load]], [[noise]]."""
LIMIT = 1e6
"""|value|, |slope|, amplitude, frequency and cutoff of a scenario entry."""
LIBRARY = ("thesis", "random:SEED", "large_load", "saturating_step", "white_noise")


class ScenarioSpec:
    """A validated scenario, built for a controller period with :meth:`build`."""

    def __init__(
        self,
        name: str,
        t_end: float,
        reference: list[dict],
        load: list[dict],
        noise: list[dict],
        table=None,
        effects=None,
        where="scenario",
    ):
        self.name, self.t_end, self.effects, self.where = name, t_end, effects, where
        self.reference, self.load, self.noise = reference, load, noise
        self.table = table  # CSV: (rows x 4) array, one row per period

    def build(self, h: float) -> Scenario:
        import dataclasses

        if self.table is None:
            steps = int(round(self.t_end / h)) + 1
            if steps > MAX_STEPS:
                raise ConfigError(
                    f"{self.where}: t_end = {self.t_end:g} s is {steps} periods of h = {h:g} s: at most {MAX_STEPS}"
                )
        return dataclasses.replace(self._build(h), effects=self.effects)

    def _build(self, h: float) -> Scenario:
        if self.table is not None:
            tab = self.table
            return Scenario(
                t_end=(len(tab) - 1) * h,
                r_steps=(),
                d_steps=(),
                r_table=tab[:, 0].copy(),
                d_table=tab[:, 1].copy(),
                noise_table=tab[:, 2:4].copy(),
                table_h=h,
                name=self.name,
            )
        K = int(round(self.t_end / h)) + 1
        t = np.arange(K) * h
        noise = np.zeros((K, 2))
        for item in self.noise:
            noise += _noise(item, t, h)
        r = sum((_piece(item, t) for item in self.reference), np.zeros(K))
        if any(i["kind"] == "ramp" for i in self.load):
            d = sum((_period_mean(i, t, h) for i in self.load), np.zeros(K))
            return Scenario(
                t_end=self.t_end, r_steps=(), d_steps=(), r_table=r, d_table=d, noise_table=noise, table_h=h, name=self.name
            )
        # steps stay steps (exact inside a period; the metrics know the step and load times)
        d_steps = _cumulative_steps(self.load)
        noise_start = min((i["t"] for i in self.noise), default=self.t_end)
        steps_only = all(i["kind"] == "step" for i in self.reference)
        return Scenario(
            t_end=self.t_end,
            r_steps=_cumulative_steps(self.reference) if steps_only else (),
            d_steps=d_steps,
            r_table=None if steps_only else r,
            noise_table=noise,
            noise_start=noise_start,
            table_h=h,
            name=self.name,
        )


def _piece(item: dict, t: np.ndarray) -> np.ndarray:
    if item["kind"] == "step":
        return np.where(t >= item["t"], item["value"], 0.0)
    return item["slope"] * (np.clip(t, item["t"], item["t_stop"]) - item["t"])


def _period_mean(item: dict, t: np.ndarray, h: float) -> np.ndarray:
    """The exact mean of a step or a ramp over each period [t, t + h] (local differences only,
    so exact at large t too)."""
    t0 = item["t"]
    if item["kind"] == "step":
        return item["value"] * np.clip((t + h - t0) / h, 0.0, 1.0)
    t1 = item["t_stop"]
    lo, hi = np.clip(t, t0, t1), np.clip(t + h, t0, t1)
    ramp = (hi - lo) * (hi + lo - 2.0 * t0) / 2.0  # the integral of s - t0 over the ramp's part
    held = (t1 - t0) * np.maximum(0.0, t + h - np.maximum(t, t1))  # after t_stop
    return item["slope"] * (ramp + held) / h


def _cumulative_steps(steps: list[dict]) -> tuple[tuple[float, float], ...]:
    """Added-up steps as (time, level) pairs (the form of Scenario.d_steps)."""
    out, level = [], 0.0
    times = sorted({s["t"] for s in steps})
    for time in times:
        level += sum(s["value"] for s in steps if s["t"] == time)
        out.append((time, level))
    return tuple(out)


def _noise(item: dict, t: np.ndarray, h: float) -> np.ndarray:
    on = (t >= item["t"]) & (t <= item.get("t_stop", math.inf))
    kind, amp = item["kind"], abs(item["amplitude"])  # abs: an amplitude of -0.0 is 0.0
    if kind == "sine":
        v = amp * np.sin(item["frequency"] * (t - item["t"]) + item.get("phase", 0.0))
        cols = np.column_stack([v, v])
    else:
        rng = np.random.default_rng(item.get("seed", 0))
        if kind == "white":
            cols = rng.uniform(-amp, amp, size=(len(t), 2))
        else:
            from scipy.signal import butter, lfilter

            wn = min(0.99, 2.0 * item["cutoff"] * h)  # fraction of Nyquist
            b, a = butter(2, wn)
            raw = lfilter(b, a, rng.standard_normal((len(t) + 200, 2)), axis=0)[200:]
            cols = amp * raw / raw.std(axis=0)
    sensor = item.get("sensor", "both")
    mask = np.array([sensor in ("y1", "both"), sensor in ("y2", "both")], dtype=float)
    return cols * on[:, None] * mask


# ---------------------------------------------------------------------------------------
# Validation: one line naming the file and the field.


def _err(path: Path, field: str, msg: str) -> ConfigError:
    return problem(f"scenario {path}", field, msg)


def _num(path: Path, field: str, v: Any, lo: float = -LIMIT, hi: float = LIMIT, span: str | None = None) -> float:
    return number(f"scenario {path}", field, v, lo, hi, span=span)


def _item(path: Path, section: str, i: int, raw: Any, t_end: float) -> dict:
    where = f"{section}[{i}]"
    if not isinstance(raw, dict):
        raise _err(path, where, "must be a table ([[" + section + "]])")
    kind = choice(f"scenario {path}", f"{where}.kind", raw.get("kind"), KINDS[section])
    table(f"scenario {path}", where, raw, tuple(sorted(_KEYS[kind])))
    for key in _REQUIRED[kind]:
        if key not in raw:
            raise _err(path, f"{where}.{key}", "is missing")
    out: dict[str, Any] = {
        "kind": kind,
        "t": _num(path, f"{where}.t", raw.get("t", 0.0), 0.0, t_end, span=f"in [0, t_end = {t_end:g}]"),
    }
    for key in ("value", "slope", "frequency", "phase"):
        if key in raw:
            out[key] = _num(path, f"{where}.{key}", raw[key])
    if "amplitude" in raw:
        out["amplitude"] = _num(path, f"{where}.amplitude", raw["amplitude"], 0.0)
    if "cutoff" in raw:
        out["cutoff"] = _num(path, f"{where}.cutoff", raw["cutoff"], 1e-6)
    if "t_stop" in raw:
        out["t_stop"] = _num(
            path, f"{where}.t_stop", raw["t_stop"], out["t"], 1e6, span=f"in [t = {out['t']:g}, 1e6] (after the start)"
        )
    if "seed" in raw:
        out["seed"] = integer(f"scenario {path}", f"{where}.seed", raw["seed"], 0, 2**64 - 1)
    if "sensor" in raw:
        out["sensor"] = choice(f"scenario {path}", f"{where}.sensor", raw["sensor"], ("y1", "y2", "both"))
    return out


def spec_from_dict(raw: dict, path: Path) -> ScenarioSpec:
    table(f"scenario {path}", "", raw, tuple(sorted(_TOP)))
    name = text(f"scenario {path}", "name", raw.get("name", path.stem))
    t_end = _num(path, "t_end", raw.get("t_end", 60.0), 1e-6, 1e5)
    parts = {}
    for section in ("reference", "load", "noise"):
        entries = raw.get(section, [])
        if not isinstance(entries, list):
            raise _err(path, section, f"must be an array of tables ([[{section}]])")
        items(f"scenario {path}", section, entries, MAX_ITEMS)
        parts[section] = [_item(path, section, i, it, t_end) for i, it in enumerate(entries)]
    effects = None
    if "effects" in raw:
        from ctrlgen.sil.effects import effects_from_dict

        try:
            effects = effects_from_dict(raw["effects"], "effects")
        except ConfigError as exc:
            raise ConfigError(f"scenario {path}: {exc}") from None
    return ScenarioSpec(name, t_end, parts["reference"], parts["load"], parts["noise"], effects=effects, where=f"scenario {path}")


def _read_csv(path: Path, text: str) -> ScenarioSpec:
    lines = text.splitlines()
    if len(lines) > MAX_STEPS + 1:
        raise _err(path, "rows", f"{len(lines) - 1} rows: at most {MAX_STEPS} (one per controller period)")
    reader = csv.reader(lines)
    try:
        header = next(reader, [])
        if [c.strip() for c in header] != ["r", "d", "n1", "n2"]:
            raise _err(path, "header", f"must be the row r,d,n1,n2, got {show(','.join(header)) if header else 'an empty file'}")
        data = [_csv_row(path, reader.line_num, row) for row in reader if row]
    except csv.Error as exc:
        raise _err(path, f"line {reader.line_num}", f"is not a CSV row ({exc})") from None
    if len(data) < 2:
        raise _err(path, "rows", f"need at least 2 rows of r,d,n1,n2, got {len(data)}")
    return ScenarioSpec(path.stem, 0.0, [], [], [], table=np.array(data), where=f"scenario {path}")


def _csv_row(path: Path, i: int, row: list[str]) -> list[float]:
    if len(row) != 4:
        raise _err(path, f"line {i}", f"must have 4 values (r,d,n1,n2), got {len(row)}")
    vals = []
    for col, cell in zip(("r", "d", "n1", "n2"), row):
        try:
            x = float(cell) if len(cell) <= 100 else math.nan
        except ValueError:
            x = math.nan
        if not (math.isfinite(x) and abs(x) <= LIMIT):
            raise refuse(f"scenario {path}", f"line {i} column {col}", cell.strip(), f"a number {range_text(-LIMIT, LIMIT)}")
        vals.append(x)
    return vals


def load_scenario_file(path: str | Path) -> ScenarioSpec:
    """Read and validate a .toml or .csv scenario (ConfigError, one line, on any problem): a
    regular file of at most 1 MiB (TOML) or 64 MiB and a million rows (CSV)."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".toml", ".csv"):
        raise ConfigError(f"scenario {p}: the file name must end in .toml or .csv")
    if suffix == ".csv":
        return _read_csv(p, read_text(p, f"scenario {p}", MAX_CSV_BYTES))
    return spec_from_dict(parse_toml(read_text(p, f"scenario {p}"), f"scenario {p}"), p)


def builtin_scenario(name: str, h: float, signals) -> Scenario | None:
    """A library scenario for period ``h`` and the declared ``signals`` (None if unknown)."""
    if name == "thesis":
        return THESIS
    if name.startswith("random:"):
        seed = name[7:]
        if not (seed.isascii() and seed.isdigit() and len(seed) <= 20 and int(seed) < 2**64):
            shown = name if len(name) <= 40 else name[:37] + "..."
            raise ConfigError(f"--scenario random:SEED needs SEED a decimal integer in [0, 2^64), got {shown!r}")
        return random_scenario(int(seed), 60.0, h, signals.r_max, signals.d_max, signals.n_max)
    reach = min(-signals.u_min, signals.u_max)
    raw = {
        "large_load": {
            "t_end": 40.0,
            "reference": [{"kind": "step", "t": 0.0, "value": signals.r_max}],
            "load": [{"kind": "step", "t": 10.0, "value": -0.8 * reach}],
        },
        "saturating_step": {
            "t_end": 40.0,
            "reference": [
                {"kind": "step", "t": 0.0, "value": signals.r_max},
                {"kind": "step", "t": 20.0, "value": -2.0 * signals.r_max},
            ],
        },
        "white_noise": {
            "t_end": 30.0,
            "reference": [{"kind": "step", "t": 0.0, "value": signals.r_max}],
            "noise": [{"kind": "white", "t": 0.0, "amplitude": signals.n_max, "seed": 1}],
        },
    }.get(name)
    if raw is None:
        return None
    return spec_from_dict({"name": name, **raw}, Path(name)).build(h)


def resolve_scenario(text: str, h: float, signals) -> Scenario:
    """``--scenario`` value: a library name, or a .toml/.csv file."""
    sc = builtin_scenario(text, h, signals)
    if sc is not None:
        return sc
    if text.lower().endswith((".toml", ".csv")):
        return load_scenario_file(text).build(h)
    raise ConfigError(f"--scenario must be one of {', '.join(LIBRARY)} or a .toml/.csv file, got {show(text)}")
