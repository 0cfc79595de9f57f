"""A user's discrete controller in state-space form, as a program of assignments.

    u      := clamp(C x + D w)                    w = [r, y_1 .. y_p]
    x_next := A x + B [w; u]                      (B's last column: the applied u, optional)

The applied (limited) u enters the state update when B has one column more than D: an
observer-based controller then tracks what the actuator really got (no windup).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ctrlgen.realization.program import Assign, Program, _terms


@dataclass(frozen=True)
class DiscreteController:
    """x+ = A x + B [w; u], u = C x + D w with period h (w = [r, y_1 .. y_p])."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    h: float
    notes: tuple[str, ...] = ()
    """Entries of the given matrices taken as 0 (:func:`ctrlgen.design.plant.round_off`)."""

    @property
    def outputs(self) -> int:
        """p, the plant outputs the controller reads."""
        return self.D.shape[1] - 1

    @property
    def u_feedback(self) -> bool:
        return self.B.shape[1] == self.D.shape[1] + 1


def schur_basis(c: DiscreteController) -> DiscreteController:
    """The same controller in the real Schur basis of its A (x = Q x', Q orthogonal): A' = Q' A Q
    is quasi upper triangular with the poles on its diagonal, so each coefficient near 1 is a pole
    of its own and not a sum that cancels (a companion form's coefficients are the polynomial's,
    whose roots move by much more than their rounding)."""
    T, Q = scipy.linalg.schur(c.A, output="real")
    return DiscreteController(T, Q.T @ c.B, c.C @ Q, c.D, c.h)


def _state_assigns(c: DiscreteController, xs: list[str], w: tuple[str, ...], delta: bool) -> list[Assign]:
    """x_next = A x + B w (direct), or dx = (A - I) x + B w and x_next = x + dx (delta)."""
    m, p = c.A.shape[0], c.outputs
    out = []
    for i in range(m):
        a = c.A[i] - (np.eye(m)[i] if delta else 0.0)
        terms = _terms(
            *[(a[j], xs[j], f"A[{i}][{j}]" + (" - 1" if delta and i == j else "")) for j in range(m)],
            *[(c.B[i, j], w[j], f"B[{i}][{j}]") for j in range(p + 1)],
            *([(c.B[i, p + 1], "u", f"B[{i}][{p + 1}] (applied u)")] if c.u_feedback else []),
        )
        bw = "B [w; u]" if c.u_feedback else "B w"
        if not delta:
            out.append(Assign(f"{xs[i]}_next", terms, comment=f"x = A x + {bw}" if i == 0 else ""))
            continue
        out.append(Assign(f"d{xs[i]}", terms, comment=f"dx = (A - I) x + {bw}: the delta operator's increment" if i == 0 else ""))
        out.append(
            Assign(f"{xs[i]}_next", _terms((1.0, xs[i], "1"), (1.0, f"d{xs[i]}", "1")), comment="x = x + dx" if i == 0 else "")
        )
    return out


def measured_names(p: int) -> tuple[str, ...]:
    return tuple(f"y{i + 1}" for i in range(p))


def statespace_program(name: str, c: DiscreteController, limits: tuple[float, float], delta: bool = False) -> Program:
    m, p = c.A.shape[0], c.outputs
    xs = [f"x_{i}" for i in range(m)]
    w = ("r",) + measured_names(p)
    u_terms = _terms(
        *[(c.D[0, j], w[j], f"D[{j}]") for j in range(p + 1)],
        *[(c.C[0, j], xs[j], f"C[{j}]") for j in range(m)],
    )
    assigns = [Assign("u", u_terms, clamp=limits, comment="u = sat(C x + D w, u_min, u_max),  w = [r, y]")]
    assigns += _state_assigns(c, xs, w, delta)
    describe = {"r": "reference for the tracked output", "u": "control signal (held over the period)"}
    describe |= {y: f"measured {y}" for y in measured_names(p)} | {x: f"controller state {x}" for x in xs}
    return Program(
        controller=name,
        realization="delta" if delta else "direct",
        inputs=w,
        states=tuple(xs),
        assigns=tuple(assigns),
        outputs=(("u", "u"),),
        hold=("u", "u"),
        h=c.h,
        describe=describe,
    )


class StateSpaceReference:
    """The controller in matrix form (an implementation independent of the program)."""

    def __init__(self, c: DiscreteController, u_min: float, u_max: float):
        self.c, self.u_min, self.u_max = c, u_min, u_max
        self.reset()

    def reset(self) -> None:
        self.x = np.zeros(self.c.A.shape[0])

    def step(self, r: float, y) -> float:
        c = self.c
        w = np.concatenate([[float(r)], np.atleast_1d(np.asarray(y, dtype=float))])
        u = float(min(max(float(c.C[0] @ self.x + c.D[0] @ w), self.u_min), self.u_max))
        full = np.concatenate([w, [u]]) if c.u_feedback else w
        self.x = c.A @ self.x + c.B @ full
        return u
