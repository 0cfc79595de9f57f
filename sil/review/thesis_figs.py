"""The thesis's figures of chapters 3-5 that show a simulation or a frequency response,
reproduced by figure number, with the generated C's trajectory overlaid where the figure's
controller is the nominal one. Root loci (Fig. 3.5, 3.6) and the block diagram (Fig. 4.1)
show neither and are not drawn."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ctrlgen.config_sections import THESIS_CONTROLLERS
from ctrlgen.design.designs import CONTROLLERS
from ctrlgen.design.pi import design_pi
from ctrlgen.design.pid import design_pid
from ctrlgen.design.reference import PIDReference, pi_coefficients, pid_coefficients_of
from ctrlgen.errors import DesignError
from ctrlgen.sil.review import svg
from ctrlgen.sil.scenario import THESIS, Scenario
from ctrlgen.sil.simulate import float_controller, simulate_with

SUBSTEPS = 2  # intersample points of the drawn float runs (the SIL measures with 8)


@dataclass(frozen=True)
class Figure:
    number: str
    caption: str
    file: str
    note: str = ""


def _pi_run(d, **over):
    p = design_pi(d.plant, replace(d.config.pi, **over), d.h)
    s = d.config.signals
    return simulate_with(d, "pi", PIDReference(pi_coefficients(p), s.u_min, s.u_max), THESIS, SUBSTEPS), p


def _pid_design(d, **over):
    return design_pid(d.plant, replace(d.config.pid, **over), d.h)


def _pid_run(d, p, scenario=THESIS):
    s = d.config.signals
    return simulate_with(d, "pid", PIDReference(pid_coefficients_of(p), s.u_min, s.u_max), scenario, SUBSTEPS)


def _plant_frf(d, w):
    A, B, C = d.plant.A, d.plant.B, d.plant.C
    return np.array([(C[1] @ np.linalg.solve(1j * x * np.eye(len(A)) - A, B))[0] for x in w])


def _pid_frf(Kc, Ti, Td, N, w):
    s = 1j * w
    deriv = 0 if Td == 0 else (Td * s if np.isinf(N) else Td * s / (1 + Td * s / N))
    return Kc * (1 + 1 / (Ti * s) + deriv)


def _fixed(fixed: dict, name: str, word: int):
    tr = fixed.get(f"{name}{word}")
    return {f"{name}{word} C": tr} if tr is not None else {}


PI_ZETA = (0.3, 0.5, 0.7)
PI_BETA = (0.0, 0.5, 1.0)
PID_CASES = {
    "3.8": ("PID Kc = 2.4 and 3, Td = 0.2/a", [("Kc 2.4", {"Kc": 2.4}), ("Kc 3", {"Kc": 3.0})]),
    "3.9": (
        "PID Kc = 1, Td = 0.5/a and Kc = 4, Td = 0.1/a",
        [("Kc 1, Td 0.5/a", {"Kc": 1.0, "Td_a": 0.5}), ("Kc 4, Td 0.1/a", {"Kc": 4.0, "Td_a": 0.1})],
    ),
    "3.11": (
        "derivative gain limit N = 10 and N = inf with noise at 200 rad/s; Kc = 1, Td = 0.5/a",
        [("N 10", {"Kc": 1.0, "Td_a": 0.5, "N": 10.0}), ("N inf", {"Kc": 1.0, "Td_a": 0.5, "N": np.inf})],
    ),
}
FAST_NOISE = Scenario(noise_freq=200.0, name="noise 200 rad/s")


def float_runs(d, nominal: bool = True) -> dict[str, object]:
    """Every float run the figures draw (the slow part: worth a process of its own); without
    the nominal designs' runs if ``nominal`` is false (the SIL has them). A run whose design is
    refused is a string saying why."""
    runs: dict[str, object] = (
        {n: simulate_with(d, n, float_controller(d, n), THESIS, SUBSTEPS) for n in CONTROLLERS} if nominal else {}
    )
    for z in PI_ZETA:
        runs[f"pi zeta {z}"] = _pi_run(d, zeta=z)[0]
    for b in PI_BETA:
        runs[f"pi beta {b}"] = _pi_run(d, zeta=0.3, beta=b)[0]
    for number, (_, cases) in PID_CASES.items():
        for label, kw in cases:
            try:
                runs[f"{number} {label}"] = _pid_run(d, _pid_design(d, **kw), FAST_NOISE if number == "3.11" else THESIS)
            except DesignError as exc:
                runs[f"{number} {label}"] = str(exc)
    for f in (0.9, 1.1):
        runs[f"Ti x {f}"] = _pid_run(d, replace(d.pid, Ti=d.pid.Ti * f))
    return runs


class _Drawing:
    """The figures drawn so far, and what they draw from: the float runs, the generated C's
    traces (``over``, overlaid dotted on the nominal design's figures) and the frequencies."""

    def __init__(self, d, fixed: dict, out: Path, runs: dict):
        self.out, self.runs, self.figs = out, runs, []
        self.over = {n: _fixed(fixed, n, 32) | _fixed(fixed, n, 16) for n in CONTROLLERS}
        # each C run's residual against its nominal float design, under every figure that draws it
        self.ref = {f"{n}{w} C": runs[n] for n in CONTROLLERS for w in (32, 16)}
        self.w = np.logspace(-2, 3, 400)
        self.P = _plant_frf(d, self.w)

    def add(self, number, caption, fname, note=""):
        self.figs.append(Figure(number, caption, fname, note))

    def pick(self, keys):
        """The runs of (label, key) that were made, and why the others were refused."""
        runs = self.runs
        return {label: runs[k] for label, k in keys if not isinstance(runs[k], str)}, [
            runs[k] for _, k in keys if isinstance(runs[k], str)
        ]

    def trajectories(self, drawn, fname, title, window=None):
        svg.trajectories(drawn, self.out / fname, title, window, reference=self.ref)


def _pi_figures(d, f: _Drawing) -> None:
    """Chapter 3.1: the PI design, its damping, sensitivity and setpoint weight."""
    runs, over = f.runs, f.over
    f.trajectories({"PI float": runs["pi"]} | over["pi"], "fig3_1.svg", "Fig. 3.1: PI, zeta = 0.5")
    f.add("3.1", "Simulation with zeta = 0.5 (PI); the generated C dotted", "fig3_1.svg")
    curves = {}
    for z in PI_ZETA:
        p = design_pi(d.plant, replace(d.config.pi, zeta=z), d.h)
        curves[f"zeta {z}"] = (f.w, 1 / (1 + f.P * _pid_frf(p.Kc, p.Ti, 0.0, np.inf, f.w)))
    drawn, _ = f.pick([(f"zeta {z}", f"pi zeta {z}") for z in PI_ZETA])
    f.trajectories(drawn | over["pi"], "fig3_2.svg", "Fig. 3.2: PI, zeta = 0.3, 0.5, 0.7")
    f.add("3.2", "PI with zeta = 0.3, 0.5, 0.7; the generated C (nominal design) dotted", "fig3_2.svg")
    svg.bode(curves, f.out / "fig3_3.svg", "Fig. 3.3: sensitivity |S(iw)|, PI", "|S| (dB)")
    f.add("3.3", "Sensitivity function of the PI loop for zeta = 0.3, 0.5, 0.7 (continuous)", "fig3_3.svg")
    drawn, _ = f.pick([(f"beta {b}", f"pi beta {b}") for b in PI_BETA])
    f.trajectories(drawn, "fig3_4.svg", "Fig. 3.4: PI, setpoint weight beta = 0, 0.5, 1; zeta = 0.3")
    f.add("3.4", "PI setpoint weight beta = 0, 0.5, 1 with zeta = 0.3 (not the nominal design: no C)", "fig3_4.svg")


def _pid_figures(d, f: _Drawing) -> None:
    """Chapter 3.2: the PID design, its gains, Ti, and the derivative gain limit N."""
    runs, over = f.runs, f.over
    f.trajectories({"PID float": runs["pid"]} | over["pid"], "fig3_7.svg", "Fig. 3.7: PID, Kc = 2.4, Td = 0.2/a")
    f.add("3.7", "PID, Kc = 2.4, Td = 0.2/a; the generated C dotted", "fig3_7.svg")
    for number, (caption, cases) in PID_CASES.items():
        drawn, refused = f.pick([(label, f"{number} {label}") for label, _ in cases])
        fname = f"fig{number.replace('.', '_')}.svg"
        f.trajectories(drawn | (over["pid"] if number == "3.8" else {}), fname, f"Fig. {number}: {caption}")
        f.add(number, caption + ("; the generated C (nominal) dotted" if number == "3.8" else ""), fname, "; ".join(refused))
    drawn, _ = f.pick([("Ti -10 %", "Ti x 0.9"), ("Ti +10 %", "Ti x 1.1")])
    f.trajectories(drawn | over["pid"], "fig3_10.svg", "Fig. 3.10: PID with Ti -10 % and +10 %; Kc = 2.4, Td = 0.2/a")
    f.add("3.10", "PID with Ti 10 % down and up; the generated C (nominal Ti) dotted", "fig3_10.svg")
    cs, sens = {}, {}
    for N in (10.0, 1000.0):
        try:
            p = _pid_design(d, Kc=1.0, Td_a=0.5, N=N)
        except DesignError:
            continue
        C = _pid_frf(p.Kc, p.Ti, p.Td, p.N, f.w)
        cs[f"N {N:g}"] = (f.w, C / (1 + f.P * C))
        sens[f"N {N:g}"] = (f.w, 1 / (1 + f.P * C))
    svg.bode(
        cs,
        f.out / "fig3_12.svg",
        "Fig. 3.12: control signal sensitivity |C S| to measurement noise; Kc = 1, Td = 0.5/a",
        "|CS| (dB)",
    )
    f.add("3.12", "Control-signal sensitivity to measurement noise, N = 10 and 1000 (continuous)", "fig3_12.svg")
    svg.bode(
        {k: v for k, v in sens.items() if k == "N 10"},
        f.out / "fig3_13.svg",
        "Fig. 3.13: sensitivity |S|, PID Kc = 1, Td = 0.5/a, N = 10",
        "|S| (dB)",
    )
    f.add("3.13", "Sensitivity function with PID, Kc = 1, Td = 0.5/a, N = 10 (continuous)", "fig3_13.svg")


def _state_feedback_figures(d, f: _Drawing) -> None:
    """Chapters 4 and 5: ZOH and PFOH state feedback, and the three designs compared."""
    runs, over = f.runs, f.over
    zoh_name, pfoh_name = THESIS_CONTROLLERS[2:]
    zoh, pfoh = runs[zoh_name], runs[pfoh_name]
    f.trajectories({"ZOH state feedback float": zoh} | over[zoh_name], "fig4_2.svg", "Fig. 4.2: state feedback, ZOH")
    f.add("4.2", "State feedback with ZOH sampling; the generated C dotted", "fig4_2.svg")
    _fig4_3(d, zoh, f.out / "fig4_3.svg")
    f.add("4.3", "Positions (full) with the reference model positions (dotted), ZOH", "fig4_3.svg")
    windows = {
        "4.4": (0.0, 5.0, "reference step"),
        "4.5": (19.8, 23.0, "load disturbance"),
        "4.6": (40.0, 42.0, "measurement noise"),
    }
    for number, (t0, t1, what) in windows.items():
        fname = f"fig{number.replace('.', '_')}.svg"
        both = {"ZOH": zoh, "PFOH": pfoh} | over[zoh_name] | over[pfoh_name]
        f.trajectories(both, fname, f"Fig. {number}: {what}, ZOH vs PFOH", (t0, t1))
        f.add(number, f"{what.capitalize()} with ZOH and PFOH; the generated C dotted", fname)
    three = {"PI": runs["pi"], "PID": runs["pid"], "ZOH state feedback": zoh}
    f.trajectories(three, "fig5_1.svg", "Fig. 5.1: load disturbance, PI, PID, ZOH state feedback", (19.5, 30.0))
    f.add("5.1", "Load disturbance response of PI, PID and ZOH state feedback", "fig5_1.svg")


def thesis_figures(d, fixed: dict, out: Path, runs: dict | None = None) -> list[Figure]:
    """Write every figure into ``out``; ``fixed`` maps a prefix (pi32, ...) to the trace of
    its generated C on the thesis scenario; ``runs`` is :func:`float_runs` (computed here
    when absent)."""
    runs = dict(runs) if runs is not None else float_runs(d)
    for n in CONTROLLERS:
        if n not in runs:
            runs[n] = simulate_with(d, n, float_controller(d, n), THESIS, SUBSTEPS)
    f = _Drawing(d, fixed, out, runs)
    _pi_figures(d, f)
    _pid_figures(d, f)
    _state_feedback_figures(d, f)
    return f.figs


def _fig4_3(d, zoh, path: Path) -> None:
    import matplotlib.pyplot as plt

    ref = d.zoh_lqg.ref
    xm = np.zeros(ref.Phi_m.shape[0])
    model = []
    for r in zoh.r:
        model.append(xm.copy())
        xm = ref.Phi_m @ xm + ref.Gamma_m[:, 0] * r
    pos = np.array(model)[:, :4] @ d.plant.C.T
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(zoh.t_fine, zoh.y_fine[:, 0], lw=1, label="y1")
    ax.plot(zoh.t_fine, zoh.y_fine[:, 1], lw=1, label="y2")
    ax.plot(zoh.t, pos[:, 0], ":", lw=1, label="y1 model")
    ax.plot(zoh.t, pos[:, 1], ":", lw=1, label="y2 model")
    ax.set_xlim(0, 6)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("position (m)")
    ax.set_title("Fig. 4.3: positions and reference model positions (ZOH)")
    ax.legend(fontsize=7)
    fig.subplots_adjust(left=0.08, right=0.97, top=0.9, bottom=0.13)
    svg.save(fig, path)
