"""Reference model and feedforward of thesis 4.3 ("Feedforward").

x1m follows u_c through alpha^2 / (s + alpha)^2, x3m follows x1m through beta^2 / (s + beta)^2,
with x2m, x4m scaled like the plant's velocity states (c1 = sqrt(m1/k), c2 = sqrt(m2/k)).
u_ff = G_m1 / Gbar_p u_c with Gbar_p = b / (s (s + a)), that is
u_ff = (1/b)(x1m'' + a x1m'), which gives

    C_m = [-alpha^2 / b, (a - 2 alpha) / (c1 b), 0, 0],   D_m = alpha^2 / b.

The thesis prints C_m(2) = (a - 2 alpha) / (c1 alpha^2); that is a typo (errata): with it the
plant settles at 1.8 under feedforward alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ctrlgen.design.plant import Plant
from ctrlgen.design.sampling import zoh


@dataclass(frozen=True)
class ReferenceModel:
    """Continuous model (A_m, B_m, C_m, D_m) and its ZOH sampling (Phi_m, Gamma_m)."""

    A_m: np.ndarray
    B_m: np.ndarray
    C_m: np.ndarray
    D_m: float
    Phi_m: np.ndarray
    Gamma_m: np.ndarray


def reference_model(plant: Plant, alpha: float, beta: float, h: float) -> ReferenceModel:
    """Build the feedforward reference model for speeds alpha (mass 1) and beta (mass 2).

    References
    ----------
    Thesis 4.3, "Feedforward"; errata on C_m(2).
    """
    c1, c2 = plant.c1, plant.c2
    A_m = np.array(
        [
            [0.0, 1.0 / c1, 0.0, 0.0],
            [-(alpha**2) * c1, -2.0 * alpha, 0.0, 0.0],
            [0.0, 0.0, 0.0, 1.0 / c2],
            [beta**2 * c2, 0.0, -(beta**2) * c2, -2.0 * beta],
        ]
    )
    B_m = np.array([[0.0], [alpha**2 * c1], [0.0], [0.0]])
    C_m = np.array([[-(alpha**2) / plant.b, (plant.a - 2.0 * alpha) / (c1 * plant.b), 0.0, 0.0]])
    D_m = alpha**2 / plant.b
    s = zoh(A_m, B_m, h)
    return ReferenceModel(A_m=A_m, B_m=B_m, C_m=C_m, D_m=float(D_m), Phi_m=s.Phi, Gamma_m=s.Gamma)
