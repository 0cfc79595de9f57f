"""The ECP Model 210 two-mass-spring plant (thesis chapter 2).

States are the thesis's scaled ones, x = [y1, sqrt(m1/k) y1', y2, sqrt(m2/k) y2'], and the
input is the thesis's u with B = [0, 1/sqrt(m1), 0, 0] (physically u = F / sqrt(k); see the
errata). The transfer function to y2 is Kp / (s (s + a) (s^2 + 2 zeta_p omega_p s + omega_p^2)),
and its parameters are computed from the model, never taken from the rounded print.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ctrlgen.config_sections import PlantConfig
from ctrlgen.errors import DesignError
from ctrlgen.exact import charpoly, matrix_power, mm, polyroots

ROUND_OFF = 1e-12
"""An entry below this fraction of its matrix's largest is rounding noise (of the computation
that made the matrix, such as a basis change), not a design value: it is taken as 0."""


def round_off(M: np.ndarray, name: str) -> tuple[np.ndarray, tuple[str, ...]]:
    """``M`` with its rounding-noise entries (:data:`ROUND_OFF`) set to 0, and a note for each."""
    M = np.array(M, dtype=float)
    tiny = (M != 0.0) & (np.abs(M) < ROUND_OFF * float(np.abs(M).max(initial=0.0)))
    notes = tuple(
        f"{name}[{i}][{j}] = {M[i, j]:.3g}: below {ROUND_OFF:g} of the matrix's largest entry, taken as 0 (rounding noise)"
        for i, j in zip(*np.nonzero(tiny))
    )
    M[tiny] = 0.0
    return M, notes


def output_row(name: str, tracked: int) -> int:
    """The row of the plant's C a controller signal refers to: ``r`` and ``y`` the tracked
    output's, ``y<i>`` row i - 1."""
    return tracked if name in ("r", "y") else int(name[1:]) - 1


THESIS_U_UNIT = "sqrt(N m)"
"""The thesis's plant input u = F / sqrt(k) (F in N, k in N/m; see the errata on B)."""


@dataclass(frozen=True)
class Signals:
    """The names and units of a plant's control input, load disturbance and measured outputs
    (the C's struct fields stay u, y1 .. yp: these are what the headers, tables and plots say)."""

    u: tuple[str, str] = ("u", THESIS_U_UNIT)
    load: tuple[str, str] = ("d", THESIS_U_UNIT)  # on the plant input, in u's unit
    outputs: tuple[tuple[str, str], ...] = (("y1", "m"), ("y2", "m"))

    @staticmethod
    def unnamed(outputs: int) -> Signals:
        """A state-space plant's signals when the config names none: no units."""
        return Signals(("u", ""), ("d", ""), tuple((f"y{i + 1}", "") for i in range(outputs)))

    def unit(self, sig: str, tracked: int) -> str:
        """The unit of a signal of the controller's structs: u, u_start, du in u's; r and y (the
        tracked output) in the tracked output's; y1 .. yp in their own."""
        if sig in ("u", "u_start", "du"):
            return self.u[1]
        return self.outputs[output_row(sig, tracked)][1]


@dataclass(frozen=True)
class Plant:
    """Continuous-time plant and the parameters of its transfer function to y2.

    Attributes
    ----------
    A, B, C : ndarray
        4x4, 4x1, 2x4 state-space matrices (outputs y1, y2).
    Kp, a, omega_p, zeta_p : float
        G_p(s) = Kp / (s (s + a) (s^2 + 2 zeta_p omega_p s + omega_p^2)).
    b : float
        Kp / omega_p^2, the gain of the simplified model b / (s (s + a)) (thesis 3.1).
    c1, c2 : float
        sqrt(m1/k), sqrt(m2/k): the velocity scalings (used by the feedforward model).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    Kp: float
    a: float
    omega_p: float
    zeta_p: float
    b: float
    c1: float
    c2: float
    thesis: bool = True
    """The thesis's ECP 210 above (its designs, its rest model: both positions at r, u = -d,
    and the thesis scenario's metrics apply); False: a state-space plant (any A, B, Bd, C;
    Kp .. c2 are nan)."""
    Bd: np.ndarray | None = None
    """Input of the load disturbance (n x 1); None: the control input B."""
    tracked: int = 1
    """Row of C that follows the reference r (y2 for the ECP 210)."""
    signals: Signals = Signals()
    """Names and units of u, the load and the outputs."""
    notes: tuple[str, ...] = ()
    """Entries of the given matrices taken as 0 (:func:`round_off`)."""

    def unit(self, sig: str) -> str:
        """The unit of a signal of the controller's structs (:meth:`Signals.unit`)."""
        return self.signals.unit(sig, self.tracked)

    @property
    def tracked_name(self) -> str:
        """The tracked output's name (y2 on the ECP 210)."""
        return self.signals.outputs[self.tracked][0]

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def p(self) -> int:
        return self.C.shape[0]

    @property
    def B_load(self) -> np.ndarray:
        return self.B if self.Bd is None else self.Bd

    @property
    def C2(self) -> np.ndarray:
        """Row of C that measures y2 (1x4)."""
        return self.C[1:2, :]

    def denominator(self) -> np.ndarray:
        """Coefficients of s (s + a) (s^2 + 2 zeta_p omega_p s + omega_p^2), highest first."""
        quad = [1.0, 2.0 * self.zeta_p * self.omega_p, self.omega_p**2]
        return np.polymul(np.polymul([1.0, 0.0], [1.0, self.a]), quad)


def two_mass_plant(p: PlantConfig) -> Plant:
    """Build the plant from physical parameters.

    Parameters
    ----------
    p : PlantConfig
        k, m1, m2, c1, c2 (all positive).

    Returns
    -------
    Plant

    References
    ----------
    Thesis 2.2 (state equations and transfer function).
    """
    w1 = np.sqrt(p.k / p.m1)
    w2 = np.sqrt(p.k / p.m2)
    A = np.array(
        [
            [0.0, w1, 0.0, 0.0],
            [-w1, -p.c1 / p.m1, w1, 0.0],
            [0.0, 0.0, 0.0, w2],
            [w2, 0.0, -w2, -p.c2 / p.m2],
        ]
    )
    B = np.array([[0.0], [1.0 / np.sqrt(p.m1)], [0.0], [0.0]])
    C = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
    # Relative degree 4 from u to y2, so the numerator is the constant Markov parameter.
    Kp = float(mm(C[1], matrix_power(A, 3), B)[0])
    # [1, 0, 1, 0] spans the kernel of A (rigid-body mode): det(sI - A) = s * cubic(s).
    cubic = charpoly(A)[:-1]
    roots = polyroots(cubic)
    a, omega_p, zeta_p = _split_poles(roots)
    return Plant(
        A=A,
        B=B,
        C=C,
        Kp=Kp,
        a=a,
        omega_p=omega_p,
        zeta_p=zeta_p,
        b=Kp / omega_p**2,
        c1=float(np.sqrt(p.m1 / p.k)),
        c2=float(np.sqrt(p.m2 / p.k)),
    )


def _split_poles(roots: np.ndarray) -> tuple[float, float, float]:
    """Split the three non-zero poles into -a and a quadratic (omega_p, zeta_p).

    With a complex pair, -a is the real pole. With three real poles (an overdamped plant) the
    slowest one is -a and the other two form the quadratic (zeta_p > 1).
    """
    if np.any(roots.real >= 0.0):
        raise DesignError("plant: the non-rigid-body poles must be stable (check plant.c1, plant.c2)")
    imag = np.abs(roots.imag)
    if imag.max() > 1e-9 * np.abs(roots).max():
        real = roots[np.argmin(imag)].real
        pair = roots[np.argmax(imag)]
        omega = float(abs(pair))
        return float(-real), omega, float(-pair.real / omega)
    r = np.sort(roots.real)[::-1]  # slowest first
    omega = float(np.sqrt(r[1] * r[2]))
    return float(-r[0]), omega, float(-(r[1] + r[2]) / (2.0 * omega))


def statespace_plant(A, B, C, Bd=None, tracked: int | None = None, signals: Signals | None = None) -> Plant:
    """A continuous plant x' = A x + B u + Bd d, y = C x (any n >= 1 states, p >= 1 outputs);
    ``tracked`` (default the last row of C) is the output that follows r. The shapes are
    checked by the config (and :mod:`ctrlgen.api`); here they are only converted."""
    (A, na), (B, nb), (C, nc) = (round_off(m, k) for m, k in ((A, "plant.A"), (B, "plant.B"), (C, "plant.C")))
    Bd, nd = round_off(Bd, "plant.Bd") if Bd is not None else (None, ())
    nan = float("nan")
    return Plant(
        A=A,
        B=B.reshape(-1, 1),
        C=C.reshape(-1, A.shape[0]),
        Kp=nan,
        a=nan,
        omega_p=nan,
        zeta_p=nan,
        b=nan,
        c1=nan,
        c2=nan,
        thesis=False,
        Bd=None if Bd is None else np.array(Bd, dtype=float).reshape(-1, 1),
        tracked=C.reshape(-1, A.shape[0]).shape[0] - 1 if tracked is None else int(tracked),
        signals=signals or Signals.unnamed(C.reshape(-1, A.shape[0]).shape[0]),
        notes=na + nb + nc + nd,
    )
