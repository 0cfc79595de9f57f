"""The closed loop of a program and the exact sampled plant, as one linear system.

With the output limits inactive every program variable is a linear function of the
controller states, the inputs and the rounding errors. Closing the loop with the plant

    x_{k+1} = Phi x_k + (Gamma - Gamma1/h) u_start + (Gamma1/h) u_end + Gamma d_k,

(u_start = u_end for a zero-order hold; (u_k, u_{k+1}) for the PFOH ramp) and the
measurements y = C x + n gives X_{k+1} = A X_k + B w_k, z_k = C X_k + D w_k with state
X = [x; controller states], inputs w = [r, d, n per measurement, e per assignment, q per input]
and outputs z = every program variable, then the plant's y1 and y2.

``e_<target>`` is the rounding error of an assignment and ``q_<input>`` the quantization of an
input; the disturbance d is held constant over each period. An assignment with rounding-error
feedback has a residue state (-e of the last step) added to its sum.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .plant import Plant
from .realization import Program
from .sampling import pfoh

MEASURED_ROW = {"y": 1, "y1": 0, "y2": 1}


@dataclass(frozen=True)
class LoopModel:
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    outputs: tuple[str, ...]
    inputs: tuple[str, ...]

    @property
    def exogenous(self) -> tuple[str, ...]:
        return tuple(i for i in self.inputs if not i.startswith(("e_", "q_")))

    def out(self, name: str) -> int:
        return self.outputs.index(name)

    def inp(self, name: str) -> int:
        return self.inputs.index(name)

    def poles(self, h: float) -> np.ndarray:
        from .poles import eig_poles

        return eig_poles(self.A, h)


def error_inputs(p: Program) -> tuple[str, ...]:
    return tuple(f"e_{a.target}" for a in p.assigns) + tuple(f"q_{i}" for i in p.inputs)


def program_rows(p: Program) -> dict[str, np.ndarray]:
    """Each variable as a row over [states, inputs, errors] (errors as in error_inputs)."""
    ns, ni = len(p.states), len(p.inputs)
    errs = error_inputs(p)
    n = ns + ni + len(errs)
    rows: dict[str, np.ndarray] = {}
    for k, s in enumerate(p.states):
        rows[s] = np.eye(n)[k]
    for k, i in enumerate(p.inputs):
        rows[i] = np.eye(n)[ns + k] + np.eye(n)[ns + ni + errs.index(f"q_{i}")]
    for a in p.assigns:
        e = np.eye(n)[ns + ni + errs.index(f"e_{a.target}")]
        row = e.copy()
        for t in a.terms:
            row = row + t.coef * rows[t.var]
        if a.residue:
            # rounding-error feedback: the residue of the last step (-e_{k-1}) is added before
            # rounding, and this step's residue is -e_k: the error enters as e_k - e_{k-1}
            row = row + rows[a.residue]
            rows[p.next_of(a.residue)] = -e
        rows[a.target] = row
    return rows


def loop_model(p: Program, plant: Plant) -> LoopModel:
    """Closed loop of program ``p`` and ``plant`` sampled at ``p.h``."""
    s = pfoh(plant.A, plant.B, p.h)
    ns, ni = len(p.states), len(p.inputs)
    errs = error_inputs(p)
    meas = p.measures
    inputs = ("r", "d") + tuple(f"n_{m}" for m in meas) + errs
    nw = len(inputs)
    rows = program_rows(p)
    names = p.variables

    def closed(row: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(row over X = [x; xc], row over w) of a variable."""
        cx = np.zeros(4 + ns)
        dw = np.zeros(nw)
        cx[4:] = row[:ns]
        for k, i in enumerate(p.inputs):
            c = row[ns + k]
            if i == "r":
                dw[0] += c
            else:
                cx[:4] += c * plant.C[MEASURED_ROW[i]]
                dw[inputs.index(f"n_{i}")] += c
        dw[2 + len(meas) :] += row[ns + ni :]
        return cx, dw

    Cz = np.zeros((len(names) + 2, 4 + ns))
    Dz = np.zeros((len(names) + 2, nw))
    for k, v in enumerate(names):
        Cz[k], Dz[k] = closed(rows[v])
    Cz[len(names) :, :4] = plant.C
    A = np.zeros((4 + ns, 4 + ns))
    B = np.zeros((4 + ns, nw))
    start, end = p.hold
    if start == end:
        gs, ge = s.Gamma[:, 0], np.zeros(4)
    else:
        gs, ge = (s.Gamma - s.Gamma1 / p.h)[:, 0], (s.Gamma1 / p.h)[:, 0]
    cs, ds = closed(rows[start])
    ce, de = closed(rows[end])
    A[:4] = np.pad(s.Phi, ((0, 0), (0, ns))) + np.outer(gs, cs) + np.outer(ge, ce)
    B[:4] = np.outer(gs, ds) + np.outer(ge, de)
    B[:4, 1] += s.Gamma[:, 0]
    for k, st in enumerate(p.states):
        A[4 + k], B[4 + k] = closed(rows[p.next_of(st)])
    return LoopModel(A=A, B=B, C=Cz, D=Dz, outputs=names + ("plant_y1", "plant_y2"), inputs=inputs)
