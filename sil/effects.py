"""What the real plant does beyond the design model: options of the SIL plant, each off by default.

* ``mismatch``: relative changes of k, m1, m2, c1, c2 of the simulated plant (the controller
  stays designed on the nominal one): ``{"k": -0.2}`` is a spring 20 % softer.
* ``bumpers``: position limits [lo, hi] of each mass (m) with an inelastic stop: on contact the
  mass stops at the limit and stays there while the net force pushes it into the bumper; it
  leaves when the free acceleration points away. The interval is split at the contact and the
  release times (found by bisection on the exact propagation), so between them the simulation
  stays exact; a contact inside one intersample piece that leaves again before its end is not
  seen (pieces are h/substeps long).
* ``counts_per_m``: encoder quantization of both measured positions, y -> round(y c) / c (of
  the position plus the scenario's measurement noise).
* ``delay``: computation delay as a fraction of h: the output computed at kh acts from kh + delay h
  (the hold is shifted; the interval is split at the delay, so the simulation stays exact).
* ``faults``: sensor faults on y1 or y2, each from ``t`` to ``t_stop``: ``stuck`` (the sensor
  returns ``value``, or the value it read at ``t``), ``dropout`` (the last delivered value is
  held), ``spike`` (``amplitude`` added at the samples listed in ``times``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ctrlgen.config_sections import PlantConfig
from ctrlgen.design.plant import Plant, two_mass_plant
from ctrlgen.design.sampling import pfoh
from ctrlgen.sil.loop import Trace, run_loop
from ctrlgen.sil.lti import Propagator
from ctrlgen.sil.scenario import Scenario
from ctrlgen.validate import choice, items, number, problem, table

PARAMS = ("k", "m1", "m2", "c1", "c2")
FAULT_KINDS = ("stuck", "dropout", "spike")


@dataclass(frozen=True)
class SensorFault:
    sensor: str  # "y1" or "y2"
    kind: str  # "stuck", "dropout" or "spike"
    t: float = 0.0
    t_stop: float = math.inf
    value: float | None = None  # stuck: the value returned (None: the reading at t)
    amplitude: float = 0.0  # spike
    times: tuple[float, ...] = ()  # spike: the sample times hit


@dataclass(frozen=True)
class PlantEffects:
    mismatch: tuple[tuple[str, float], ...] = ()
    bumpers: tuple[tuple[float, float], tuple[float, float]] | None = None
    counts_per_m: float | None = None
    delay: float = 0.0
    faults: tuple[SensorFault, ...] = field(default=())

    @property
    def nominal(self) -> bool:
        return self == PlantEffects()

    def plant(self, nominal: PlantConfig) -> Plant:
        """The simulated plant: the nominal parameters with the mismatch applied."""
        rel = dict(self.mismatch)
        return two_mass_plant(replace(nominal, **{k: getattr(nominal, k) * (1.0 + rel.get(k, 0.0)) for k in PARAMS}))


# ---------------------------------------------------------------------------------------
# Validation (one line naming the field).


MAX_FAULTS, MAX_SPIKES = 100, 1000
T_MAX = 1e6  # s: any time of a fault


def _fault(where: str, raw: Any) -> SensorFault:
    table("", where, raw, ("sensor", "kind", "t", "t_stop", "value", "amplitude", "times"))
    sensor = choice("", f"{where}.sensor", raw.get("sensor"), ("y1", "y2"))
    kind = choice("", f"{where}.kind", raw.get("kind"), FAULT_KINDS)
    t = number("", f"{where}.t", raw.get("t", 0.0), 0.0, T_MAX)
    t_stop = math.inf
    if "t_stop" in raw:
        t_stop = number("", f"{where}.t_stop", raw["t_stop"], t, T_MAX, span=f"in [t = {t:g}, {T_MAX:g}] (after the start)")
    value = number("", f"{where}.value", raw["value"], -1e6, 1e6) if "value" in raw else None
    amp = number("", f"{where}.amplitude", raw.get("amplitude", 0.0), -1e6, 1e6)
    times = items("", f"{where}.times", raw.get("times", []), MAX_SPIKES)
    times = tuple(number("", f"{where}.times[{i}]", x, 0.0, T_MAX) for i, x in enumerate(times))
    if kind == "spike" and not times:
        raise problem("", f"{where}.times", "must list the spike times")
    return SensorFault(sensor, kind, t, t_stop, value, amp, times)


def effects_from_dict(raw: Any, where: str = "effects") -> PlantEffects:
    """Validate ``{mismatch, bumpers, counts_per_m, delay, faults}``."""
    table("", where, raw, ("mismatch", "bumpers", "counts_per_m", "delay", "faults"))
    mm = table("", f"{where}.mismatch", raw.get("mismatch", {}), PARAMS)
    mismatch = tuple((k, number("", f"{where}.mismatch.{k}", mm[k], -0.9, 9.0)) for k in PARAMS if k in mm)
    bumpers = None
    if "bumpers" in raw:
        b = raw["bumpers"]
        if not (isinstance(b, list) and len(b) == 2 and all(isinstance(p, list) and len(p) == 2 for p in b)):
            raise problem("", f"{where}.bumpers", "must be [[lo1, hi1], [lo2, hi2]] (m)")
        pairs = []
        for i, (lo, hi) in enumerate(b):
            lo, hi = number("", f"{where}.bumpers[{i}][0]", lo, -1e6, 1e6), number("", f"{where}.bumpers[{i}][1]", hi, -1e6, 1e6)
            if not lo < 0.0 < hi:
                raise problem("", f"{where}.bumpers[{i}]", f"must satisfy lo < 0 < hi (the start position), got [{lo!r}, {hi!r}]")
            pairs.append((lo, hi))
        bumpers = (pairs[0], pairs[1])
    counts = number("", f"{where}.counts_per_m", raw["counts_per_m"], 1.0, 1e12) if "counts_per_m" in raw else None
    delay = number("", f"{where}.delay", raw.get("delay", 0.0), 0.0, 1.0 - 1e-9, span="in [0, 1) (a fraction of h)")
    faults = items("", f"{where}.faults", raw.get("faults", []), MAX_FAULTS)
    return PlantEffects(mismatch, bumpers, counts, delay, tuple(_fault(f"{where}.faults[{i}]", f) for i, f in enumerate(faults)))


# ---------------------------------------------------------------------------------------
# Sensors


class Sensors:
    """Encoder quantization and sensor faults, applied to [y1, y2] + noise at each sample."""

    def __init__(self, effects: PlantEffects):
        self.e = effects
        self.held = np.zeros(2)
        self.stuck_at: dict[int, float] = {}

    def read(self, t: float, y: np.ndarray, h: float) -> np.ndarray:
        v = np.array(y, dtype=float)
        if self.e.counts_per_m:
            c = self.e.counts_per_m
            v = np.floor(v * c + 0.5) / c
        for n, f in enumerate(self.e.faults):
            i = 0 if f.sensor == "y1" else 1
            if not f.t - 1e-12 <= t < f.t_stop - 1e-12:
                continue
            if f.kind == "stuck":
                v[i] = self.stuck_at.setdefault(n, f.value if f.value is not None else float(v[i]))
            elif f.kind == "dropout":
                v[i] = self.held[i]
            elif any(abs(t - s) < h / 2 for s in f.times):
                v[i] += f.amplitude
        self.held = v.copy()
        return v


# ---------------------------------------------------------------------------------------
# The plant between samples


class Rail:
    """The plant's state with the bumpers: free, or with masses stopped at a limit."""

    def __init__(self, plant: Plant, bumpers):
        self.plant, self.bumpers = plant, bumpers
        self.x = np.zeros(4)
        self.stuck: dict[int, float] = {}  # mass index -> limit it rests on
        self._props: dict[frozenset, Propagator] = {}
        self.contacts: list[tuple[float, int, float]] = []  # (time, mass, limit)
        self.releases: list[tuple[float, int]] = []

    def _system(self, stuck) -> tuple[np.ndarray, np.ndarray]:
        A, B = self.plant.A.copy(), self.plant.B.copy()
        for i in stuck:
            A[2 * i : 2 * i + 2, :] = 0.0
            B[2 * i : 2 * i + 2, :] = 0.0
        return A, B

    def _prop(self) -> Propagator:
        key = frozenset(self.stuck)
        if key not in self._props:
            self._props[key] = Propagator(*self._system(key))
        return self._props[key]

    def _go(self, x, tau, ua, ub, exact_tau: bool = False):
        if tau <= 0.0:
            return x
        if exact_tau:  # bisection lengths: not worth caching
            A, B = self._system(frozenset(self.stuck))
            s = pfoh(A, B, tau)
            return s.Phi @ x + s.Gamma[:, 0] * ua + s.Gamma1[:, 0] / tau * (ub - ua)
        return self._prop().step(x, tau, np.array([ua]), np.array([ub]))

    def _violation(self, x, u) -> tuple[int, float] | None:
        """A free mass beyond its limit, or a stopped mass whose free acceleration leaves it."""
        for i, (lo, hi) in enumerate(self.bumpers):
            if i in self.stuck:
                acc = float((self.plant.A @ x + self.plant.B[:, 0] * u)[2 * i + 1])
                if (acc < 0.0) if self.stuck[i] == hi else (acc > 0.0):
                    return i, self.stuck[i]
            elif x[2 * i] > hi + 1e-13 or x[2 * i] < lo - 1e-13:
                return i, hi if x[2 * i] > hi else lo
        return None

    def advance(self, t0: float, tau: float, ua: float, ub: float, d: float) -> None:
        """Integrate over [t0, t0 + tau] with u linear from ua to ub and the load d (on u)."""
        ua, ub = ua + d, ub + d
        if self.bumpers is None:
            self.x = self._go(self.x, tau, ua, ub)
            return
        a, x = 0.0, self.x
        for _ in range(64):  # contacts and releases within one piece
            u_at = lambda s: ua + (ub - ua) * s / tau  # noqa: E731
            xb = self._go(x, tau - a, u_at(a), ub)
            if self._violation(xb, ub) is None:
                x = xb
                break
            lo_s, hi_s = a, tau  # bisect the first time a violation appears
            for _ in range(60):
                mid = 0.5 * (lo_s + hi_s)
                if self._violation(self._go(x, mid - a, u_at(a), u_at(mid), True), u_at(mid)) is None:
                    lo_s = mid
                else:
                    hi_s = mid
            x = self._go(x, hi_s - a, u_at(a), u_at(hi_s), True)
            i, limit = self._violation(x, u_at(hi_s))
            if i in self.stuck:
                del self.stuck[i]
                self.releases.append((t0 + hi_s, i))
            else:
                x = x.copy()
                x[2 * i], x[2 * i + 1] = limit, 0.0
                self.stuck[i] = limit
                self.contacts.append((t0 + hi_s, i, limit))
            a = hi_s
        self.x = x


def run_effects(
    plant: Plant,
    controller,
    scenario: Scenario,
    h: float,
    effects: PlantEffects,
    *,
    measure_both: bool,
    hold: str = "zoh",
    substeps: int = 8,
    dac_updates: int = 8,
) -> tuple[Trace, Rail]:
    """``controller`` against ``plant`` (already perturbed: PlantEffects.plant) with the effects:
    the loop of :func:`ctrlgen.sil.loop.run_loop` on the rail with its bumpers, through the
    sensors and with the computation delay. Returns the trace and the rail (its contacts)."""
    rail = Rail(plant, effects.bumpers)
    tr = run_loop(
        plant,
        controller,
        scenario,
        h,
        measure_both=measure_both,
        hold=hold,
        substeps=substeps,
        dac_updates=dac_updates,
        path=rail,
        sensors=Sensors(effects).read,
        delay=effects.delay * h,
    )
    return tr, rail


# ---------------------------------------------------------------------------------------
# The compiled C as a controller object


class CStep:
    """One compiled controller (ctrlgen.sil.build.Built) called step by step; records its integers.

    Inputs are converted like the harness (nearest, halves up, saturated); ``step`` returns
    the real value of the output u.
    """

    def __init__(self, built):
        self.b = built
        plan = built.plan
        self.ffi, self.lib, pre = built.ffi, built.lib, built.prefix
        self.st = self.ffi.new(f"{pre}_state *")
        self.inp = self.ffi.new(f"{pre}_in *")
        self.out = self.ffi.new(f"{pre}_out *")
        self._step = getattr(self.lib, f"{pre}_step")
        getattr(self.lib, f"{pre}_init")(self.st)
        self.formats = [plan.formats[v] for v in plan.program.inputs]
        self.names = list(plan.program.inputs)
        self.u_lsb = plan.formats[plan.u_var].lsb
        self.ins: list[list[int]] = []
        self.outs: list[list[int]] = []
        self.fields = [f for f, _ in plan.program.outputs]

    def step(self, r: float, y) -> float:
        vals = [f.to_int(x) for f, x in zip(self.formats, [float(r), *np.atleast_1d(y)])]
        for n, v in zip(self.names, vals):
            setattr(self.inp, n, v)
        self._step(self.st, self.inp, self.out)
        self.ins.append(vals)
        self.outs.append([getattr(self.out, f) for f in self.fields])
        return self.out.u * self.u_lsb

    def bittrue_diff(self) -> int:
        """Largest |C - bit-true| over the outputs when the recorded inputs are replayed."""
        from ctrlgen.fixed.bittrue import BitTrue

        bt = BitTrue(self.b.plan)
        idx = [bt.names.index(v) for _, v in self.b.plan.program.outputs]
        worst = 0
        for ins, outs in zip(self.ins, self.outs):
            vals = bt.step_int(ins)
            worst = max(worst, max(abs(o - vals[i]) for o, i in zip(outs, idx)))
        return worst
