"""Three plants that are not the two-mass system, with controllers designed in python-control.

- DC motor position (2 states, angle measured) with a PID given by its gains.
- Three masses on springs (6 states, the first and last positions measured, the last one
  tracked) with an LQG (Kalman predictor + LQ + integral action) designed in python-control.
- A magnetic levitation plant, open-loop unstable (poles +-20 rad/s), the load a force on its
  own input Bd, with an observer-based controller that is told the applied u.

``python tests/lti_examples.py`` writes the configs of examples/ from these designs.
"""

from __future__ import annotations

from pathlib import Path

import control
import numpy as np

SIGNALS = {"r_max": 1.0, "d_max": 0.1, "n_max": 0.01}

MOTOR_PID = {"Kc": 3.0, "Ti": 2.0, "Td": 0.1, "N": 10.0, "beta": 1.0}


def motor() -> control.StateSpace:
    """theta' = omega, omega' = (K u - omega) / tau with K = 2, tau = 0.5 s; y = theta."""
    return control.ss([[0.0, 1.0], [0.0, -2.0]], [[0.0], [4.0]], [[1.0, 0.0]], [[0.0]])


def three_mass(k: float = 20.0, c: float = 0.2) -> control.StateSpace:
    """x = [p1, v1, p2, v2, p3, v3]; force u on mass 1; y = [p1, p3]."""
    A = np.zeros((6, 6))
    for i in range(3):
        A[2 * i, 2 * i + 1] = 1.0
    K = np.array([[-k, k, 0.0], [k, -2 * k, k], [0.0, k, -k]])
    for i in range(3):
        for j in range(3):
            A[2 * i + 1, 2 * j] = K[i, j]
            A[2 * i + 1, 2 * j + 1] = c * K[i, j] / k
    B = np.zeros((6, 1))
    B[1, 0] = 1.0
    C = np.zeros((2, 6))
    C[0, 0] = C[1, 4] = 1.0
    return control.ss(A, B, C, np.zeros((2, 1)))


def maglev(a: float = 400.0, b: float = 20.0) -> tuple[control.StateSpace, np.ndarray]:
    """z'' = a z + b u + d (linearized about the hover point): unstable pole at +sqrt(a)."""
    plant = control.ss([[0.0, 1.0], [a, 0.0]], [[0.0], [b]], [[1.0, 0.0]], [[0.0]])
    return plant, np.array([[0.0], [1.0]])


def observer_lq(plant: control.StateSpace, h: float, tracked: int, q_int: float, r_u: float, w_proc: float) -> control.StateSpace:
    """Kalman predictor + LQ with integral action on the tracked output, as a discrete state
    space from [r, y_1 .. y_p, applied u] to u (state [xhat; integral])."""
    sd = control.c2d(plant, h, "zoh")
    Phi, Gam, C = (np.asarray(m) for m in (sd.A, sd.B, sd.C))
    n, p = Phi.shape[0], C.shape[0]
    Ct = C[tracked : tracked + 1]
    Aa = np.block([[Phi, np.zeros((n, 1))], [-h * Ct, np.ones((1, 1))]])
    Ba = np.vstack([Gam, np.zeros((1, 1))])
    Q = np.diag(np.r_[np.ones(n), q_int])
    La, _, _ = control.dlqr(Aa, Ba, Q, r_u * np.eye(1))
    Kt, _, _ = control.dlqr(Phi.T, C.T, w_proc * Gam @ Gam.T + 1e-6 * np.eye(n), 1e-4 * np.eye(p))
    Kp = Kt.T  # predictor gain: Phi - Kp C is stable
    L, Li = La[:, :n], La[:, n:]
    A = np.block([[Phi - Kp @ C, np.zeros((n, 1))], [np.zeros((1, n)), np.ones((1, 1))]])
    e_t = np.zeros((1, p))
    e_t[0, tracked] = 1.0
    # w = [r, y, u_applied]: the estimator is told the applied u, the integrator r - y_tracked
    B = np.block([[np.zeros((n, 1)), Kp, Gam], [h * np.ones((1, 1)), -h * e_t, np.zeros((1, 1))]])
    Cc = np.hstack([-L, -Li])
    D = np.zeros((1, p + 2))
    return control.ss(A, B, Cc, D, h)


def three_mass_lqg(h: float = 0.02) -> control.StateSpace:
    return observer_lq(three_mass(), h, tracked=1, q_int=10.0, r_u=0.1, w_proc=1.0)


def maglev_observer(h: float = 0.01) -> control.StateSpace:
    plant, _ = maglev()
    return observer_lq(plant, h, tracked=0, q_int=100.0, r_u=0.01, w_proc=1.0)


# --- configs -----------------------------------------------------------------------------


def _toml_matrix(m) -> str:
    m = np.atleast_2d(np.asarray(m, dtype=float))
    return "[" + ", ".join("[" + ", ".join(repr(float(x)) for x in row) + "]" for row in m) + "]"


def statespace_toml(plant: control.StateSpace, controllers: str, *, Bd=None, tracked=None, h: float, u_lim: float) -> str:
    lines = ["[plant]", 'model = "statespace"', f"A = {_toml_matrix(plant.A)}", f"B = {_toml_matrix(plant.B)}"]
    if Bd is not None:
        lines.append(f"Bd = {_toml_matrix(Bd)}")
    lines.append(f"C = {_toml_matrix(plant.C)}")
    if tracked is not None:
        lines.append(f"tracked = {tracked}")
    lines += ["", "[sampling]", f"h = {h!r}", "", "[signals]"]
    lines += [f"{k} = {v!r}" for k, v in SIGNALS.items()] + [f"u_min = {-u_lim!r}", f"u_max = {u_lim!r}", ""]
    return "\n".join(lines) + controllers


def controller_toml(name: str, k: control.StateSpace) -> str:
    """A [[controller]] table of kind statespace: x+ = A x + B w (+ applied u), u = C x + D w
    (D without the applied-u column, which must be 0)."""
    D = np.asarray(k.D)[:, : k.ninputs - 1] if k.ninputs > 0 else k.D
    return "\n".join(
        [
            "[[controller]]",
            f'name = "{name}"',
            'kind = "statespace"',
            f"h = {float(k.dt)!r}",
            f"A = {_toml_matrix(k.A)}",
            f"B = {_toml_matrix(k.B)}",
            f"C = {_toml_matrix(k.C)}",
            f"D = {_toml_matrix(D)}",
            "",
        ]
    )


def motor_toml() -> str:
    table = (
        "\n".join(["[[controller]]", 'name = "motor_pid"', 'kind = "pid"'] + [f"{k} = {v!r}" for k, v in MOTOR_PID.items()])
        + "\n"
    )
    return statespace_toml(motor(), table, h=0.01, u_lim=24.0)


def three_mass_toml() -> str:
    return statespace_toml(three_mass(), controller_toml("mass3_lqg", three_mass_lqg()), tracked=1, h=0.02, u_lim=100.0)


def maglev_toml() -> str:
    plant, Bd = maglev()
    return statespace_toml(plant, controller_toml("maglev_obs", maglev_observer()), Bd=Bd, h=0.01, u_lim=100.0)


CONFIGS = {"dc_motor_pid.toml": motor_toml, "three_mass_lqg.toml": three_mass_toml, "maglev_observer.toml": maglev_toml}

if __name__ == "__main__":
    out = Path(__file__).resolve().parent.parent / "examples"
    for name, make in CONFIGS.items():
        (out / name).write_text("# written by tests/lti_examples.py (python-control designs)\n" + make())
