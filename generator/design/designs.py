"""The design stage: config -> the four float designs, and their JSON form."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ctrlgen.config import Config
from ctrlgen.design.pfoh_lqg import PFOHLQGDesign, design_pfoh_lqg
from ctrlgen.design.pi import PIDesign, design_pi
from ctrlgen.design.pid import PIDDesign, design_pid
from ctrlgen.design.plant import Plant, statespace_plant, two_mass_plant
from ctrlgen.design.poles import as_pairs
from ctrlgen.design.sampling import PFOH, ZOH, pfoh, zoh
from ctrlgen.design.zoh_lqg import ZOHLQGDesign, design_zoh_lqg
from ctrlgen.errors import DesignError, numeric_stage

CONTROLLERS = ("pi", "pid", "zoh_lqg", "pfoh_lqg")
"""The thesis controllers (what a config without [[controller]] tables means)."""

THESIS_KIND_OF = {"pi": "thesis_pi", "pid": "thesis_pid", "zoh_lqg": "zoh_lqg", "pfoh_lqg": "pfoh_lqg"}


@dataclass(frozen=True)
class ControllerEntry:
    """One controller of a design: its name (the C prefix without the word length), its kind
    (a key of :data:`ctrlgen.kinds.KINDS`), its period and the kind's design (None for the
    thesis kinds, whose designs are the fields of :class:`Design`)."""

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
    if p.model == "two_mass":
        return two_mass_plant(p)
    return statespace_plant(p.A, p.B, p.C, p.Bd, p.tracked)


@numeric_stage("design", DesignError)
def design_all(cfg: Config) -> Design:
    """Run every design of ``cfg``: the thesis designs on the two-mass plant, and the
    controllers of the [[controller]] tables (default: the four thesis controllers)."""
    from ctrlgen.kinds import design_entries  # local: the kinds read the Design

    plant = plant_of(cfg)
    h = cfg.sampling.h
    thesis = plant.model == "two_mass"
    d = Design(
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
    return design_entries(d)


def _m(x: np.ndarray) -> Any:
    return np.asarray(x, dtype=float).tolist()


def design_to_json(d: Design) -> dict[str, Any]:
    """The designs as plain values (matrices as nested lists, poles as [re, im] pairs).

    Pass the result through :func:`ctrlgen.jsonio.dumps` (inf becomes "inf"). A state-space
    plant has no thesis designs: its plant matrices and the controllers are given."""
    from ctrlgen.kinds import controllers_to_json  # local: the kinds read the Design

    p, zl, pl = d.plant, d.zoh_lqg, d.pfoh_lqg
    extra = {"controllers": controllers_to_json(d)} if d.config.controllers else {}
    if p.model == "statespace":
        load = None if p.Bd is None else _m(p.Bd)
        plant = {"A": _m(p.A), "B": _m(p.B), "Bd": load, "C": _m(p.C), "tracked": p.tracked}
        return {"config": d.config.to_dict(), "plant": plant, "h": d.h} | extra
    return extra | {
        "config": d.config.to_dict(),
        "plant": {
            "A": _m(p.A),
            "B": _m(p.B),
            "C": _m(p.C),
            "Kp": p.Kp,
            "a": p.a,
            "omega_p": p.omega_p,
            "zeta_p": p.zeta_p,
            "b": p.b,
        },
        "h": d.h,
        "zoh": {"Phi": _m(d.zoh.Phi), "Gamma": _m(d.zoh.Gamma)},
        "pfoh": {"Phi": _m(d.pfoh.Phi), "Gamma": _m(d.pfoh.Gamma), "Gamma1": _m(d.pfoh.Gamma1)},
        "pi": {
            "zeta": d.pi.zeta,
            "alpha": d.pi.alpha,
            "Kc": d.pi.Kc,
            "Ti": d.pi.Ti,
            "z_c": d.pi.z_c,
            "beta": d.pi.beta,
            "closed_loop_poles": as_pairs(d.pi.closed_loop_poles),
            "sampled_closed_loop_poles": as_pairs(d.pi.sampled_poles),
            "Smax": d.pi.Smax,
            "w_Smax": d.pi.w_Smax,
            "h": d.pi.h,
            "Tt": d.pi.Tt,
        },
        "pid": {
            "Kc": d.pid.Kc,
            "Td": d.pid.Td,
            "Ti": d.pid.Ti,
            "N": d.pid.N,
            "beta": d.pid.beta,
            "gamma": d.pid.gamma,
            "closed_loop_poles": as_pairs(d.pid.closed_loop_poles),
            "sampled_closed_loop_poles": as_pairs(d.pid.sampled_poles),
            "Kc_max": d.pid.Kc_max,
            "Smax": d.pid.Smax,
            "w_Smax": d.pid.w_Smax,
            "h": d.pid.h,
            "Tt": d.pid.Tt,
        },
        "zoh_lqg": {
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
        },
        "pfoh_lqg": {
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
            "controller_poles": as_pairs(pl.controller_poles),
            "lq_optimal_poles": as_pairs(pl.lq_optimal_poles),
            "observer_poles": as_pairs(pl.observer_poles),
            "estimator_error_poles": as_pairs(pl.estimator_error_poles),
        },
    }
