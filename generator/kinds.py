"""The controller kinds: one registry entry per kind says everything the stages need of it.

A kind gives its design (from a ``[[controller]]`` table; the thesis kinds are designed by
:func:`ctrlgen.design.designs.design_models`), its realization as a program, its float reference, how it
meets the plant (hold, what it measures), its title, the design lines of the C header and its
templates. A new kind is one more :class:`Kind` in :data:`KINDS`. The stages below never
import the registry: what they need of a kind reaches them in the ControllerSpec, and the
dispatch by kind (the program of a realization, the controllers of a design) is here.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ctrlgen.config_sections import ControllerConfig
from ctrlgen.design.designs import CONTROLLERS, ControllerEntry, Design
from ctrlgen.design.discrete_pid import PIDCoefficients, pid_coefficients
from ctrlgen.design.plant import round_off
from ctrlgen.design.poles import eig_poles, format_poles, sort_poles
from ctrlgen.design.reference import PFOHLQGReference, PIDReference, ZOHLQGReference, pi_coefficients, pid_coefficients_of
from ctrlgen.design.sampling import zoh
from ctrlgen.errors import ConfigError
from ctrlgen.fixed.linear import loop_model
from ctrlgen.numbers import number_text
from ctrlgen.realization.forms import check_realization, finish_program
from ctrlgen.realization.program import Program, pfoh_lqg_program, pid_program, zoh_lqg_program
from ctrlgen.realization.spec import ControllerSpec
from ctrlgen.realization.statespace import DiscreteController, StateSpaceReference, statespace_program

Lines = Callable[[Design, ControllerEntry, Callable, Callable], list[str]]
"""(design, entry, number text g(x, digits=6), pole text poles(s, h=None)) -> header lines."""


@dataclass(frozen=True)
class Kind:
    name: str
    title: str
    template: str
    """Base name of templates/<template>.h.j2 and .c.j2."""
    hold: str
    """"zoh", or "foh" (the PFOH ramp, with a ramp() helper in the C)."""
    measure_all: bool
    """True: the controller reads every plant output (y1 .. yp); False: the tracked one."""
    program: Callable[[Design, ControllerEntry, str], Program]
    reference: Callable[[Design, ControllerEntry], Any]
    lines: Lines
    design: Callable[[Design, ControllerConfig], tuple[float, Any]] | None = None
    """(period, params) from a [[controller]] table; None for the thesis kinds."""

    @property
    def ramp(self) -> bool:
        return self.hold == "foh"


def _limits(d: Design) -> tuple[float, float]:
    return (d.config.signals.u_min, d.config.signals.u_max)


# --- thesis kinds ------------------------------------------------------------------------


def _pi_lines(d, e, g, poles):
    pi = d.pi
    return [
        f"design: zeta = {g(pi.zeta)}, alpha = {g(pi.alpha)}, Kc = {g(pi.Kc)}, Ti = {g(pi.Ti)} s, beta = {g(pi.beta)}",
        f"        Tt = {g(pi.Tt)} s (anti-windup), h = {g(pi.h)} s, Smax = {g(pi.Smax, 4)}",
        f"continuous closed-loop poles: {poles(pi.closed_loop_poles)}",
    ]


def _pid_lines(d, e, g, poles):
    q = d.pid
    return [
        f"design: Kc = {g(q.Kc)}, Td = {g(q.Td)} s, Ti = {g(q.Ti)} s (cancels s = -a), N = {g(q.N)}, "
        f"beta = {g(q.beta)}, gamma = {g(q.gamma)}",
        f"        Tt = {g(q.Tt)} s (anti-windup), h = {g(q.h)} s, Kc_max = {g(q.Kc_max, 4)}, Smax = {g(q.Smax, 4)}",
        f"continuous closed-loop poles: {poles(q.closed_loop_poles)}",
    ]


def _zoh_lines(d, e, g, poles):
    z, c = d.zoh_lqg, d.config.lqg
    return [
        f"design: Q2c = {g(c.Q2c)}, Q1c diag = [{', '.join(g(c.Q1c[i][i]) for i in range(4))}], "
        f"sigma_v = {g(c.sigma_v)}, sigma_e = {g(c.sigma_e)}, alpha = {g(c.alpha)}, beta = {g(c.beta)}, h = {g(z.h)} s",
        f"        L = [{', '.join(g(x) for x in z.L[0])}]",
        f"controller poles: {poles(z.controller_poles)}",
        f"observer poles:   {poles(z.observer_poles)}",
    ]


def _pfoh_lines(d, e, g, poles):
    q, c = d.pfoh_lqg, d.config.lqg
    return [
        f"design: as the ZOH design (Q2c = {g(c.Q2c)}, sigma_v = {g(c.sigma_v)}, sigma_e = {g(c.sigma_e)}, "
        f"alpha = {g(c.alpha)}, beta = {g(c.beta)}), h = {g(q.h)} s, estimator model: {q.estimator_model}",
        f"        L = [{', '.join(g(x) for x in q.L[0])}], l_u = {g(q.l_u)}, s = {g(q.s)}",
        f"controller poles: {poles(q.controller_poles)}",
        f"observer poles:   {poles(q.observer_poles)}",
        f"estimator error:  {poles(q.estimator_error_poles)}",
    ]


# --- user kinds --------------------------------------------------------------------------


@dataclass(frozen=True)
class PIDGains:
    """The gains of a ``pid`` table (Tt resolved) and the discrete coefficients they give."""

    Kc: float
    Ti: float
    Td: float
    N: float
    beta: float
    gamma: float
    Tt: float
    h: float

    @property
    def coefficients(self) -> PIDCoefficients:
        return pid_coefficients(self.Kc, self.Ti, self.Td, self.N, self.beta, self.gamma, self.h, self.Tt)


def pid_gains(h_default: float, get: Callable[[str, Any], Any]) -> PIDGains:
    """Gains with their defaults: Td 0, N inf, beta 1, gamma 0, Tt sqrt(Ti Td) (Ti without D)."""
    Ti, Td = get("Ti", None), get("Td", 0.0)
    Tt = get("Tt", None) or (math.sqrt(Ti * Td) if Td > 0.0 else Ti)
    return PIDGains(
        Kc=get("Kc", None),
        Ti=Ti,
        Td=Td,
        N=get("N", math.inf),
        beta=get("beta", 1.0),
        gamma=get("gamma", 0.0),
        Tt=Tt,
        h=get("h", None) or h_default,
    )


def _design_pid(d: Design, c: ControllerConfig) -> tuple[float, PIDGains]:
    gains = pid_gains(d.config.sampling.h, c.get)
    return gains.h, gains


def _user_pid_lines(d, e, g, poles):
    q: PIDGains = e.params
    return [
        f"design: PID by gains: Kc = {g(q.Kc)}, Ti = {g(q.Ti)} s, Td = {g(q.Td)} s, N = {g(q.N)}, beta = {g(q.beta)}, gamma = {g(q.gamma)}",
        f"        Tt = {g(q.Tt)} s (anti-windup), h = {g(q.h)} s; measures y{d.plant.tracked + 1}",
    ]


def _design_statespace(d: Design, c: ControllerConfig) -> tuple[float, DiscreteController]:
    h = c.get("h", None) or d.config.sampling.h
    (A, na), (B, nb), (C, nc), (D, nd) = (round_off(c.get(k), f"controller.{c.name}.{k}") for k in ("A", "B", "C", "D"))
    return h, DiscreteController(A=A, B=B, C=C, D=D, h=h, notes=na + nb + nc + nd)


def _statespace_lines(d, e, g, poles):
    c: DiscreteController = e.params
    w = ", ".join(("r",) + tuple(f"y{i + 1}" for i in range(c.outputs)))
    return [
        f"design: discrete state space, {c.A.shape[0]} state(s), w = [{w}]"
        + (" and the applied u" if c.u_feedback else "")
        + f", h = {g(c.h)} s",
        f"controller poles: {poles(eig_poles(c.A, c.h), c.h)}",
    ] + list(c.notes)


KINDS: dict[str, Kind] = {
    k.name: k
    for k in (
        Kind(
            "thesis_pi",
            "PI controller (thesis 3.1) with setpoint weighting and tracking anti-windup",
            "pi",
            "zoh",
            False,
            lambda d, e, r: pid_program(e.name, pi_coefficients(e.params), e.h, _limits(d)),
            lambda d, e: PIDReference(pi_coefficients(e.params), *_limits(d)),
            _pi_lines,
        ),
        Kind(
            "thesis_pid",
            "PID controller (thesis 3.2) with setpoint weights, filtered derivative and tracking anti-windup",
            "pid",
            "zoh",
            False,
            lambda d, e, r: pid_program(e.name, pid_coefficients_of(e.params), e.h, _limits(d)),
            lambda d, e: PIDReference(pid_coefficients_of(e.params), *_limits(d)),
            _pid_lines,
        ),
        Kind(
            "zoh_lqg",
            "ZOH state feedback (thesis 4.3): LQ gain, Kalman predictor with disturbance estimate, feedforward",
            "zoh_lqg",
            "zoh",
            True,
            lambda d, e, r: zoh_lqg_program(e.name, d, _limits(d), r != "direct"),
            lambda d, e: ZOHLQGReference(d.zoh_lqg, *_limits(d)),
            _zoh_lines,
        ),
        Kind(
            "pfoh_lqg",
            "PFOH state feedback (thesis 4.4): estimator from Phi_E and Gamma_E, first-order-hold output",
            "pfoh_lqg",
            "foh",
            True,
            lambda d, e, r: pfoh_lqg_program(e.name, d, _limits(d), r != "direct", r != "direct"),
            lambda d, e: PFOHLQGReference(d.pfoh_lqg, *_limits(d)),
            _pfoh_lines,
        ),
        Kind(
            "pid",
            "PID controller given by its gains, with setpoint weights, filtered derivative and tracking anti-windup",
            "pid_gains",
            "zoh",
            False,
            lambda d, e, r: pid_program(e.name, e.params.coefficients, e.h, _limits(d)),
            lambda d, e: PIDReference(e.params.coefficients, *_limits(d)),
            _user_pid_lines,
            _design_pid,
        ),
        Kind(
            "statespace",
            "Discrete state-space controller x+ = A x + B w, u = C x + D w",
            "statespace",
            "zoh",
            True,
            lambda d, e, r: statespace_program(e.name, e.params, _limits(d), delta=r == "delta"),
            lambda d, e: StateSpaceReference(e.params, *_limits(d)),
            _statespace_lines,
            _design_statespace,
        ),
    )
}


def kind_of(d: Design, name: str) -> Kind:
    """The kind of controller ``name`` of design ``d``."""
    return KINDS[d.entry(name).kind]


def plant_lines(d: Design) -> list[str]:
    """The plant lines of the C header."""
    p, g = d.plant, number_text
    if not p.thesis:
        load = "B (the control input)" if p.Bd is None else "Bd"
        return [
            f"plant: state space, {p.n} state(s), {p.p} output(s), y{p.tracked + 1} follows r; load disturbance on {load}",
            f"       open-loop poles: {format_poles(sort_poles(np.linalg.eigvals(p.A)))}",
        ] + list(p.notes)
    c = d.config.plant
    return [
        f"plant: ECP 210, k = {g(c.k)} N/m, m1 = {g(c.m1)} kg, m2 = {g(c.m2)} kg, c1 = {g(c.c1)}, c2 = {g(c.c2)} N s/m",
        f"       Kp = {g(p.Kp)}, a = {g(p.a)}, omega_p = {g(p.omega_p)} rad/s, zeta_p = {g(p.zeta_p)}",
    ]


def header_lines(d: Design, name: str) -> tuple[str, ...]:
    """The plant and design lines of controller ``name``'s C header (and of ``ctrlgen design``)."""
    return tuple(plant_lines(d) + kind_of(d, name).lines(d, d.entry(name), number_text, format_poles))


def controller_spec(d: Design, name: str) -> ControllerSpec:
    """Everything the plan, the C and the SIL need of controller ``name`` besides its program."""
    kind, e, cfg = kind_of(d, name), d.entry(name), d.config
    return ControllerSpec(
        name=name,
        prefix_base=cfg.prefix.base(name),
        kind=kind.name,
        title=kind.title,
        template=kind.template,
        plant=d.plant,
        h=e.h,
        hold=kind.hold,
        measure_all=kind.measure_all,
        dac_updates=cfg.pfoh.dac_updates,
        signals=cfg.signals,
        header=header_lines(d, name),
        reference=kind.reference(d, e),
        word=cfg.fixed.word,
        margin_bits=cfg.fixed.margin_bits,
        max_error_y=cfg.fixed.max_error_y,
    )


THESIS_KIND_OF = dict(zip(CONTROLLERS, ("thesis_pi", "thesis_pid", "zoh_lqg", "pfoh_lqg")))
"""The kind of each thesis controller."""


def realize(d: Design, controller: str, realization: str = "direct") -> Program:
    """The program of ``controller`` (a name of ``d.controllers``: "pi", "pid", "zoh_lqg",
    "pfoh_lqg" for the thesis) in ``realization`` (the feedback targets of
    "difference+feedback" are chosen by the plan). The difference realizations need the
    two-mass plant's rest model (:mod:`ctrlgen.realization.rest`)."""
    check_realization(d, controller, realization)
    entry = d.entry(controller)
    return finish_program(d, controller, KINDS[entry.kind].program(d, entry, realization), realization)


def _thesis_design(d: Design, kind: str) -> tuple[float, Any]:
    """(period, design) of a thesis kind: the float design of the config's [pi], [pid], [lqg]."""
    design = {"thesis_pi": d.pi, "thesis_pid": d.pid, "zoh_lqg": d.zoh_lqg, "pfoh_lqg": d.pfoh_lqg}[kind]
    return (design.h, design)


def design_entries(d: Design) -> Design:
    """``d`` with its controllers: the [[controller]] tables, or the four thesis controllers.
    A user's controller must stabilize the plant (ConfigError naming it otherwise)."""
    cfg = d.config
    if not cfg.controllers:
        if not d.plant.thesis:
            raise ConfigError('config: plant.model = "statespace" needs [[controller]] tables (name, kind)')
        pairs = [(n, THESIS_KIND_OF[n], None) for n in CONTROLLERS]
    else:
        pairs = [(c.name, c.kind, c) for c in cfg.controllers]
    entries = {}
    for name, kind, table in pairs:
        k = KINDS[kind]
        if k.design is None or table is None:
            entries[name] = ControllerEntry(name, kind, *_thesis_design(d, kind))
        else:
            h, params = k.design(d, table)
            entries[name] = ControllerEntry(name, kind, h, params)
    d = replace(d, controllers=entries)
    for e in entries.values():
        if KINDS[e.kind].design is not None:
            check_closed_loop(d, e)
    return d


def check_closed_loop(d: Design, e: ControllerEntry) -> None:
    """The closed loop of controller ``e`` and the exact sampled plant is stable; if not, say
    which plant mode the controller cannot reach (uncontrollable or unobservable)."""
    kind = KINDS[e.kind]
    model = loop_model(kind.program(d, e, "direct"), d.plant)
    radius = float(np.max(np.abs(np.linalg.eigvals(model.A))))
    if radius < 1.0 - 1e-9:
        return
    hint = _unreachable_modes(d, e, kind)
    raise ConfigError(
        f"config: controller.{e.name}: the closed loop with the plant is unstable (largest |z| = {radius:.6g} at h = {e.h:g} s)"
        + (f"; {hint}" if hint else "")
    )


def _unreachable_modes(d: Design, e: ControllerEntry, kind: Kind) -> str:
    """PBH test of the sampled plant's modes with |z| >= 1 against plant.B and the outputs the
    controller reads."""
    plant = d.plant
    s = zoh(plant.A, plant.B, e.h)
    rows = plant.C if kind.measure_all else plant.C[plant.tracked : plant.tracked + 1]
    n = plant.n
    out = []
    for z in np.linalg.eigvals(s.Phi):
        if abs(z) < 1.0 - 1e-9:
            continue
        M = z * np.eye(n) - s.Phi
        if np.linalg.matrix_rank(np.hstack([M, s.Gamma]), tol=1e-9) < n:
            out.append(f"the plant mode z = {z:.4g} is not controllable from plant.B")
        elif np.linalg.matrix_rank(np.vstack([M, rows]), tol=1e-9) < n:
            which = "plant.C" if kind.measure_all else f"the tracked output (plant.C row {plant.tracked})"
            out.append(f"the plant mode z = {z:.4g} is not observable from {which}")
    return "; ".join(dict.fromkeys(out))


def closed_loop_poles(d: Design, name: str) -> np.ndarray:
    """Eigenvalues z of the closed loop of controller ``name`` (ideal coefficients, limits
    inactive) with the exact sampled plant."""
    return np.linalg.eigvals(loop_model(realize(d, name), d.plant).A)


def controllers_to_json(d: Design) -> dict[str, Any]:
    """Each controller's kind, period and closed-loop eigenvalues as [re, im] pairs."""
    out = {}
    for name, e in d.controllers.items():
        z = sorted(closed_loop_poles(d, name), key=lambda x: (-abs(x), x.real, x.imag))
        out[name] = {"kind": e.kind, "h": e.h, "closed_loop_z": [[float(x.real), float(x.imag)] for x in z]}
    return out
