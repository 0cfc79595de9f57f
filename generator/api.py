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

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import control
import numpy as np

from ctrlgen.codegen.outdir import write_tree
from ctrlgen.config import Config, config_from_dict
from ctrlgen.design.designs import Design
from ctrlgen.errors import ConfigError, describe
from ctrlgen.fixed.arith import WORDS
from ctrlgen.fixed.linear import program_rows
from ctrlgen.fixed.plan import Plan
from ctrlgen.pipeline import design_all, generate_files, plan_controller
from ctrlgen.validate import show


def _ss(sys: Any, what: str) -> control.StateSpace:
    """A python-control system as a state space; TypeError for anything else, python-control's
    own refusal (an improper transfer function) as a ConfigError naming ``what``."""
    if isinstance(sys, control.StateSpace):
        return sys
    if not isinstance(sys, control.TransferFunction):
        raise TypeError(f"{what}: must be a control.StateSpace or control.TransferFunction, got {type(sys).__name__}")
    try:
        return control.ss(sys)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        raise ConfigError(f"{what}: python-control cannot make it a state space ({describe(exc)})") from None


def _check(cond: bool, error: type[Exception], message: str) -> None:
    if not cond:
        raise error(message)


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
        table["Bd"] = _column(Bd, s.nstates)
    if tracked is not None:
        _check(
            isinstance(tracked, int) and not isinstance(tracked, bool),
            TypeError,
            f"tracked: must be an integer (a row of the plant's C), got {type(tracked).__name__}",
        )
        _check(
            0 <= tracked < s.noutputs,
            ValueError,
            f"tracked: must be in 0..{s.noutputs - 1} (the plant has {s.noutputs} outputs), got {tracked}",
        )
        table["tracked"] = tracked
    return table


def _column(Bd: Any, n: int) -> list[list[float]]:
    """Bd as an n x 1 column of finite numbers."""
    try:
        col = np.asarray(Bd, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"Bd: must be an array of {n} numbers ({describe(exc)})") from None
    _check(col.size == n, ValueError, f"Bd: must have {n} entries (one per plant state), got shape {col.shape}")
    return _rows(col.reshape(n, 1))


def controller_table(name: str, sys: Any, outputs: int, tracked: int) -> dict[str, Any]:
    """The [[controller]] table of a discrete python-control system, or of a dict."""
    _check(isinstance(name, str), TypeError, f"controllers: the keys must be names (str), got {type(name).__name__}")
    if isinstance(sys, Mapping):
        _check("name" not in sys, ValueError, f"controllers[{name!r}]: the table's name is its key; leave 'name' out")
        return {"name": name} | dict(sys)
    s = _ss(sys, f"controllers[{name!r}]")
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
        raise ConfigError(f"controller.{name}: needs at least one state that u depends on (a static gain is not supported)")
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
    """A config from a python-control plant and controllers (name -> system or table).

    Raises TypeError or ValueError (ConfigError) naming the argument and what it must be."""
    _check(
        isinstance(controllers, Mapping) and len(controllers) > 0,
        TypeError,
        f"controllers: must be a non-empty dict of name -> system or table, got {type(controllers).__name__}",
    )
    for arg, v in (("signals", signals), ("fixed", fixed)):
        _check(v is None or isinstance(v, Mapping), TypeError, f"{arg}: must be a dict of [{arg}] keys, got {type(v).__name__}")
    _check(
        h is None or (isinstance(h, (int, float)) and not isinstance(h, bool)),
        TypeError,
        f"h: must be a number (s), got {type(h).__name__}",
    )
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
    _check(
        isinstance(cfg, Config),
        TypeError,
        f"cfg: must be a ctrlgen Config (from config_from or ctrlgen.config.load_config), got {type(cfg).__name__}",
    )
    return design_all(cfg)


def _design_arg(d: Any) -> None:
    _check(isinstance(d, Design), TypeError, f"d: must be a Design (from design(cfg)), got {type(d).__name__}")


def plan(d: Design, name: str, word: int = 32) -> Plan:
    _design_arg(d)
    _check(isinstance(name, str), TypeError, f"name: must be a controller name (str), got {type(name).__name__}")
    _check(
        name in d.controllers, ValueError, f"name: {show(name)} is not a controller of the design (known: {', '.join(d.names)})"
    )
    _check(
        isinstance(word, int) and not isinstance(word, bool),
        TypeError,
        f"word: must be an integer {WORDS.start}..{WORDS.stop - 1}, got {type(word).__name__} {show(word)}",
    )
    _check(
        word in WORDS, ValueError, f"word: must be in {WORDS.start}..{WORDS.stop - 1} (C is generated for 16 and 32), got {word}"
    )
    return plan_controller(d, name, word)


def generate(d: Design, out: str | Path, word: int | None = None, controller: str | None = None) -> list[str]:
    """Write the C (and the manifest) into ``out``, all or nothing (a folder ctrlgen did not
    write is refused): every controller, or ``controller``, at 16 and 32 bits, or at ``word``
    (a controller that fits only one word length is generated at that one). Returns the
    relative paths."""
    _design_arg(d)
    _check(
        isinstance(out, (str, os.PathLike)) and str(out) != "",
        TypeError,
        f"out: must be a folder path (str or os.PathLike), got {type(out).__name__} {show(out)}",
    )
    _check(word in (None, 16, 32), ValueError, f"word: must be 16 or 32 (or None: both), got {show(word)}")
    _check(
        controller is None or controller in d.controllers,
        ValueError,
        f"controller: must be one of {', '.join(d.controllers)} (or None: all), got {show(controller)}",
    )
    files, _ = generate_files(
        d.config, d, controllers=None if controller is None else [controller], words=None if word is None else [word]
    )
    write_tree(files, Path(out))
    return sorted(files)


def to_statespace(p: Plan) -> control.StateSpace:
    """The quantized controller (the real values of its integers) as a discrete state space
    with dt = h from the program inputs [r, y ..] to u, output limits inactive, rounding left
    out (its bound is ``p.error_bound``)."""
    _check(isinstance(p, Plan), TypeError, f"p: must be a Plan (from plan(d, name, word)), got {type(p).__name__}")
    prog = p.quantized_program()
    rows = program_rows(prog)
    ns, ni = len(prog.states), len(prog.inputs)
    nxt = [rows[prog.next_of(s)] for s in prog.states]
    A = np.array([r[:ns] for r in nxt]).reshape(ns, ns)
    B = np.array([r[ns : ns + ni] for r in nxt]).reshape(ns, ni)
    u = rows[p.u_var]
    return control.ss(
        A, B, u[:ns].reshape(1, ns), u[ns : ns + ni].reshape(1, ni), p.program.h, inputs=list(prog.inputs), outputs=["u"]
    )
