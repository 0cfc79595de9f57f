"""The closed loop of a program and the exact sampled plant, as one linear system.

With the output limits inactive every program variable is a linear function of the
controller states, the inputs and the rounding errors. Closing the loop with the plant

    x_{k+1} = Phi x_k + (Gamma - Gamma1/h) u_start + (Gamma1/h) u_end + Gamma d_k,

(u_start = u_end for a zero-order hold; (u_k, u_{k+1}) for the PFOH ramp) and the
measurements y = C x + n gives X_{k+1} = A X_k + B w_k, z_k = C X_k + D w_k with state
X = [x; controller states], inputs w = [r, d, n per measurement, e per assignment, q per input]
and outputs z = every program variable, then the plant's outputs y1 .. yp (C x).

``e_<target>`` is the rounding error of an assignment and ``q_<input>`` the quantization of an
input; the disturbance d is held constant over each period. An assignment with rounding-error
feedback has a residue state (-e of the last step) added to its sum.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ctrlgen.design.plant import Plant, output_row
from ctrlgen.design.sampling import pfoh
from ctrlgen.realization.program import Program


def measured_row(plant: Plant, name: str) -> int:
    """Row of the plant's C a program input reads: ``y`` the tracked output, ``y<i>`` row i - 1."""
    return output_row(name, plant.tracked)


def plant_outputs(plant: Plant) -> tuple[str, ...]:
    """The loop model's names of the plant outputs: plant_y1 .. plant_yp."""
    return tuple(f"plant_y{i + 1}" for i in range(plant.p))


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
        from ctrlgen.design.poles import eig_poles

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
    n = plant.n
    ns, ni = len(p.states), len(p.inputs)
    errs = error_inputs(p)
    meas = p.measures
    inputs = ("r", "d") + tuple(f"n_{m}" for m in meas) + errs
    nw = len(inputs)
    rows = program_rows(p)
    names = p.variables
    ys = plant_outputs(plant)

    def closed(row: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(row over X = [x; xc], row over w) of a variable."""
        cx = np.zeros(n + ns)
        dw = np.zeros(nw)
        cx[n:] = row[:ns]
        for k, i in enumerate(p.inputs):
            c = row[ns + k]
            if i == "r":
                dw[0] += c
            else:
                cx[:n] += c * plant.C[measured_row(plant, i)]
                dw[inputs.index(f"n_{i}")] += c
        dw[2 + len(meas) :] += row[ns + ni :]
        return cx, dw

    Cz = np.zeros((len(names) + len(ys), n + ns))
    Dz = np.zeros((len(names) + len(ys), nw))
    for k, v in enumerate(names):
        Cz[k], Dz[k] = closed(rows[v])
    Cz[len(names) :, :n] = plant.C
    A = np.zeros((n + ns, n + ns))
    B = np.zeros((n + ns, nw))
    start, end = p.hold
    if start == end:
        gs, ge = s.Gamma[:, 0], np.zeros(n)
    else:
        gs, ge = (s.Gamma - s.Gamma1 / p.h)[:, 0], (s.Gamma1 / p.h)[:, 0]
    cs, ds = closed(rows[start])
    ce, de = closed(rows[end])
    A[:n] = np.pad(s.Phi, ((0, 0), (0, ns))) + np.outer(gs, cs) + np.outer(ge, ce)
    B[:n] = np.outer(gs, ds) + np.outer(ge, de)
    B[:n, 1] += s.Gamma[:, 0] if plant.Bd is None else pfoh(plant.A, plant.Bd, p.h).Gamma[:, 0]
    for k, st in enumerate(p.states):
        A[n + k], B[n + k] = closed(rows[p.next_of(st)])
    return LoopModel(A=A, B=B, C=Cz, D=Dz, outputs=names + ys, inputs=inputs)
