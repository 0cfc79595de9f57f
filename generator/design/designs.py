"""The design stage: config -> the four float designs, and their JSON form."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ctrlgen.config import Config
from ctrlgen.config_sections import THESIS_CONTROLLERS
from ctrlgen.design.pfoh_lqg import PFOHLQGDesign, design_pfoh_lqg
from ctrlgen.design.pi import PIDesign, design_pi
from ctrlgen.design.pid import PIDDesign, design_pid
from ctrlgen.design.plant import Plant, Signals, statespace_plant, two_mass_plant
from ctrlgen.design.poles import as_pairs
from ctrlgen.design.reference import pi_coefficients, pid_coefficients_of
from ctrlgen.design.sampling import PFOH, ZOH, pfoh, zoh
from ctrlgen.design.zoh_lqg import ZOHLQGDesign, design_zoh_lqg

CONTROLLERS = THESIS_CONTROLLERS
"""The thesis controllers (what a config without [[controller]] tables means)."""


@dataclass(frozen=True)
class ControllerEntry:
    """One controller of a design: its name (the C prefix without the word length), its kind
    (a key of :data:`ctrlgen.kinds.KINDS`), its period and its float design (for a thesis kind
    the design of the config's section, also a field of :class:`Design`): every controller of a
    design is in one map, :attr:`Design.controllers`."""

    name: str
    kind: str
    h: float
    params: Any = None


@dataclass(frozen=True)
class Design:
    """All designs for one configuration. The thesis designs are None for a state-space plant."""

    config: Config
    plant: Plant
    h: float
    zoh: ZOH
    pfoh: PFOH
    pi: PIDesign | None
    pid: PIDDesign | None
    zoh_lqg: ZOHLQGDesign | None
    pfoh_lqg: PFOHLQGDesign | None
    controllers: dict[str, ControllerEntry] = field(default_factory=dict)

    @property
    def names(self) -> tuple[str, ...]:
        """The controllers, in config order."""
        return tuple(self.controllers)

    def entry(self, name: str) -> ControllerEntry:
        try:
            return self.controllers[name]
        except KeyError:
            raise ValueError(f"unknown controller {name!r} (known: {', '.join(self.controllers)})") from None


def plant_of(cfg: Config) -> Plant:
    p = cfg.plant
    base = Signals() if p.two_mass else Signals.unnamed(p.n_outputs)
    signals = Signals(p.u or base.u, p.load or base.load, p.outputs or base.outputs)
    if p.two_mass:
        return replace(two_mass_plant(p), signals=signals)
    return statespace_plant(p.A, p.B, p.C, p.Bd, p.tracked, signals)


def design_models(cfg: Config) -> Design:
    """The plant of ``cfg``, its samplings and the thesis designs on the two-mass plant; the
    controllers (:func:`ctrlgen.pipeline.design_all`) come from the registry."""
    plant = plant_of(cfg)
    h = cfg.sampling.h
    thesis = plant.thesis
    return Design(
        config=cfg,
        plant=plant,
        h=h,
        zoh=zoh(plant.A, plant.B, h),
        pfoh=pfoh(plant.A, plant.B, h),
        pi=design_pi(plant, cfg.pi, h) if thesis else None,
        pid=design_pid(plant, cfg.pid, h) if thesis else None,
        zoh_lqg=design_zoh_lqg(plant, cfg.lqg, h) if thesis else None,
        pfoh_lqg=design_pfoh_lqg(plant, cfg.lqg, cfg.pfoh, h) if thesis else None,
    )


def _m(x: np.ndarray) -> Any:
    return np.asarray(x, dtype=float).tolist()


def _discrete(c) -> dict[str, float]:
    """The difference equation's coefficients (I += bi (r - y) + ao (u - v), ...): the
    quantities the realization's coefficients are named by."""
    return {"K": c.K, "bi": c.bi, "ad": c.ad, "bd": c.bd, "ao": c.ao}


def design_to_json(d: Design) -> dict[str, Any]:
    """The designs as plain values (matrices as nested lists, poles as [re, im] pairs), without
    the controllers' closed loops (:func:`ctrlgen.pipeline.design_to_json` adds them).

    Pass the result through :func:`ctrlgen.jsonio.dumps` (inf becomes "inf"). A state-space
    plant has no thesis designs: its plant matrices and the controllers are given."""
    p = d.plant
    if not p.thesis:
        load = None if p.Bd is None else _m(p.Bd)
        plant = {"A": _m(p.A), "B": _m(p.B), "Bd": load, "C": _m(p.C), "tracked": p.tracked}
        return {"config": d.config.to_dict(), "plant": plant, "h": d.h}
    plant = {"A": _m(p.A), "B": _m(p.B), "C": _m(p.C), "Kp": p.Kp, "a": p.a, "omega_p": p.omega_p, "zeta_p": p.zeta_p, "b": p.b}
    samplings = {
        "zoh": {"Phi": _m(d.zoh.Phi), "Gamma": _m(d.zoh.Gamma)},
        "pfoh": {"Phi": _m(d.pfoh.Phi), "Gamma": _m(d.pfoh.Gamma), "Gamma1": _m(d.pfoh.Gamma1)},
    }
    designs = dict(zip(CONTROLLERS, (_pi_json(d), _pid_json(d), _zoh_lqg_json(d), _pfoh_lqg_json(d))))
    return {"config": d.config.to_dict(), "plant": plant, "h": d.h} | samplings | designs


def _pi_json(d: Design) -> dict[str, Any]:
    pi = d.pi
    return {
        "zeta": pi.zeta,
        "alpha": pi.alpha,
        "Kc": pi.Kc,
        "Ti": pi.Ti,
        "z_c": pi.z_c,
        "beta": pi.beta,
        "closed_loop_poles": as_pairs(pi.closed_loop_poles),
        "sampled_closed_loop_poles": as_pairs(pi.sampled_poles),
        "Smax": pi.Smax,
        "w_Smax": pi.w_Smax,
        "h": pi.h,
        "Tt": pi.Tt,
    } | _discrete(pi_coefficients(pi))


def _pid_json(d: Design) -> dict[str, Any]:
    q = d.pid
    return {
        "Kc": q.Kc,
        "Td": q.Td,
        "Ti": q.Ti,
        "N": q.N,
        "beta": q.beta,
        "gamma": q.gamma,
        "closed_loop_poles": as_pairs(q.closed_loop_poles),
        "sampled_closed_loop_poles": as_pairs(q.sampled_poles),
        "Kc_max": q.Kc_max,
        "Smax": q.Smax,
        "w_Smax": q.w_Smax,
        "h": q.h,
        "Tt": q.Tt,
    } | _discrete(pid_coefficients_of(q))


def _zoh_lqg_json(d: Design) -> dict[str, Any]:
    zl = d.zoh_lqg
    return {
        "Q1": _m(zl.cost.Q1),
        "Q12": _m(zl.cost.Q12),
        "Q2": _m(zl.cost.Q2),
        "L": _m(zl.L),
        "Phi_z": _m(zl.Phi_z),
        "Gamma_z": _m(zl.Gamma_z),
        "R1": _m(zl.R1),
        "R2": _m(zl.R2),
        "K": _m(zl.K),
        "controller_poles": as_pairs(zl.controller_poles),
        "observer_poles": as_pairs(zl.observer_poles),
        "A_m": _m(zl.ref.A_m),
        "B_m": _m(zl.ref.B_m),
        "Phi_m": _m(zl.ref.Phi_m),
        "Gamma_m": _m(zl.ref.Gamma_m),
        "C_m": _m(zl.ref.C_m),
        "D_m": zl.ref.D_m,
    }


def _pfoh_lqg_json(d: Design) -> dict[str, Any]:
    pl = d.pfoh_lqg
    return {
        "L": _m(pl.L),
        "l_u": pl.l_u,
        "s": pl.s,
        "W": _m(pl.W),
        "estimator_model": pl.estimator_model,
        "F": _m(pl.F),
        "G": _m(pl.G),
        "Kx": _m(pl.Kx),
        "Kxi": _m(pl.Kxi),
        "Phi_E": _m(pl.Phi_E),
        "Gamma_E": _m(pl.Gamma_E),
        "Gamma1": _m(pl.Gamma1),
        "Phi_m": _m(pl.ref.Phi_m),
        "Gamma_m": _m(pl.ref.Gamma_m),
        "C_m": _m(pl.ref.C_m),
        "D_m": pl.ref.D_m,
        "controller_poles": as_pairs(pl.controller_poles),
        "lq_optimal_poles": as_pairs(pl.lq_optimal_poles),
        "observer_poles": as_pairs(pl.observer_poles),
        "estimator_error_poles": as_pairs(pl.estimator_error_poles),
    }
