"""A kind's program in a realization: the checks of the program, the rest point of the
difference forms (:mod:`ctrlgen.realization.rest`) and the converter words of [io]
(:mod:`ctrlgen.realization.io`). The registry (:mod:`ctrlgen.kinds`) supplies the program."""

from __future__ import annotations

from dataclasses import replace

from ctrlgen.design.designs import Design
from ctrlgen.design.plant import Plant
from ctrlgen.realization.io import with_io
from ctrlgen.realization.program import REALIZATIONS, WHICH_APPLY, Program, check_program, realizations_for
from ctrlgen.realization.rest import rest_vectors


def check_realization(d: Design, controller: str, realization: str) -> None:
    """``realization`` is one of :data:`REALIZATIONS` that applies to ``controller`` of ``d``."""
    if realization not in REALIZATIONS:
        raise ValueError(f"unknown realization {realization!r} (known: {', '.join(REALIZATIONS)})")
    if realization not in realizations_for(d, controller):
        raise ValueError(
            f"realization {realization!r} does not apply to {controller} (here: {', '.join(realizations_for(d, controller))}; {WHICH_APPLY})"
        )


def finish_program(d: Design, controller: str, p: Program, realization: str) -> Program:
    """The kind's program ``p`` of ``controller`` checked and made ``realization``: the rest
    point of the difference forms, and the converter words of [io]."""
    check_program(p)
    if not d.plant.thesis:
        p = replace(p, describe=p.describe | _signal_words(p, d.plant))
    if realization == "difference":
        rest = rest_vectors(p)
        # the positions (rest value r, independent of the load) share one format, so that
        # their differences are exact and the rest point is one integer for all of them
        rho_u = dict(rest[1]) if len(rest) > 1 else {}
        pos = [v for v, x in (rest[0] if rest else ()) if x == 1 and rho_u.get(v) == 0]
        pairs = tuple((a, b) for a, b in zip(pos, pos[1:]))
        p = replace(p, realization=realization, rest=rest, same_format=p.same_format + pairs)
    io = d.config.io_for(controller)
    if io.enabled:
        where = "io" if io is d.config.io else f"controller.{controller}.io"
        p = with_io(p, io, d.plant.tracked, where)
    return p


def _signal_words(p: Program, plant: Plant) -> dict[str, str]:
    """What the header says of r, y, y1 .. yp and u on a plant of one's own: the names [plant]
    gives them (the struct fields keep their names)."""
    names = [n for n, _ in plant.signals.outputs]
    out = {"r": f"reference for {plant.tracked_name}", "y": f"measured {plant.tracked_name}"}
    out |= {f"y{i + 1}": f"measured {n}" for i, n in enumerate(names)}
    u = plant.signals.u[0]
    if u != "u":
        out["u"] = f"control signal {u} (held over the period)"
    return {k: v for k, v in out.items() if k in p.variables}
