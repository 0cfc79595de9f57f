"""Exogenous signals of a closed-loop run: reference, load disturbance, measurement noise.

The thesis scenario (all chapters): unit reference step at t = 0, load disturbance -0.1 on the
plant input from t = 20 s, measurement noise 0.01 sin(20 (t - 40)) on both measured positions
from t = 40 s, to t = 60 s.

References and disturbances are piecewise constant (lists of steps, at any time: a step inside
a sampling interval is simulated exactly). Noise is either that sinusoid or, for random
scenarios, a table of values per sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Scenario:
    """Signals of one run.

    Attributes
    ----------
    t_end : float
        Length of the run (s).
    r_steps, d_steps : tuple of (time, value)
        The reference and the load disturbance take ``value`` from ``time`` on (0 before the
        first step).
    noise_amp, noise_freq, noise_start : float
        Measurement noise noise_amp sin(noise_freq (t - noise_start)) on y1 and y2 from
        noise_start on.
    noise_table : ndarray or None
        If given, K x 2 noise values at the sample instants (used instead of the sinusoid).
    r_table, d_table : ndarray or None
        If given, per-sample values of r and d (d held over each period), with period
        ``table_h``; they replace the step lists.
    name : str
    effects : ctrlgen.sil.effects.PlantEffects or None
    """

    t_end: float = 60.0
    r_steps: tuple[tuple[float, float], ...] = ((0.0, 1.0),)
    d_steps: tuple[tuple[float, float], ...] = ((20.0, -0.1),)
    noise_amp: float = 0.01
    noise_freq: float = 20.0
    noise_start: float = 40.0
    noise_table: np.ndarray | None = field(default=None, compare=False)
    r_table: np.ndarray | None = field(default=None, compare=False)
    d_table: np.ndarray | None = field(default=None, compare=False)
    table_h: float = 0.0
    name: str = "thesis"
    effects: object | None = field(default=None, compare=False)
    """ctrlgen.sil.effects.PlantEffects of a scenario file's [effects] table (None: the ideal plant)."""

    def _table(self, table: np.ndarray, t: np.ndarray | float) -> np.ndarray:
        k = np.floor(np.asarray(t, dtype=float) / self.table_h + 1e-9).astype(int)
        return table[np.clip(k, 0, len(table) - 1)]

    def r(self, t: np.ndarray | float) -> np.ndarray:
        return self._table(self.r_table, t) if self.r_table is not None else _piecewise(self.r_steps, t)

    def d(self, t: np.ndarray | float) -> np.ndarray:
        return self._table(self.d_table, t) if self.d_table is not None else _piecewise(self.d_steps, t)

    def noise(self, t: np.ndarray, k: np.ndarray | None = None) -> np.ndarray:
        """Noise on [y1, y2] at times t (len(t) x 2); ``k`` are sample indices for tables."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if self.noise_table is not None:
            return self.noise_table[np.asarray(k)]
        v = np.where(t >= self.noise_start, self.noise_amp * np.sin(self.noise_freq * (t - self.noise_start)), 0.0)
        return np.column_stack([v, v])

    def noise_rate(self, t: np.ndarray) -> np.ndarray:
        """Time derivative of the sinusoidal noise (for the continuous PID with N = inf)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return np.where(
            t >= self.noise_start,
            self.noise_amp * self.noise_freq * np.cos(self.noise_freq * (t - self.noise_start)),
            0.0,
        )

    def events(self) -> list[float]:
        """Times where r or d jump inside a period (segment boundaries for exact simulation)."""
        steps = (() if self.r_table is not None else self.r_steps) + (() if self.d_table is not None else self.d_steps)
        return sorted({t for t, _ in steps if 0.0 < t < self.t_end})


def _piecewise(steps: tuple[tuple[float, float], ...], t: np.ndarray | float) -> np.ndarray:
    if isinstance(t, float | int):  # one instant: the loops ask at every substep (27 % of a run as arrays)
        out = 0.0
        for time, value in sorted(steps):
            if t >= time:
                out = value
        return np.float64(out)
    t = np.asarray(t, dtype=float)
    out = np.zeros_like(t)
    for time, value in sorted(steps):
        out = np.where(t >= time, value, out)
    return out


THESIS = Scenario()


def random_scenario(seed: int, t_end: float, h: float, r_max: float, d_max: float, n_max: float) -> Scenario:
    """Seeded scenario within the declared bounds: reference and disturbance steps at random
    sample instants (the signal class the fixed-point ranges are proven for), noise uniform in
    [-n_max, n_max] at every sample."""
    rng = np.random.default_rng(seed)
    k = int(round(t_end / h))
    n_r = max(1, int(t_end / 5.0))
    r_t = np.sort(rng.integers(0, k, n_r)) * h
    r_t[0] = 0.0
    r_steps = tuple((float(t), float(v)) for t, v in zip(r_t, rng.uniform(-r_max, r_max, n_r)))
    n_d = max(1, int(t_end / 7.0))
    d_steps = tuple((float(t), float(v)) for t, v in zip(np.sort(rng.integers(0, k, n_d)) * h, rng.uniform(-d_max, d_max, n_d)))
    table = rng.uniform(-n_max, n_max, size=(k + 1, 2))
    return Scenario(t_end=t_end, r_steps=r_steps, d_steps=d_steps, noise_table=table, name=f"random-{seed}")


def worst_case(model, output: str, steps: int, h: float, bounds, name: str = "") -> Scenario:
    """Exogenous sequences that drive ``output`` of a closed-loop model (ctrlgen.fixed.linear) to
    its worst case at the last sample: each input at its bound, with the sign of the impulse
    response from that input (reversed in time)."""
    from ctrlgen.fixed.l1 import impulse_response

    k = model.out(output)
    ex = [model.inp(n) for n in model.exogenous]
    hr = impulse_response(model.A, model.B[:, ex], model.C[k : k + 1], model.D[k : k + 1, ex], steps)[:, 0, :]
    sign = np.sign(hr[::-1])  # input at time j multiplies h_{steps-1-j}
    cols = {n: sign[:, i] for i, n in enumerate(model.exogenous)}
    r = bounds.r_max * cols["r"]
    d = bounds.d_max * cols["d"]
    n1 = bounds.n_max * cols.get("n_y1", np.zeros(steps))
    n2 = bounds.n_max * cols.get("n_y2", cols.get("n_y", np.zeros(steps)))
    return Scenario(
        t_end=(steps - 1) * h,
        r_steps=(),
        d_steps=(),
        noise_table=np.column_stack([n1, n2]),
        r_table=r,
        d_table=d,
        table_h=h,
        name=name or f"worst-{output}",
    )


def large_load(d: float) -> Scenario:
    """The thesis scenario with a load ``d`` instead of -0.1 (beyond the declared d_max, within
    what the output limits can balance) and no noise: the loop must settle where the float
    loop does."""
    return Scenario(d_steps=((20.0, d),), noise_amp=0.0, name=f"load{d:+g}")


LARGE_LOADS = (large_load(-2.0), large_load(5.0))
"""Loads the actuator (limits +-10) can reject: named large-load scenarios."""


LOOP_WINDOW_STEPS = (200, 5000)
"""The loop scenario's window (reference step, load step, noise) in periods: at least 200, and
at most 5,000 however slow the loop is against its period (the runs of plan stay a few
seconds: the cost of plan does not grow with the sampling rate)."""


def loop_window(plan) -> float:
    """The time the ideal loop of ``plan`` takes to decay by 1e-4 (ln 1e4 over the slowest
    closed-loop decay rate), within :data:`LOOP_WINDOW_STEPS` periods."""
    from ctrlgen.fixed.linear import loop_model

    h = plan.program.h
    z = np.abs(np.linalg.eigvals(loop_model(plan.program, plan.spec.plant).A))
    z = z[z > 0.0]
    rate = float(-np.log(z.max())) / h if z.size and z.max() < 1.0 else 0.0
    lo, hi = LOOP_WINDOW_STEPS
    steps = hi if rate <= 0.0 else min(hi, max(lo, math.ceil(math.log(1e4) / (rate * h))))
    return steps * h


def loop_scenario(plan) -> Scenario:
    """The thesis scenario's shape on the loop's own time scale, at the declared signals: the
    reference steps to r_max at 0, the load to -d_max after one window (:func:`loop_window`),
    noise n_max sin(w (t - 2 window)) on every output from two windows, to three; w is the
    thesis's 20 rad/s over its 20 s window scaled to this window (below the Nyquist rate, as
    the window is at least 200 periods)."""
    w, s = loop_window(plan), plan.bounds
    return Scenario(
        t_end=3.0 * w,
        r_steps=((0.0, s.r_max),),
        d_steps=((w, -s.d_max),) if s.d_max > 0.0 else (),
        noise_amp=s.n_max,
        noise_freq=400.0 / w,
        noise_start=2.0 * w,
        name="loop",
    )


THESIS_MAX_STEPS = 60_001
"""The thesis scenario is a two-mass plan's default where it lasts at most this many periods
(h >= 1 ms, every period the config took before 10 us was)."""


def thesis_scale(plan) -> bool:
    """Whether ``plan``'s evidence is on the thesis's time scale: the two-mass plant at h >= 1 ms."""
    h = plan.program.h
    return plan.spec.plant.thesis and round(THESIS.t_end / h) + 1 <= THESIS_MAX_STEPS


def evidence_steps(plan, steps: int) -> int:
    """The periods of the worst-case and aligned runs of plan's evidence: ``steps`` on the
    thesis's time scale (:func:`thesis_scale`), else at least the loop scenario's window."""
    if thesis_scale(plan):
        return steps
    return max(steps, round(loop_window(plan) / plan.program.h))


def scenario_for(plan) -> Scenario:
    """The default scenario of a plan: the thesis one on the thesis's time scale
    (:func:`thesis_scale`), else :func:`loop_scenario` (a fast loop would run the thesis's 60 s
    in millions of periods)."""
    return THESIS if thesis_scale(plan) else loop_scenario(plan)
