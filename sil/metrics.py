"""Scenario metrics, measured on the continuous (intersample) signals of a run.

For a scenario with a reference step at 0, a load step at t_load and noise from t_noise:

* ``overshoot``: max(y2) - r over [0, t_load), in percent of r.
* ``settling_time``: the last time in [0, t_load) where |y2 - r| > 2 % of r.
* ``peak_u``: max |u| over [0, t_load).
* ``load_peak``: max |y2 - r| over [t_load, t_noise).
* ``load_recovery``: time from t_load until |y2 - r| stays below 10 % of load_peak.
* ``noise_u``: half the peak-to-peak of u over the last 10 s (the noise is on then).
* ``noise_y1``, ``noise_y2``: the same for the positions.
"""

from __future__ import annotations

import numpy as np

from ctrlgen.sil.loop import Trace
from ctrlgen.sil.scenario import Scenario


def _last_outside(t: np.ndarray, err: np.ndarray, band: float) -> float:
    out = np.flatnonzero(np.abs(err) > band)
    return float(t[out[-1]]) if out.size else float(t[0])


def scenario_metrics(trace: Trace, scenario: Scenario) -> dict[str, float]:
    """Metrics of a thesis-shaped scenario (one reference step, one load step, noise)."""
    r = scenario.r_steps[-1][1] if scenario.r_steps else 1.0
    t_load = scenario.d_steps[0][0] if scenario.d_steps else scenario.t_end
    t_noise = min(scenario.noise_start, scenario.t_end)
    t, y2, u = trace.t_fine, trace.y_fine[:, trace.tracked], trace.u_fine
    step = t < t_load
    load = (t >= t_load) & (t < t_noise)
    tail = t >= scenario.t_end - 10.0
    out: dict[str, float] = {}
    out["overshoot"] = float(max(0.0, (y2[step].max() - r) / abs(r) * 100.0))
    out["settling_time"] = _last_outside(t[step], y2[step] - r, 0.02 * abs(r))
    out["peak_u"] = float(np.abs(u[step]).max())
    if load.any():
        dev = y2[load] - r
        peak = float(np.abs(dev).max())
        out["load_peak"] = peak
        out["load_recovery"] = _last_outside(t[load], dev, 0.1 * peak) - t_load
    out["noise_u"] = float(np.ptp(u[tail]) / 2.0)
    out["noise_y1"] = float(np.ptp(trace.y_fine[tail, 0]) / 2.0)
    out["noise_y2"] = float(np.ptp(y2[tail]) / 2.0)
    return out
