"""Bumpless start and transfer (init_at, track) in SIL: the generated C against the exact plant,
equal to its bit-true model, beside the float controller's init_at."""

import numpy as np
import pytest

from ctrlgen.design.designs import CONTROLLERS
from ctrlgen.fixed.bittrue import BitTrue
from ctrlgen.fixed.bumpless import float_init_at, init_at_ints, init_gains, init_plan, set_bittrue_state
from ctrlgen.realization.program import FloatProgram
from ctrlgen.sil.lti import Propagator

JOBS = [(n, w) for w in (32, 16) for n in CONTROLLERS]
P0 = 0.4  # the plant at rest with both masses here (m); the spring is relaxed
LOAD = -0.1  # constant load on the plant input, balanced by the manual u0 = 0.1


class CController:
    """The compiled controller on real signals, converted as the SIL converts."""

    def __init__(self, built):
        self.b, self.plan = built, built.plan
        p = built.prefix
        self.ffi, self.lib = built.ffi, built.lib
        self.st, self.inp, self.out = (self.ffi.new(f"{p}_{x} *") for x in ("state", "in", "out"))
        self.fmts = [self.plan.formats[v] for v in self.plan.program.inputs]
        self.uf = self.plan.formats[self.plan.u_var]
        self.names = self.plan.program.inputs
        self.p = p
        self.ints: list[int] = []

    def _ints(self, r, y) -> list[int]:
        return [f.to_int(x) for f, x in zip(self.fmts, [r, *np.atleast_1d(y)])]

    def init_at(self, r, y, u0):
        getattr(self.lib, f"{self.p}_init_at")(self.st, *self._ints(r, y), self.uf.to_int(u0))

    def _fill(self, r, y):
        self.last_in = self._ints(r, y)
        for n, v in zip(self.names, self.last_in):
            setattr(self.inp, n, v)

    def track(self, r, y, u):
        self._fill(r, y)
        getattr(self.lib, f"{self.p}_track")(self.st, self.inp, self.uf.to_int(u))

    def step(self, r, y):
        self._fill(r, y)
        getattr(self.lib, f"{self.p}_step")(self.st, self.inp, self.out)
        self.ints.append((self.last_in, self.out.u))
        return self.uf.to_real(self.out.u)

    def state(self) -> dict:
        return {s: getattr(self.st, s) for s in self.plan.program.states}


class FloatController:
    def __init__(self, plan):
        self.c = FloatProgram(plan.program)

    def init_at(self, r, y, u0):
        float_init_at(self.c, r, y, u0)

    track = init_at

    def step(self, r, y):
        return self.c.step(r, y)


def _loop(d, plan, ctrl, k_manual: int, steps: int, u0: float, load: float) -> np.ndarray:
    """Plant at rest at P0 (held there by u0 against ``load``). For k < k_manual the controller
    tracks u0 (manual mode); from k_manual it closes the loop (for k_manual = 0 after
    init_at). Returns the controller's u per automatic step."""
    plant = d.plant
    prop = Propagator(plant.A, plant.B)
    both = plan.controller in ("zoh_lqg", "pfoh_lqg")
    x = np.array([P0, 0.0, P0, 0.0])
    h = plan.program.h
    us, u_prev = [], u0
    if k_manual == 0:
        y = plant.C @ x
        ctrl.init_at(P0, y if both else y[1], u0)
    for k in range(steps):
        y = plant.C @ x
        meas = y if both else y[1]
        if k < k_manual:
            ctrl.track(P0, meas, u0)
            u = u0
        else:
            u = ctrl.step(P0, meas)
            us.append(u)
        ramp = plan.controller == "pfoh_lqg" and k >= k_manual
        x = prop.step(x, h, np.array([(u_prev if ramp else u) + load]), np.array([u + load]))
        u_prev = u
    return np.array(us)


@pytest.mark.slow
@pytest.mark.parametrize("job", JOBS, ids=lambda j: f"{j[0]}{j[1]}")
def test_start_at_rest_away_from_the_origin(job, built, nominal):
    """init_at with the plant at rest at 0.4 m and r = 0.4: no kick. The C equals the bit-true
    model step for step, and its u stays as close to 0 as the float controller's plus the
    plan's error bound; init() instead kicks (except the PI, whose u = Kc (r - y) = 0)."""
    b = built[job]
    plan = b.plan
    c = CController(b)
    u_c = _loop(nominal, plan, c, 0, 80, 0.0, 0.0)
    u_f = _loop(nominal, plan, FloatController(plan), 0, 80, 0.0, 0.0)
    y0 = nominal.plant.C @ np.array([P0, 0.0, P0, 0.0])
    meas0 = list(y0) if len(plan.program.inputs) == 3 else [y0[1]]
    ins0 = [f.to_int(x) for f, x in zip(c.fmts, [P0, *meas0])]
    bt = BitTrue(plan)
    set_bittrue_state(bt, init_at_ints(plan, init_plan(plan), ins0, 0))
    u_var = bt.outputs["u"]
    assert [bt.step_int(i)[u_var] for i, _ in c.ints] == [u for _, u in c.ints]  # C == bit-true
    assert max(abs(u) for u in u_f) < 1e-9  # the float controller starts at rest
    assert np.abs(u_c).max() <= np.abs(u_f).max() + plan.error_bound["u"] + 4 * c.uf.lsb
    print(
        f"{b.prefix}: max |u| {np.abs(u_c).max():.3g} (float {np.abs(u_f).max():.3g}, bound {plan.error_bound['u']:.3g})", end=" "
    )
    if plan.controller != "pi":
        kick = _loop(nominal, plan, _Plain(CController(b)), 0, 3, 0.0, 0.0)
        assert np.abs(kick).max() > 1e3 * (np.abs(u_c).max() + c.uf.lsb)
        print(f"init() kicks {np.abs(kick).max():.3g}")


class _Plain:
    """init() instead of init_at()."""

    def __init__(self, c):
        self.c = c

    def init_at(self, r, y, u0):
        getattr(self.c.lib, f"{self.c.p}_init")(self.c.st)

    def step(self, r, y):
        return self.c.step(r, y)


@pytest.mark.slow
@pytest.mark.parametrize("job", JOBS, ids=lambda j: f"{j[0]}{j[1]}")
def test_switch_from_manual_to_automatic(job, built, nominal):
    """Manual u0 = 0.1 holds the plant at rest at 0.4 m against a load of -0.1 for 20 periods
    (track), then step() takes over: |u - u0| at the switch is no larger than the float
    controller's plus the plan's error bound on u, and stays small after it."""
    b = built[job]
    plan = b.plan
    c = CController(b)
    u_c = _loop(nominal, plan, c, 20, 60, -LOAD, LOAD)
    u_f = _loop(nominal, plan, FloatController(plan), 20, 60, -LOAD, LOAD)
    du_c, du_f = abs(u_c[0] + LOAD), abs(u_f[0] + LOAD)
    print(
        f"{b.prefix}: |du| at the switch {du_c:.3g} (float {du_f:.3g}), after {np.abs(u_c + LOAD).max():.3g} (float {np.abs(u_f + LOAD).max():.3g}, bound {plan.error_bound['u']:.3g})"
    )
    assert du_c <= du_f + plan.error_bound["u"] + 4 * c.uf.lsb
    assert abs(c.ints[0][1] - c.uf.to_int(-LOAD)) <= 1  # the first automatic u is the manual one, to 1 LSB
    assert np.abs(u_c + LOAD).max() <= np.abs(u_f + LOAD).max() + plan.error_bound["u"] + 4 * c.uf.lsb


@pytest.mark.parametrize("job", JOBS, ids=lambda j: f"{j[0]}{j[1]}")
def test_init_at_sets_u_exactly_in_float(job, plans32_16):
    """The float gains: with the inputs of init_at, the next output is u0 (for any inputs)."""
    plan = plans32_16[job]
    p = plan.program
    rng = np.random.default_rng(3)
    for _ in range(3):
        w = rng.uniform(-1, 1, len(p.inputs))
        u0 = float(rng.uniform(-2, 2))
        ctrl = FloatProgram(p)
        float_init_at(ctrl, w[0], w[1:], u0)
        assert ctrl.step(w[0], w[1:]) == pytest.approx(u0, abs=1e-12)
    states, G = init_gains(p)
    assert G.shape == (len(states), len(p.inputs) + 1)
