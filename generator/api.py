"""Python API: python-control systems in, the same pipeline as the config, python-control out.

    cfg = config_from(plant, {"name": controller}, signals={...})   # control.StateSpace / TransferFunction
    d = design(cfg)                                                 # validated like a TOML config
    p = plan(d, "name", 16)
    generate(d, "out")                                              # the C of every controller, 16 and 32 bits
    k = to_statespace(p)                                            # the quantized controller, dt = h

The plant is continuous (dt = 0) with one input, or two (the second is the load disturbance,
Bd); its outputs are the measurements. A controller is discrete (its dt is its period h):

- inputs [r, y_1 .. y_p]: x+ = A x + B w, u = C x + D w;
- inputs [r, y_1 .. y_p, u]: the last input is the applied (limited) u (D's column must be 0);
- one input: it acts on the error r - y_tracked;
- a dict: a [[controller]] table without its name ({"kind": "pid", "Kc": ..., "Ti": ...}).

The systems become a config (a [plant] model = "statespace" and [[controller]] tables), so every
value is checked by the same rules and a bad one is a ConfigError naming its key. The SIL run is
:func:`ctrlgen.sil.api.sil`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import control
import numpy as np
from ctrlgen.codegen.generate import generate_files
from ctrlgen.codegen.outdir import write_tree
from ctrlgen.config import Config, config_from_dict
from ctrlgen.design.designs import Design, design_all
from ctrlgen.errors import ConfigError
from ctrlgen.fixed.linear import program_rows
from ctrlgen.fixed.plan import Plan, make_plan
from ctrlgen.realization.spec import realize_controller


def _ss(sys: Any, what: str) -> control.StateSpace:
    if isinstance(sys, control.TransferFunction):
        return control.ss(sys)
    if isinstance(sys, control.StateSpace):
        return sys
    raise ConfigError(f"{what}: expected a control.StateSpace or control.TransferFunction, got {type(sys).__name__}")


def _rows(m: Any) -> list[list[float]]:
    return np.atleast_2d(np.asarray(m, dtype=float)).tolist()


def plant_table(sys: Any, *, Bd: Any = None, tracked: int | None = None) -> dict[str, Any]:
    """The [plant] table of a continuous python-control system (no direct feedthrough)."""
    s = _ss(sys, "plant")
    if not control.isctime(s, strict=True):
        raise ConfigError(f"plant: must be continuous (dt = 0), got dt = {s.dt}")
    if s.ninputs not in (1, 2) or (s.ninputs == 2 and Bd is not None):
        raise ConfigError(f"plant: needs 1 input (u), or 2 (u, then the load d), got {s.ninputs}")
    if np.any(np.asarray(s.D) != 0.0):
        raise ConfigError("plant: D must be 0 (no direct feedthrough from u to y)")
    B = np.asarray(s.B, dtype=float)
    table: dict[str, Any] = {"model": "statespace", "A": _rows(s.A), "B": _rows(B[:, :1]), "C": _rows(s.C)}
    if s.ninputs == 2:
        Bd = B[:, 1:]
    if Bd is not None:
        table["Bd"] = _rows(np.reshape(np.asarray(Bd, dtype=float), (-1, 1)))
    if tracked is not None:
        table["tracked"] = tracked
    return table


def controller_table(name: str, sys: Any, outputs: int, tracked: int) -> dict[str, Any]:
    """The [[controller]] table of a discrete python-control system, or of a dict."""
    if isinstance(sys, Mapping):
        return {"name": name} | dict(sys)
    s = _ss(sys, f"controller.{name}")
    if not control.isdtime(s, strict=True) or s.dt is True:
        raise ConfigError(f"controller.{name}: must be discrete with its period as dt, got dt = {s.dt}")
    if s.noutputs != 1:
        raise ConfigError(f"controller.{name}: must have one output (u), got {s.noutputs}")
    A, B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (s.A, s.B, s.C, s.D))
    if s.ninputs == 1:  # u = K(z) (r - y_tracked)
        e = np.zeros((1, outputs + 1))
        e[0, 0], e[0, 1 + tracked] = 1.0, -1.0
        B, D = B @ e, D @ e
    elif s.ninputs == outputs + 2:
        if D[0, -1] != 0.0:
            raise ConfigError(f"controller.{name}: D of the applied-u input must be 0 (u cannot depend on itself)")
        D = D[:, :-1]
    if A.size == 0:
        raise ConfigError(f"controller.{name}: needs at least one state (a static gain is a statespace with one idle state)")
    return {"name": name, "kind": "statespace", "h": float(s.dt), "A": _rows(A), "B": _rows(B), "C": _rows(C), "D": _rows(D)}


def config_from(
    plant: Any,
    controllers: Mapping[str, Any],
    *,
    Bd: Any = None,
    tracked: int | None = None,
    h: float | None = None,
    signals: Mapping[str, float] | None = None,
    fixed: Mapping[str, int] | None = None,
) -> Config:
    """A config from a python-control plant and controllers (name -> system or table)."""
    table = plant_table(plant, Bd=Bd, tracked=tracked)
    p = len(table["C"])
    t = p - 1 if tracked is None else tracked
    raw: dict[str, Any] = {"plant": table, "controller": [controller_table(n, c, p, t) for n, c in controllers.items()]}
    if h is not None:
        raw["sampling"] = {"h": h}
    if signals:
        raw["signals"] = dict(signals)
    if fixed:
        raw["fixed"] = dict(fixed)
    return config_from_dict(raw)


def design(cfg: Config) -> Design:
    return design_all(cfg)


def plan(d: Design, name: str, word: int = 32) -> Plan:
    return make_plan(realize_controller(d, name), word)


def generate(d: Design, out: str | Path) -> list[str]:
    """Write the C of every controller at 16 and 32 bits (and the manifest) into ``out``, all
    or nothing (a folder ctrlgen did not write is refused). Returns the relative paths."""
    files, _ = generate_files(d.config, d)
    write_tree(files, Path(out))
    return sorted(files)


def to_statespace(p: Plan) -> control.StateSpace:
    """The quantized controller (the real values of its integers) as a discrete state space
    with dt = h from the program inputs [r, y ..] to u, output limits inactive, rounding left
    out (its bound is ``p.error_bound``)."""
    prog = p.quantized_program()
    rows = program_rows(prog)
    ns, ni = len(prog.states), len(prog.inputs)
    nxt = [rows[prog.next_of(s)] for s in prog.states]
    A = np.array([r[:ns] for r in nxt]).reshape(ns, ns)
    B = np.array([r[ns : ns + ni] for r in nxt]).reshape(ns, ni)
    u = rows[p.u_var]
    return control.ss(A, B, u[:ns].reshape(1, ns), u[ns : ns + ni].reshape(1, ni), p.program.h, inputs=list(prog.inputs), outputs=["u"])
