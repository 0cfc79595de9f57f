"""Realization: each controller's sampling step as an ordered program of assignments

    target := clamp?(sum_j c_j * v_j)

over named variables: inputs, states, temporaries (a state's next value is a temporary named
``<state>_next``), with float coefficients and zero terms dropped. At the end of a step every
state takes its next value. The program run in float64 (:func:`run_float`) is the float
reference of the fixed-point controller: one meaning, shared by the plan, the bit-true model
and the C templates.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ctrlgen.design.designs import Design
from ctrlgen.design.reference import PIDCoefficients
from ctrlgen.exact import mm


@dataclass(frozen=True)
class Term:
    """c * var; ``source`` says where c comes from (e.g. "Phi_E[0][1]")."""

    coef: float
    var: str
    source: str


@dataclass(frozen=True)
class Assign:
    target: str
    terms: tuple[Term, ...]
    clamp: tuple[float, float] | None = None
    comment: str = ""
    residue: str | None = None
    """Rounding-error feedback: the state holding this assignment's rounding residue, which
    the next step adds back before rounding (so the rounding error enters as e_k - e_{k-1})."""


@dataclass(frozen=True)
class Program:
    """One controller step.

    Attributes
    ----------
    controller : str
    inputs : tuple of str
        In order: the reference ``r`` first, then the measurements.
    states : tuple of str
    assigns : tuple of Assign
    outputs : tuple of (field, var)
        Output struct fields and the variables they carry.
    hold : (str, str)
        Variables holding the plant input at the start and the end of the coming period
        (equal for a zero-order hold; (u_k, u_{k+1}) for the PFOH ramp).
    h : float
        Sampling period.
    describe : dict
        One line per variable (units, meaning) for reports and headers.
    """

    controller: str
    inputs: tuple[str, ...]
    states: tuple[str, ...]
    assigns: tuple[Assign, ...]
    outputs: tuple[tuple[str, str], ...]
    hold: tuple[str, str]
    h: float
    describe: dict[str, str] = field(default_factory=dict)
    same_format: tuple[tuple[str, str], ...] = ()
    """Pairs of variables that must share a format (besides states and copies)."""
    bounded: tuple[tuple[str, float], ...] = ()
    """Variables with a bound that holds whatever the loop does (du from the limits of u)."""
    sum_bounds: tuple[tuple[str, tuple[str, ...]], ...] = ()
    """|var| <= sum |parts| whatever the output limits do (the PFOH's u_fb)."""
    realization: str = "direct"
    rest: tuple[tuple[tuple[str, int], ...], ...] = ()
    """Rest-exact rounding (the difference realization): per rest direction (unit r, unit u),
    the variables whose rest value is an integer, with that value. The plan rounds every
    assignment so that these rest values satisfy it exactly (:func:`ctrlgen.realization.rest.rest_vectors`)."""
    fine: tuple[tuple[str, str], ...] = ()
    """Two-part coefficients (:meth:`with_fine_parts`): (fine partial sum, the target that adds it)."""
    raw: tuple = ()
    """Converter words ([io], :class:`ctrlgen.realization.io.RawWord`): ADC counts, DAC codes."""

    @property
    def raw_words(self) -> dict:
        return {w.var: w for w in self.raw}

    @property
    def measures(self) -> tuple[str, ...]:
        return self.inputs[1:]

    @property
    def temps(self) -> tuple[str, ...]:
        return tuple(a.target for a in self.assigns) + tuple(self.next_of(a.residue) for a in self.assigns if a.residue)

    @property
    def residues(self) -> dict[str, str]:
        """Residue state -> the target whose rounding it feeds back."""
        return {a.residue: a.target for a in self.assigns if a.residue}

    def without(self, targets) -> Program:
        """The program without the assignments of ``targets`` (temporaries) and the terms that
        read them, and without their residue states."""
        gone = set(targets)
        res = {a.residue for a in self.assigns if a.target in gone and a.residue}
        new = tuple(
            replace(a, terms=tuple(t for t in a.terms if t.var not in gone)) for a in self.assigns if a.target not in gone
        )
        fine = tuple((f, t) for f, t in self.fine if f not in gone and t not in gone)
        return replace(self, assigns=new, states=tuple(s for s in self.states if s not in res), fine=fine)

    def with_feedback(self, targets, extended=()) -> Program:
        """The same program with rounding-error feedback on ``targets``: one residue state each.

        For the states in ``extended`` (whose next value is among ``targets``) every other
        assignment that reads the state X also reads its residue, c X + c X_res: the state and
        its residue are one double-word value (X_res holds what X's rounding dropped), so the
        rest of the step sees X unrounded. The float program is unchanged (X_res = 0)."""
        chosen = set(targets)
        new, extra, desc = [], [], dict(self.describe)
        for a in self.assigns:
            if a.target in chosen and a.residue is None:
                res = f"{a.target.removesuffix('_next')}_res"
                new.append(replace(a, residue=res))
                extra.append(res)
                desc[res] = f"rounding residue of {a.target} (fed back next step)"
            else:
                new.append(a)
        low = {s: f"{s}_res" for s in extended if self.next_of(s) in chosen or f"{s}_res" in self.states}
        if low:
            new = [
                a
                if a.target in {self.next_of(s) for s in low}
                else replace(
                    a,
                    terms=a.terms + tuple(Term(t.coef, low[t.var], f"{t.source} (low word)") for t in a.terms if t.var in low),
                )
                for a in new
            ]
        res_all = tuple(extra)
        rest = tuple(r + tuple((x, 0) for x in res_all) if r else r for r in self.rest)
        return replace(self, assigns=tuple(new), states=self.states + res_all, describe=desc, rest=rest)

    def with_fine_parts(self, coarse: dict[str, dict[int, float]]) -> Program:
        """The same program with the coefficients of some assignments in two parts.

        For each target of ``coarse`` (target -> term index -> a coarse value of that term's
        coefficient: a binary fraction a plan can hold exactly), the target keeps the coarse
        values and adds, with coefficient 1, a partial sum computed just before it,
        ``<target>_fine`` := sum (c_j - coarse_j) v_j. The fine sum is small, so it has a fine
        binary point of its own, and its coefficients get the bits the target's accumulator
        cannot hold: each c_j is carried by two integers. c_j = coarse_j + (c_j - coarse_j)
        exactly in binary floating point, so the float program is unchanged."""
        new, desc, fine_of = [], dict(self.describe), []
        for a in self.assigns:
            hi = coarse.get(a.target, {})
            fine = _terms(*[(t.coef - hi[j], t.var, f"{t.source} (fine part)") for j, t in enumerate(a.terms) if j in hi])
            if not fine:
                new.append(a)
                continue
            name = f"{a.target.removesuffix('_next')}_fine"
            new.append(Assign(name, fine, comment=f"the parts of {a.target}'s coefficients below their coarse integers"))
            fine_of.append((name, a.target))
            desc[name] = f"fine part of the sum of {a.target}"
            terms = tuple(
                replace(t, coef=hi[j], source=f"{t.source} (coarse part)") if j in hi else t for j, t in enumerate(a.terms)
            )
            new.append(replace(a, terms=terms + (Term(1.0, name, "1 (fine part)"),)))
        return replace(self, assigns=tuple(new), describe=desc, fine=self.fine + tuple(fine_of))

    @property
    def variables(self) -> tuple[str, ...]:
        return self.inputs + self.states + self.temps

    def next_of(self, state: str) -> str:
        return f"{state}_next"

    def state_of(self, var: str) -> str | None:
        """The state whose next value ``var`` holds (None for other variables)."""
        return var[: -len("_next")] if var.endswith("_next") and var[: -len("_next")] in self.states else None

    def with_coefficients(self, coefs: dict[tuple[str, int], float]) -> Program:
        """The same program with some coefficients replaced ((target, term index) -> value)."""
        new = []
        for a in self.assigns:
            terms = tuple(replace(t, coef=coefs.get((a.target, j), t.coef)) for j, t in enumerate(a.terms))
            new.append(replace(a, terms=terms))
        return replace(self, assigns=tuple(new))

    def to_json(self) -> dict[str, Any]:
        return {
            "controller": self.controller,
            "h": self.h,
            "inputs": list(self.inputs),
            "states": list(self.states),
            "outputs": [list(o) for o in self.outputs],
            "hold": list(self.hold),
            "same_format": [list(x) for x in self.same_format],
            "bounded": [list(x) for x in self.bounded],
            "sum_bounds": [[v, list(parts)] for v, parts in self.sum_bounds],
            "realization": self.realization,
            "fine": [list(x) for x in self.fine],
            "assigns": [
                {
                    "target": a.target,
                    "clamp": list(a.clamp) if a.clamp else None,
                    "comment": a.comment,
                    "residue": a.residue,
                    "terms": [{"coef": t.coef, "var": t.var, "source": t.source} for t in a.terms],
                }
                for a in self.assigns
            ],
        }


def _terms(*pairs: tuple[float, str, str]) -> tuple[Term, ...]:
    """Terms with zero coefficients dropped."""
    return tuple(Term(float(c), v, s) for c, v, s in pairs if c != 0.0)


def check_program(p: Program) -> None:
    """Every term reads a variable defined before it; every state has a next value."""
    known = set(p.inputs) | set(p.states)
    for a in p.assigns:
        for t in a.terms:
            if t.var not in known:
                raise ValueError(f"{p.controller}: {a.target} reads {t.var} before it is assigned")
        if a.target in known:
            raise ValueError(f"{p.controller}: {a.target} assigned twice")
        known.add(a.target)
        if a.residue:
            known.add(p.next_of(a.residue))
    for s in p.states:
        if p.next_of(s) not in known:
            raise ValueError(f"{p.controller}: state {s} has no next value")
    for _, v in p.outputs:
        if v not in known:
            raise ValueError(f"{p.controller}: output {v} undefined")


# ---------------------------------------------------------------------------------------


def _pid_d_and_v(c: PIDCoefficients, has_d: bool, d_state: bool) -> list[Assign]:
    """The derivative part (a state when ad != 0) and the unlimited output v of a PI/PID."""
    bdg = c.bd * c.gamma
    if d_state:
        d_terms = _terms(
            (c.ad, "D", "ad"),
            (bdg, "r", "bd*gamma"),
            (-bdg, "r_old", "-bd*gamma"),
            (-c.bd, "y", "-bd"),
            (c.bd, "y_old", "bd"),
        )
        v_terms = _terms((c.K * c.beta, "r", "K*beta"), (-c.K, "y", "-K"), (1.0, "I", "1"), (1.0, "D_next", "1"))
        return [
            Assign("D_next", d_terms, comment="D = ad D + bd ((gamma r - y) - (gamma r_old - y_old))"),
            Assign("v", v_terms, comment="v = K (beta r - y) + I + D"),
        ]
    # D = bd ((gamma r - y) - (gamma r_old - y_old)) folded into v (one rounding less).
    v_terms = _terms(
        (c.K * c.beta + bdg, "r", "K*beta + bd*gamma" if has_d else "K*beta"),
        (-bdg, "r_old", "-bd*gamma"),
        (-(c.K + c.bd), "y", "-(K + bd)" if has_d else "-K"),
        (c.bd, "y_old", "bd"),
        (1.0, "I", "1"),
    )
    comment = "v = K (beta r - y) + I + D,  D = bd ((gamma r - y) - (gamma r_old - y_old))" if has_d else "v = K (beta r - y) + I"
    return [Assign("v", v_terms, comment=comment)]


def pid_program(name: str, c: PIDCoefficients, h: float, limits: tuple[float, float]) -> Program:
    """PI/PID (reference.PIDReference) as assignments.

    D_next := ad D + bd gamma (r - r_old) - bd (y - y_old)
    v      := K beta r - K y + I + D_next
    u      := clamp(v)
    I_next := I + bi (r - y) + ao (u - v)
    With ad = 0 (N = inf, or a PI) D is not a state and is folded into v.
    """
    has_d = c.bd != 0.0
    d_state = has_d and c.ad != 0.0
    has_r_old = has_d and c.gamma != 0.0
    states = ["I"] + (["D"] if d_state else []) + (["y_old"] if has_d else []) + (["r_old"] if has_r_old else [])
    assigns = _pid_d_and_v(c, has_d, d_state)
    assigns.append(Assign("u", _terms((1.0, "v", "1")), clamp=limits, comment="u = sat(v, u_min, u_max)"))
    assigns.append(
        Assign(
            "I_next",
            _terms((1.0, "I", "1"), (c.bi, "r", "bi"), (-c.bi, "y", "-bi"), (c.ao, "u", "ao"), (-c.ao, "v", "-ao")),
            comment="I = I + bi (r - y) + ao (u - v)   (tracking anti-windup)",
        )
    )
    if has_d:
        assigns.append(Assign("y_old_next", _terms((1.0, "y", "1")), comment="y_old = y"))
    if has_r_old:
        assigns.append(Assign("r_old_next", _terms((1.0, "r", "1")), comment="r_old = r"))
    describe = {
        "r": "reference for y2",
        "y": "measured y2",
        "I": "integral part",
        "D": "derivative part",
        "y_old": "previous y",
        "r_old": "previous r",
        "v": "unlimited control signal",
        "u": "control signal (held over the period)",
    }
    return Program(
        controller=name,
        inputs=("r", "y"),
        states=tuple(states),
        assigns=tuple(assigns),
        outputs=(("u", "u"),),
        hold=("u", "u"),
        h=h,
        describe=describe,
        # u := clamp(v) exact, so ao (u - v) is exactly 0 while the limits are inactive
        same_format=(("u", "v"),),
    )


def zoh_lqg_program(name: str, d: Design, limits: tuple[float, float], delta: bool = False) -> Program:
    """ZOH state feedback (reference.ZOHLQGReference) as assignments.

    u          := clamp(D_m r + (C_m + L) x^m - L xhat - xihat)
    zhat_next  := (Phi_z - K C_z) zhat + Gamma_z u + K y
    xm_next    := Phi_m x^m + Gamma_m r
    """
    z = d.zoh_lqg
    zs = ["xhat_0", "xhat_1", "xhat_2", "xhat_3", "xi"]
    xm = [f"xm_{i}" for i in range(4)]
    ys = ["y1", "y2"]
    L, Cm = z.L[0], z.ref.C_m[0]
    u_terms = _terms(
        (z.ref.D_m, "r", "D_m"),
        *[(Cm[j] + L[j], xm[j], f"C_m[{j}] + L[{j}]") for j in range(4)],
        *[(-L[j], zs[j], f"-L[{j}]") for j in range(4)],
        (-1.0, "xi", "-1"),
    )
    assigns = [Assign("u", u_terms, clamp=limits, comment="u = u_ff + L (x^m - xhat) - xihat,  u_ff = C_m x^m + D_m r")]
    F = z.Phi_z - mm(z.K, z.C_z)
    for i, s in enumerate(zs):
        terms = _terms(
            *[(F[i, j], zs[j], f"Phi_z[{i}][{j}] - (K C_z)[{i}][{j}]") for j in range(5)],
            (z.Gamma_z[i, 0], "u", f"Gamma_z[{i}]"),
            *[(z.K[i, l], ys[l], f"K[{i}][{l}]") for l in range(2)],
        )
        assigns.append(Assign(f"{s}_next", terms, comment="zhat = Phi_z zhat + Gamma_z u + K (y - C_z zhat)" if i == 0 else ""))
    assigns += _reference_model_assigns(z.ref.Phi_m, z.ref.Gamma_m, delta)
    describe = {
        "r": "reference",
        "y1": "measured y1",
        "y2": "measured y2",
        "u": "control signal (held over the period)",
        "xi": "disturbance estimate",
    }
    describe |= {s: f"estimate of x{i + 1}" for i, s in enumerate(zs[:4])} | {
        m: f"reference model x{i + 1}m" for i, m in enumerate(xm)
    }
    return Program(
        controller=name,
        inputs=("r", "y1", "y2"),
        states=tuple(zs + xm),
        assigns=tuple(assigns),
        outputs=(("u", "u"),),
        hold=("u", "u"),
        h=d.h,
        describe=describe,
    )


def _reference_model_assigns(Phi_m: np.ndarray, Gamma_m: np.ndarray, delta: bool = False) -> list[Assign]:
    """x^m = Phi_m x^m + Gamma_m r; with ``delta``, in increments: dxm := (Phi_m - I) x^m +
    Gamma_m r, x^m += dxm. The model's poles lie near z = 1, so its coefficients are near the
    identity; the small increments get their own, finer, binary point, and the identity is exact."""
    xm = [f"xm_{i}" for i in range(4)]
    out = []
    if delta:
        D = Phi_m - np.eye(4)
        for i in range(4):
            terms = _terms(
                *[(D[i, j], xm[j], f"Phi_m[{i}][{j}]" + (" - 1" if i == j else "")) for j in range(4)],
                (Gamma_m[i, 0], "r", f"Gamma_m[{i}]"),
            )
            out.append(Assign(f"dxm_{i}", terms, comment="dx^m = (Phi_m - I) x^m + Gamma_m r" if i == 0 else ""))
        for i in range(4):
            out.append(
                Assign(f"xm_{i}_next", _terms((1.0, xm[i], "1"), (1.0, f"dxm_{i}", "1")), comment="x^m += dx^m" if i == 0 else "")
            )
        return out
    for i in range(4):
        terms = _terms(*[(Phi_m[i, j], xm[j], f"Phi_m[{i}][{j}]") for j in range(4)], (Gamma_m[i, 0], "r", f"Gamma_m[{i}]"))
        out.append(Assign(f"xm_{i}_next", terms, comment="x^m = Phi_m x^m + Gamma_m r" if i == 0 else ""))
    return out


def _pfoh_estimator(pl, xh: list[str], xm: list[str], split: bool) -> list[Assign]:
    """u_ff, and the estimator [xp; xi_next] = Phi_E [xhat; xi] + Gamma_E [y; u; u_fb; u_ff; x^m]
    (with ``split`` its small terms in sums of their own)."""
    zs = xh + ["xi"]
    Cm = pl.ref.C_m[0]
    assigns = [
        Assign(
            "uff",
            _terms(*[(Cm[j], xm[j], f"C_m[{j}]") for j in range(4)], (pl.ref.D_m, "r", "D_m")),
            comment="u_ff = C_m x^m + D_m r",
        )
    ]
    gin = ["y1", "y2", "u_k", "ufb", "uff"] + xm
    gname = ["y1", "y2", "u", "u_fb", "u_ff"] + [f"x^m{j + 1}" for j in range(4)]
    # split: the terms that are zero at rest and small (u_fb, u_ff, the reference velocities)
    # in their own sum, so that their coefficients get a binary point of their own
    small = (3, 4, 6, 8) if split else ()
    for i in range(5):
        target = f"xp_{i}" if i < 4 else "xi_next"
        part = _terms(*[(pl.Gamma_E[i, j], gin[j], f"Gamma_E[{i}][{j}] ({gname[j]})") for j in small])
        if part:
            assigns.append(
                Assign(f"gs_{i}", part, comment="the small terms of Gamma_E: u_fb, u_ff, x^m2, x^m4" if i == 0 else "")
            )
        terms = _terms(
            *[(pl.Phi_E[i, j], zs[j], f"Phi_E[{i}][{j}]") for j in range(5)],
            *[(pl.Gamma_E[i, j], gin[j], f"Gamma_E[{i}][{j}] ({gname[j]})") for j in range(9) if j not in small],
            *([(1.0, f"gs_{i}", "1")] if part else []),
        )
        assigns.append(
            Assign(
                target, terms, comment="[xhat; xihat] = Phi_E [xhat; xihat] + Gamma_E [y; u; u_fb; u_ff; x^m]" if i == 0 else ""
            )
        )
    return assigns


def _pfoh_output(pl, xm: list[str], limits: tuple[float, float]) -> list[Assign]:
    """u_fb, v, the limited u_next, and the corrections of xhat and u_fb by u_next - v."""
    L, s, h = pl.L[0], pl.s, pl.h
    assigns = []
    xp = [f"xp_{i}" for i in range(4)]
    assigns.append(
        Assign(
            "ufb_lin",
            _terms(
                (s, "ufb", "s"),
                *[(s * h * L[j], xm[j], f"s h L[{j}]") for j in range(4)],
                *[(-s * h * L[j], xp[j], f"-s h L[{j}]") for j in range(4)],
            ),
            comment="u_fb = s u_fb + s h L (x^m - xhat_next)",
        )
    )
    assigns.append(
        Assign(
            "v", _terms((1.0, "uff", "1"), (1.0, "ufb_lin", "1"), (-1.0, "xi_next", "-1")), comment="v = u_ff + u_fb - xihat_next"
        )
    )
    assigns.append(Assign("u_next", _terms((1.0, "v", "1")), clamp=limits, comment="u_next = sat(v, u_min, u_max)"))
    for i in range(4):
        g = pl.Gamma1[i, 0] / h
        assigns.append(
            Assign(
                f"xhat_{i}_next",
                _terms((1.0, xp[i], "1"), (g, "u_next", f"Gamma1[{i}]/h"), (-g, "v", f"-Gamma1[{i}]/h")),
                comment="xhat_next += Gamma1/h (u_next - v): the applied u_next if it was limited" if i == 0 else "",
            )
        )
    assigns.append(
        Assign(
            "ufb_next",
            _terms((1.0, "ufb_lin", "1"), (1.0, "u_next", "1"), (-1.0, "v", "-1")),
            comment="u_fb += u_next - v (limited u_next)",
        )
    )
    return assigns


def _pfoh_describe(xh: list[str], xm: list[str], M: int) -> dict[str, str]:
    describe = {
        "r": "reference",
        "y1": "measured y1",
        "y2": "measured y2",
        "xi": "disturbance estimate",
        "u_k": "u_k: start of the current ramp",
        "ufb": "feedback part u_fb",
        "uff": "feedforward part u_ff",
        "u_next": "u_{k+1}: end of the ramp over the coming period",
        "du": f"ramp increment per DAC update ({M} per period)",
        "v": "unlimited u_{k+1}",
    }
    describe |= {x: f"estimate of x{i + 1}" for i, x in enumerate(xh)} | {
        m: f"reference model x{i + 1}m" for i, m in enumerate(xm)
    }
    return describe


def pfoh_lqg_program(name: str, d: Design, limits: tuple[float, float], delta: bool = False, split: bool = False) -> Program:
    """PFOH state feedback (reference.PFOHLQGReference) as assignments.

    uff        := C_m x^m + D_m r
    zp         := Phi_E zhat + Gamma_E [y1, y2, u, ufb, uff, x^m]     (zp = [xp; xi_next])
    ufb_next   := s ufb + s h L x^m - s h L xp
    v          := uff + ufb_next - xi_next
    u_next     := clamp(v)
    xhat_next  := xp + Gamma1/h (u_next - v)       (zero unless u_next is limited)
    ufb_next   is corrected the same way: ufb_c := ufb_next + (u_next - v)
    du         := (u_next - u) / M                 (ramp increment per DAC update)
    """
    pl = d.pfoh_lqg
    xh = [f"xhat_{i}" for i in range(4)]
    xm = [f"xm_{i}" for i in range(4)]
    M = d.config.pfoh.dac_updates
    assigns = _pfoh_estimator(pl, xh, xm, split) + _pfoh_output(pl, xm, limits)
    assigns += _reference_model_assigns(pl.ref.Phi_m, pl.ref.Gamma_m, delta)
    assigns.append(Assign("u_k_next", _terms((1.0, "u_next", "1")), comment="u = u_next (start of the next ramp)"))
    assigns.append(
        Assign(
            "du",
            _terms((1.0 / M, "u_next", f"1/{M}"), (-1.0 / M, "u_k", f"-1/{M}")),
            comment=f"du = (u_next - u) / {M}: ramp increment per DAC update",
        )
    )
    describe = _pfoh_describe(xh, xm, M)
    return Program(
        controller=name,
        inputs=("r", "y1", "y2"),
        states=tuple(xh + ["xi", "u_k", "ufb"] + xm),
        assigns=tuple(assigns),
        outputs=(("u", "u_next"), ("u_start", "u_k"), ("du", "du")),
        hold=("u_k", "u_next"),
        h=d.h,
        describe=describe,
        # du in u's format, so that firmware forms u_start + j du with one integer add;
        # u_next and u_k lie within the limits, so |du| <= (u_max - u_min) / M. u_next := clamp(v)
        # exact, so the corrections by (u_next - v) are exactly 0 while the limits are inactive.
        same_format=(("du", "u_next"), ("v", "u_next")),
        bounded=(("du", (limits[1] - limits[0]) / M),),
        # u_fb_next = u_next - u_ff + xi_next exactly (v = u_ff + ufb_lin - xi_next)
        sum_bounds=(("ufb_next", ("u_next", "uff", "xi_next")),),
    )


REALIZATIONS = ("direct", "difference", "difference+feedback", "delta")
"""direct: each coefficient rounded on its own. difference: every assignment rounded so that
the rest point is exact (each term nonzero at rest enters as an exact difference, such as
c (y1 - xhat_0): the integers of the terms that carry r, and of those that carry the load,
sum exactly to the rest relation). difference+feedback: the same, plus rounding-error feedback
on the assignments where it lowers the error bounds, and two-part coefficients
(:meth:`Program.with_fine_parts`) on those whose coefficient error dominates the bound on the
tracked output (both chosen by the plan). delta: a discrete state-space controller's states
in the delta operator's increment form, x_next = x + dx with dx = (A - I) x + B w, for fast
sampling: A's entries near 1 lose their bits in the direct form, A - I keeps them (dx has a
format of its own, and the add of x is exact)."""

WHICH_APPLY = "the difference forms need the two-mass plant's rest model and binary inputs, delta a state-space controller"

THESIS_REALIZATIONS = REALIZATIONS[:3]
"""The realizations of the thesis kinds on the two-mass plant (the difference forms need its
rest model)."""


def realizations_for(d: Design, controller: str | None = None) -> tuple[str, ...]:
    """The realizations of :data:`REALIZATIONS` that apply to the plant of ``d``: the rest
    model of the difference forms (both positions at r, u = -d) is the two-mass plant's, and
    they need the positions in one binary format (not so with [io]'s ADC counts)."""
    if controller is not None and d.config.io_for(controller).enabled:
        return ("direct",)
    if d.plant.thesis:
        return THESIS_REALIZATIONS
    if controller is not None and d.entry(controller).kind == "statespace":
        return ("direct", "delta")
    return ("direct",)


# ---------------------------------------------------------------------------------------


def run_float(p: Program, state: dict[str, float], inputs: dict[str, float]) -> tuple[dict[str, float], dict[str, float]]:
    """One step in float64. Returns (all variable values, next state)."""
    vals = dict(state)
    vals.update(inputs)
    for a in p.assigns:
        acc = 0.0
        for t in a.terms:
            acc += t.coef * vals[t.var]
        if a.clamp is not None:
            acc = min(max(acc, a.clamp[0]), a.clamp[1])
        vals[a.target] = acc
        if a.residue:
            vals[p.next_of(a.residue)] = 0.0  # nothing is rounded in float
    return vals, {s: vals[p.next_of(s)] for s in p.states}


class FloatProgram:
    """A program as a controller object: ``step(r, y) -> output 'u'`` (ctrlgen.sil.loop protocol)."""

    def __init__(self, p: Program):
        self.p = p
        self.reset()

    def reset(self) -> None:
        self.state = {s: 0.0 for s in self.p.states}
        self.values: dict[str, float] = {}

    def step(self, r: float, y) -> float:
        meas = np.atleast_1d(np.asarray(y, dtype=float))
        inputs = {"r": float(r)} | {name: float(v) for name, v in zip(self.p.measures, meas)}
        self.values, self.state = run_float(self.p, self.state, inputs)
        return self.values[dict(self.p.outputs)["u"]]
