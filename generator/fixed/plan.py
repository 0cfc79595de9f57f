"""The fixed-point plan: formats, integer coefficients, proven ranges and error bounds.

Input: a realized controller (:class:`ctrlgen.realization.spec.Realized`). Output: a :class:`Plan` that fixes every binary point
and integer of the generated C and of the bit-true model (semantics in
:mod:`ctrlgen.fixed.arith`).

Ranges. The MSB of every variable comes from its worst-case peak over all exogenous sequences
with |r| <= r_max, |d| <= d_max (held over each period: a step inside a period, like the
thesis's load at 20 s, is not strictly in this class; its sampled effect differs from that of
a held value by O(h^2) and the margin bits cover it), |n| <= n_max on every measurement:
the l1 norm of the closed loop's impulse response (:mod:`ctrlgen.fixed.l1`, with a proven tail).
The ranges are then recomputed on the loop with the quantized coefficients, plus the
rounding errors (each at most half an LSB of its target, or of an input's format) as further
bounded inputs; a variable whose proven range exceeds its word range divided by 2^margin_bits
gets one more integer bit and the plan is redone, until every variable fits. No target's MSB
lies more than coef - 2 bits below the largest of its terms (an exact cancellation in the
float loop is not one in fixed point), and a coefficient may round to 0 only if its term
could never move the target by half an LSB. A controller
output with limits has the range of its limits (the clamp guarantees it). The ranges are
proven while the output limits are inactive, which ``linear_guarantee`` checks: the proven
range of the unlimited output lies inside the limits.

Error bounds. With the same loop, the l1 gains from the rounding errors to u, y1, y2 bound
|integer controller - float controller with the same quantized coefficients|. The effect of
the quantization of the coefficients is bounded separately by the l1 norm of the difference
between the quantized and the ideal closed loops, from the exogenous inputs. For the PFOH the
bounds are for the ideal ramp; the DAC staircase of the generated ramp() is measured by the SIL.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from fractions import Fraction

import numpy as np

from ctrlgen.config_sections import SignalsConfig
from ctrlgen.errors import PlanError, numeric_stage
from ctrlgen.fixed.arith import Arith, Format, arith_for
from ctrlgen.fixed.basis import in_best_basis
from ctrlgen.fixed.bound import ErrorBound, bound_sources, difference_l1, error_bounds, error_weights, signal_weights
from ctrlgen.fixed.choice import bound_tracked, candidate_row, select
from ctrlgen.fixed.converters import check_raw_ranges, raw_formats, raw_limits
from ctrlgen.fixed.l1 import l1_gains
from ctrlgen.fixed.linear import LoopModel, loop_model, plant_outputs
from ctrlgen.fixed.planned import Plan
from ctrlgen.fixed.scaling import (
    FeedbackError,
    PlannedAssign,
    check_dropped,
    coarse_parts,
    floor_ranges,
    format_for,
    int_bits_for,
    limited_regime,
    plan_assign,
    quantized_program,
    share_groups,
)
from ctrlgen.realization.program import WHICH_APPLY, Program
from ctrlgen.realization.rest import OffsetProof, prove_offset_free, rest_vectors
from ctrlgen.realization.spec import ControllerSpec, Realized

__all__ = ["Plan", "make_plan"]

MAX_ITERATIONS = 24


def bounds_with(plan: Plan, assigns: tuple[PlannedAssign, ...]) -> tuple[ErrorBound, ErrorBound] | None:
    """The error bounds of ``plan`` with its integers replaced by those of ``assigns`` (same
    targets, formats and shifts): (rounding bound, coefficient-quantization bound) on u, y1,
    y2, computed as the plan computes its own; None if that loop is unstable."""
    p, plant = plan.program, plan.spec.plant
    q = loop_model(quantized_program(p, assigns), plant)
    if np.max(np.abs(np.linalg.eigvals(q.A))) >= 1.0:
        return None
    ideal = loop_model(p, plant)
    G = l1_gains(q.A, q.B, q.C, q.D)
    return error_bounds(
        q,
        ideal,
        G,
        error_weights(p, q, plan.formats, assigns),
        signal_weights(ideal, plan.bounds),
        plan.u_var,
        plant_outputs(plant),
    )


def _plan_program(d: ControllerSpec, p: Program, arith: Arith, margin: int) -> Plan:
    """The plan of one realization ``p`` (see the module docstring). A temporary whose every
    use rounds to 0 is not computed at all (the plan is redone without it)."""
    plan = _plan_once(d, p, arith, margin)
    used = {t.var for a in plan.assigns for t in a.terms} | {v for _, v in p.outputs} | {p.next_of(s) for s in p.states}
    dead = {a.target for a in p.assigns if a.target not in used and not a.residue}
    if not dead:
        return plan
    # its value reaches nothing (every use has the integer 0), so removing it changes no
    # other integer, range or bound
    q = p.without(dead)
    keep = set(q.variables) | {v for v in plan.guaranteed if v.startswith("plant_y")}
    return replace(
        plan,
        program=q,
        assigns=tuple(a for a in plan.assigns if a.target not in dead),
        formats={v: f for v, f in plan.formats.items() if v in keep},
        guaranteed={v: g for v, g in plan.guaranteed.items() if v in keep},
        ideal_range={v: g for v, g in plan.ideal_range.items() if v in keep},
    )


@dataclass(frozen=True)
class _Sizing:
    """What sizes the variables of one program: the format groups, the limited ones and the
    sources of the limits, the converter words, the effort variables."""

    label: str
    groups: dict[str, str]
    clamped: set[str]
    limited: set[str]
    sources: set[str]
    bounded: dict[str, float]
    raw: dict[str, Format]
    effort: set[str]
    residue_vars: set[str]
    limit_mag: float

    @staticmethod
    def of(d: ControllerSpec, p: Program, arith: Arith) -> _Sizing:
        label = f"{p.controller} ({arith.word}-bit, {p.realization})"
        s = d.signals
        clamped = {a.target for a in p.assigns if a.clamp is not None}
        groups = share_groups(p, clamped)
        limited = {v for v in p.variables if groups[v] in {groups[c] for c in clamped}}
        raw = raw_formats(p, arith, label)  # [io]: the converter words' own formats
        return _Sizing(
            label=label,
            groups=groups,
            clamped=clamped,
            limited=limited,
            # the unlimited value a limit is applied to (v in u := clamp(v)) shares u's format; it
            # keeps its own range too, so that the corrections by (u - v) stay exact when u is limited
            sources={a.terms[0].var for a in p.assigns if a.clamp is not None and len(a.terms) == 1},
            bounded=dict(p.bounded),
            raw=raw,
            effort=_effort_variables(p, groups, limited, set(raw)) if d.plant.thesis else set(),
            residue_vars=set(p.residues) | {p.next_of(r) for r in p.residues},
            limit_mag=max(-s.u_min, s.u_max),
        )

    def gains(self, A, B, C, D) -> np.ndarray:
        try:
            return l1_gains(A, B, C, D)
        except PlanError as exc:
            raise PlanError(f"plan {self.label}: {exc}") from None

    def need(self, p: Program, v: str, rng: dict[str, float], margin: int, arith: Arith) -> int:
        """The integer bits of ``v``'s format group for the ranges ``rng``."""
        members = [x for x in p.variables if self.groups[x] == self.groups[v]]
        if v in self.limited:
            fixed = int_bits_for(max([self.limit_mag] + [self.bounded[x] for x in members if x in self.bounded]), 0, arith)
            free = [rng[x] for x in members if x in self.sources]
            return max([fixed] + [int_bits_for(g, margin, arith) for g in free])
        return int_bits_for(max(rng[x] for x in members), margin, arith)


@dataclass(frozen=True)
class _Fit:
    """The formats that hold every proven range, and the quantized loop they were proven on."""

    formats: dict[str, Format]
    assigns: tuple[PlannedAssign, ...]
    qmodel: LoopModel
    Gq: np.ndarray
    E: np.ndarray
    guaranteed: dict[str, float]
    auth: dict[str, float]
    regime: dict[str, float]
    linear: bool


def _plan_once(d: ControllerSpec, p: Program, arith: Arith, margin: int) -> Plan:
    z = _Sizing.of(d, p, arith)
    ideal = loop_model(p, d.plant)
    W = signal_weights(ideal, d.signals)
    G_ideal = z.gains(ideal.A, ideal.B, ideal.C, ideal.D)
    ideal_range = {v: float(G_ideal[k] @ W) for k, v in enumerate(ideal.outputs)}
    u_var = dict(p.outputs)["u"]
    f = _fit(d, p, arith, margin, z, ideal_range, W)
    check_raw_ranges(p, f.formats, f.guaranteed, d.signals, f.assigns, z.label)
    lost = check_dropped(z.label, f.assigns, f.formats, f.guaranteed, frozenset(p.residues))
    try:
        error_bound, coef_bound = error_bounds(f.qmodel, ideal, f.Gq, f.E, W, u_var, plant_outputs(d.plant))
    except PlanError as exc:
        raise PlanError(f"plan {z.label}: {exc}") from None
    tracked = f"y{d.plant.tracked + 1}"
    return Plan(
        controller=p.controller,
        arith=arith,
        margin_bits=margin,
        program=p,
        formats=f.formats,
        assigns=f.assigns,
        guaranteed={v: f.guaranteed[v] for v in p.variables + plant_outputs(d.plant)},
        ideal_range=ideal_range,
        error_bound=error_bound,
        coefficient_error_bound=coef_bound,
        ideal_poles=ideal.poles(p.h),
        quantized_poles=f.qmodel.poles(p.h),
        # the unlimited output of the deployed (quantized, rounding) loop inside the limits
        linear_guarantee=f.linear,
        bounds=d.signals,
        u_var=u_var,
        spec=d,
        notes=tuple(_notes(d.signals, z, f) + lost),
        limited_regime=f.regime,
        offset=_offset_proof(p, f.assigns, f.qmodel) if d.plant.thesis else None,
        authority=_authority_table(z, f, margin, arith),
        tracked=tracked,
        bound_sources=bound_sources(f.qmodel, f.Gq, f.E, tracked),
    )


def _fit(
    d: ControllerSpec, p: Program, arith: Arith, margin: int, z: _Sizing, ideal_range: dict[str, float], W: np.ndarray
) -> _Fit:
    """Formats from the ideal ranges, then one more integer bit for each group whose range,
    proven on the quantized loop with its roundings, does not fit, until every one fits."""
    s, raw = d.signals, z.raw
    int_bits = {v: z.need(p, v, ideal_range, margin, arith) for v in p.variables} | {
        v: math.ceil(math.log2(f.max_real)) for v, f in raw.items()
    }
    res_formats: dict[str, Format] = {}
    floor_ranges(p, int_bits, z.groups, z.limited | set(raw), arith)
    fixed_size = z.limited | z.residue_vars | set(raw)
    for _ in range(MAX_ITERATIONS):
        formats = {v: format_for(arith, int_bits[v]) for v in p.variables} | res_formats | raw
        assigns = raw_limits(p, _plan_assigns(p, formats, arith, res_formats, z.label))
        qmodel = loop_model(quantized_program(p, assigns), d.plant)
        _check_stable(p, qmodel, ideal_range, z.label)
        Gq = z.gains(qmodel.A, qmodel.B, qmodel.C, qmodel.D)
        E = error_weights(p, qmodel, formats, assigns)
        guaranteed = {v: float(Gq[k] @ (W + E)) for k, v in enumerate(qmodel.outputs)}
        auth = _authority(qmodel, Gq, W, E, z.effort, max(z.limit_mag, s.d_max))
        linear = all(guaranteed[c] <= min(-s.u_min, s.u_max) for c in z.clamped)
        regime = {} if linear else limited_regime(p, guaranteed, z.limited, z.limit_mag)
        grown = set()  # one more bit per group and pass
        for v in p.variables:
            if v in fixed_size or z.groups[v] in grown:
                continue
            # (the authority range is for loads at the limits themselves: no margin on top)
            if max(max(guaranteed[v], regime.get(v, 0.0)) * 2.0**margin, auth.get(v, 0.0)) > formats[v].max_real:
                wider = int_bits[v] + 1
                for x in p.variables:
                    if z.groups[x] == z.groups[v]:
                        int_bits[x] = wider
                grown.add(z.groups[v])
        if not grown:
            return _Fit(formats, assigns, qmodel, Gq, E, guaranteed, auth, regime, linear)
    worst = max((v for v in p.variables if v not in fixed_size), key=lambda v: guaranteed[v] / formats[v].max_real)
    raise PlanError(
        f"plan {z.label}: {worst} cannot fit its word: its proven range grows with its own rounding "
        f"({guaranteed[worst]:.4g} at {formats[worst].q})"
    )


def _notes(s: SignalsConfig, z: _Sizing, f: _Fit) -> list[str]:
    """The plan's notes: the limited regime, and the coefficients that round to 0."""
    notes = [] if f.linear else [_limits_note(s, max(f.guaranteed[c] for c in z.clamped), f.regime)]
    return notes + [
        f"{a.target}: coefficient {t.source} = {t.ideal:.3g} rounds to 0 and is dropped" for a in f.assigns for t in a.dropped
    ]


def _authority_table(z: _Sizing, f: _Fit, margin: int, arith: Arith) -> dict[str, tuple[float, int]]:
    """The effort variables whose authority range exceeds their declared one, with the integer
    bits that adds (a variable that only shares the format of one that does, like r with y, is
    not listed)."""
    declared = {v: max(f.guaranteed[v], f.regime.get(v, 0.0)) for v in z.effort}
    return {
        v: (f.auth[v], max(0, f.formats[v].int_bits - int_bits_for(declared[v], margin, arith)))
        for v in sorted(z.effort)
        if f.auth[v] > declared[v]
    }


def _effort_variables(p: Program, groups: dict[str, str], limited: set[str], raw: set[str]) -> set[str]:
    """The variables sized for any load the output limits can balance: those that carry the
    control effort (their rest value moves with u: integrators, disturbance estimates, the
    unlimited output), the measurements, whose transient under such a load can exceed the
    declared signals', the fine sums of two-part coefficients, which read the measurements, and
    whatever shares a format with one of them; not the ``limited`` variables (the output limit
    bounds them) nor the ``raw`` [io] words (their converters do). For the two-mass plant only,
    whose rest model this is: elsewhere no variable is sized for such loads."""
    reads = set(p.measures) | {f for f, _ in p.fine}
    effort = ({v for v, rho in dict((p.rest or rest_vectors(p))[1]).items() if rho != 0} | reads) - limited
    return (effort | {v for v in p.variables if groups[v] in {groups[e] for e in effort}}) - limited - raw


def _check_stable(p: Program, qmodel: LoopModel, ideal_range: dict[str, float], label: str) -> None:
    """Refuse a quantized loop that is not (robustly) stable, naming the states that the
    declared signals do not excite (a zero range gives them a word with no integer bits)."""
    radius = float(np.max(np.abs(np.linalg.eigvals(qmodel.A))))
    if radius < 1.0 - 1e-10:
        return
    top = max(ideal_range[v] for v in p.variables)
    idle = sorted(v for v in p.states if ideal_range[v] < 1e-6 * top)
    hint = (
        f"; not excited by the declared signals (range ~0): {', '.join(idle)}; declare signals.d_max or signals.n_max > 0"
        if idle
        else ""
    )
    raise PlanError(f"plan {label}: the quantized closed loop is unstable (largest |z| = {radius:.12f}){hint}")


def _limits_note(s: SignalsConfig, worst_u: float, regime: dict[str, float]) -> str:
    return (
        f"the unlimited output can reach {worst_u:.4g} for the declared signals, beyond the limits "
        f"[{s.u_min:g}, {s.u_max:g}]: the ranges are proven only while the limits are inactive"
        + (f"; {', '.join(sorted(regime))} are sized for the limited regime too" if regime else "")
    )


def _plan_assigns(
    p: Program, formats: dict[str, Format], arith: Arith, res_formats: dict[str, Format], label: str
) -> tuple[PlannedAssign, ...]:
    """Every assignment planned with ``formats``. A residue is a word on its assignment's
    accumulator binary point; where other assignments read it (the low word of an extended
    state) its format enters theirs, so the assignments are planned again until the residue
    formats are settled (``formats`` and ``res_formats`` are updated in place)."""
    reread = any(t.var in p.residues for a in p.assigns for t in a.terms)
    for _ in range(8):
        assigns = tuple(plan_assign(a, formats, arith, p.rest) for a in p.assigns)
        new = {}
        for pa in assigns:
            if pa.residue:
                new[pa.residue] = new[p.next_of(pa.residue)] = Format(word=arith.word, frac=pa.acc_frac)
        settled = all(formats.get(v) == f for v, f in new.items())
        formats.update(new)
        res_formats.update(new)
        if settled or not reread:
            return assigns
    raise PlanError(f"plan {label}: the residue formats do not settle")


def _authority(model: LoopModel, G: np.ndarray, W: np.ndarray, E: np.ndarray, effort: set[str], load: float) -> dict[str, float]:
    """Ranges of the effort variables for a constant load of up to ``load`` (what the output
    limits can balance) on top of the declared signals: |step response from d| * load plus the
    l1 bound from everything else. The step response is summed until it has settled (its
    remaining l1 tail below 1e-9 of its value, bounded as in :mod:`ctrlgen.fixed.l1`)."""
    if not effort:
        return {}
    rows = [model.out(v) for v in effort]
    kd = model.inp("d")
    C, b = model.C[rows], model.B[:, kd]
    s = model.D[rows, kd].astype(float).copy()
    peak = np.abs(s)
    x = b.copy()
    stop = 1e-12 * max(1.0, float(np.linalg.norm(b)))
    K = 256  # a block of K samples per product, as in ctrlgen.fixed.l1
    blocks = [C]
    for _ in range(K - 1):
        blocks.append(blocks[-1] @ model.A)
    Cpow, AK = np.vstack(blocks), np.linalg.matrix_power(model.A, K)
    for _ in range(200_000 // K):
        sums = s + np.cumsum((Cpow @ x).reshape(K, len(rows)), axis=0)
        peak = np.maximum(peak, np.abs(sums).max(axis=0))
        s = sums[-1]
        x = AK @ x
        if np.linalg.norm(x) < stop:
            break
    W0 = W.copy()
    W0[kd] = 0.0
    rest = G[rows] @ (W0 + E)
    # the tail after the loop is below 1e-12 |b| in state norm: covered by a relative hair
    return {v: float(peak[i] * load * (1.0 + 1e-6) + rest[i]) for i, v in enumerate(effort)}


def _offset_proof(p: Program, assigns: tuple[PlannedAssign, ...], qmodel: LoopModel) -> OffsetProof:
    """The exact rest-point check on the plan's integers, with the floating-point DC gains of the
    quantized loop beside it (for the report)."""
    coefs = {}
    for a, pa in zip(p.assigns, assigns):
        real = {(t.var, t.source): Fraction(t.coef) / Fraction(2) ** t.frac for t in pa.terms}
        for j, t in enumerate(a.terms):
            coefs[(a.target, j)] = real.get((t.var, t.source), Fraction(0))
    n = qmodel.A.shape[0]
    dc = qmodel.C @ np.linalg.solve(np.eye(n) - qmodel.A, qmodel.B) + qmodel.D
    y2 = qmodel.out("plant_y2")
    return prove_offset_free(p, coefs, float(dc[y2, qmodel.inp("r")]), float(dc[y2, qmodel.inp("d")]))


def _worth(d: ControllerSpec, effect: float) -> bool:
    """Whether more arithmetic (two-part coefficients, rounding-error feedback at a shift of
    word - 1) is spent on a coefficient or a rounding whose effect on the tracked output is
    ``effect``: only where it reaches the accuracy the application asks (``[fixed]
    max_error_y``, 1e-6 m by default, the 32-bit loops' steady state). At 32 bits such an
    effect is about 1e-8, so another product would buy nothing there, and would cost (five more
    residues took pfoh_lqg32's step on the ATmega328P over 10 % of its period)."""
    return effect >= d.max_error_y


def _feedback_targets(d: ControllerSpec, plan: Plan) -> tuple[str, ...]:
    """Assignments where rounding-error feedback lowers the rounding's share of the bounds on
    y2 and u. A residue only shapes its own error (e_k - e_{k-1}), so the contributions with
    and without feedback are compared input by input, on the loop with feedback everywhere."""
    p = plan.program
    rows = [plan.u_var, "plant_y2"]

    def gains(m):
        sel = [m.out(r) for r in rows]
        return l1_gains(m.A, m.B, m.C[sel], m.D[sel])

    m0 = loop_model(plan.quantized_program(), d.plant)
    G0 = gains(m0)
    # The residue is a word on the accumulator's binary point, so the shift stays below the
    # word length (plan_assign; :func:`_with_feedback` drops a target whose shift grows out of
    # range). At a shift of word - 1 the residue takes the whole word: feedback there only
    # where the rounding can move y2 by the accuracy asked (:func:`_worth`; at 32 bits none can). A fine partial sum
    # is no candidate: it is rounded at most a few bits above its target's accumulator point,
    # and feedback on it did not lower the 16-bit PID's bound but moved its limit cycle from
    # 0.96 to 1.03 LSB.
    fine = {f for f, _ in p.fine}

    def room(pa) -> bool:
        if pa.shift == plan.word - 1:
            return _worth(d, float(G0[1, m0.inp(f"e_{pa.target}")]) * 0.5 * plan.formats[pa.target].lsb)
        return 0 < pa.shift <= plan.word - 2

    eligible = [pa.target for pa in plan.assigns if not pa.exact and pa.clamp is None and pa.target not in fine and room(pa)]
    if not eligible:
        return ()
    m1 = loop_model(quantized_program(p, plan.assigns).with_feedback(eligible), d.plant)
    G1 = gains(m1)
    scale = np.array([1.0 / max(plan.error_bound["u"], 1e-300), 1.0 / max(plan.error_bound["y2"], 1e-300)])
    # a rounding that is constant at rest moves y2 by its DC gain; with feedback it cannot
    y2 = m0.out("plant_y2")
    dc = m0.C[y2] @ np.linalg.solve(np.eye(m0.A.shape[0]) - m0.A, m0.B) + m0.D[y2]
    offset = {t: abs(float(dc[m0.inp(f"e_{t}")])) * 0.5 * plan.formats[t].lsb for t in eligible}
    tiny = 1e-3 * plan.error_bound["y2"]
    return tuple(
        t for t in eligible if float(scale @ G1[:, m1.inp(f"e_{t}")]) < float(scale @ G0[:, m0.inp(f"e_{t}")]) or offset[t] > tiny
    )


FINE_SHARE = 0.25
"""An assignment gets two-part coefficients (:meth:`Program.with_fine_parts`) when its
coefficients' quantization alone makes up at least this share of the coefficient bound on the
tracked output (the bound with that assignment's coefficients exact is lower by this share),
and worth it (:func:`_worth`)."""


def _fine_targets(d: ControllerSpec, plan: Plan) -> tuple[str, ...]:
    """The assignments whose coefficient error dominates the coefficient bound on the tracked
    output (:data:`FINE_SHARE`): each one's coefficients set to their ideal values in turn,
    the bound recomputed as the plan computes it."""
    p, y = plan.program, plan.tracked
    total = plan.coefficient_error_bound[y]
    ideal = loop_model(p, d.plant)
    W = signal_weights(ideal, plan.bounds)
    quant = quantized_program(p, plan.assigns)
    out = []
    for a, pa in zip(p.assigns, plan.assigns):
        if len(a.terms) < 2 or all(t.real == t.ideal for t in pa.terms + pa.dropped):
            continue
        m = loop_model(quant.with_coefficients({(a.target, j): t.coef for j, t in enumerate(a.terms)}), d.plant)
        if np.max(np.abs(np.linalg.eigvals(m.A))) >= 1.0:
            continue
        gain = total - float(difference_l1(m, ideal)[m.out(f"plant_{y}")] @ W)
        if gain >= FINE_SHARE * total and _worth(d, gain):
            out.append(a.target)
    return tuple(out)


def _fine_plan(d: ControllerSpec, base: Plan, arith: Arith, margin: int) -> Plan:
    """``base`` with two-part coefficients on :func:`_fine_targets`. The coarse parts come from
    base's integers (:func:`ctrlgen.fixed.scaling.coarse_parts`), each dropping as many bits as
    it takes for the fine sum's format to be no finer than its target's accumulator (else the
    target could not add it exactly: its coefficient 1 would have a negative number of fraction
    bits). ``base`` itself if nothing pays, or if the result cannot be planned or would not keep
    the rest point exact."""
    p = base.program
    drop = dict.fromkeys(_fine_targets(d, base), 1)
    for _ in range(4):
        if not drop:
            return base
        coarse = {
            a.target: coarse_parts(a, pa, p.rest, drop[a.target]) for a, pa in zip(p.assigns, base.assigns) if a.target in drop
        }
        q = p.with_fine_parts(coarse)
        try:
            plan = _plan_program(d, replace(q, rest=rest_vectors(q)), arith, margin)
        except PlanError:  # (e.g. a fine term that rounds to 0 where it matters)
            return base
        # the fraction bits of the fine sum's coefficient 1 in its target (< 0: not exact)
        over = {t: -next(x.frac for x in plan.assign(t).terms + plan.assign(t).dropped if x.var == f) for f, t in q.fine}
        if all(v <= 0 for v in over.values()):
            return plan if plan.offset is not None and plan.offset.offset_free else base
        drop = {t: drop[t] + max(0, v) for t, v in over.items()}
    return base


DOUBLE_WORD_TOLERANCE = 1.1
"""The double-word reads of the states with feedback are kept unless they raise the bound on
y2 by more than this factor. A state read through its rounding keeps that rounding in the
loop at rest, where the quantized measurements and the output form slow limit cycles of a few
LSB around the rest point (the 16-bit PI: 4.4 LSB of y2 with the integrator read rounded, 0.56
read whole); the l1 bound, a worst case over every alignment of the roundings, does not see
that, so a small increase of the bound is accepted for it."""


def _feedback_plan(d: ControllerSpec, base: Plan, arith: Arith, margin: int) -> Plan:
    """The difference+feedback plan: rounding-error feedback (:func:`_with_feedback`) on
    ``base``, and on ``base`` with two-part coefficients where they pay (:func:`_fine_plan`);
    the one with the smaller bound on y2 (the fine parts are chosen on the plan without
    feedback, and feedback can change what they buy: the 16-bit PI's double-word integrator
    already has the precision its fine sum would add)."""
    plain = _with_feedback(d, base, arith, margin)
    fine_base = _fine_plan(d, base, arith, margin)
    if fine_base is base:
        return plain
    fine = _with_feedback(d, fine_base, arith, margin)
    return fine if bound_tracked(fine) < bound_tracked(plain) else plain


def _with_feedback(d: ControllerSpec, base: Plan, arith: Arith, margin: int) -> Plan:
    """``base`` with rounding-error feedback on the targets of :func:`_feedback_targets`, with
    the states that get it read as double words (state + residue, :meth:`Program.with_feedback`)
    where that keeps the bound on y2 (see :data:`DOUBLE_WORD_TOLERANCE`)."""
    targets = list(_feedback_targets(d, base))
    p0 = base.program

    def plan_with(extend: bool) -> Plan:
        while True:
            try:
                ext = tuple(s for s in p0.states if p0.next_of(s) in set(targets)) if extend else ()
                p = replace(p0.with_feedback(targets, ext), realization="difference+feedback")
                return _plan_program(d, p, arith, margin)
            except FeedbackError as exc:  # its shift moved out of range: without it
                targets.remove(exc.target)

    whole = plan_with(True)
    if not any(t.var in whole.program.residues for a in whole.assigns for t in a.terms):
        return whole
    single = plan_with(False)
    return whole if bound_tracked(whole) <= DOUBLE_WORD_TOLERANCE * bound_tracked(single) else single


@numeric_stage("plan", PlanError)
def make_plan(
    realized: Realized,
    word: int | None = None,
    margin_bits: int | None = None,
    realization: str | None = None,
    max_error_y: float | None = None,
) -> Plan:
    """Plan the controller of ``realized`` (word, margin and the accuracy asked default to the
    config's [fixed], which its spec carries): :func:`plan_realizations`, in the state basis
    :func:`ctrlgen.fixed.basis.in_best_basis` chooses (a state-space controller's given one or
    the real Schur basis of its A)."""

    def plan_in(r: Realized) -> Plan:
        return plan_realizations(r, word, margin_bits, realization, max_error_y)

    return in_best_basis(plan_in, realized, realization, max_error_y)


def plan_realizations(
    realized: Realized,
    word: int | None = None,
    margin_bits: int | None = None,
    realization: str | None = None,
    max_error_y: float | None = None,
) -> Plan:
    """Plan the controller of ``realized`` (word, margin and the accuracy asked default to the
    config's [fixed], which its spec carries).

    Every realization of ``realized`` is planned and one is returned by the rule of
    :func:`select` (the cheapest offset-free one whose bound on the tracked output meets
    ``max_error_y``, else the most accurate), with all of them in ``candidates`` and the
    rule in ``selection``; ``realization`` forces one.

    Raises
    ------
    PlanError
        The quantized closed loop is unstable, or a variable cannot be made to fit its word.
    """
    spec, controller = realized.spec, realized.controller
    word = word or spec.word
    margin = spec.margin_bits if margin_bits is None else margin_bits
    if max_error_y is not None:  # the accuracy asked, for the choice and for what more arithmetic buys (_worth)
        spec = replace(spec, max_error_y=max_error_y)
    max_error_y = spec.max_error_y
    try:
        arith = arith_for(word)
    except ValueError as exc:
        raise PlanError(f"plan {controller}: {exc}") from None
    available = realized.realizations
    if realization is not None and realization not in available:
        raise PlanError(
            f"plan {controller}: realization {realization!r} does not apply (available: {', '.join(available)}; {WHICH_APPLY})"
        )
    names = available if realization is None else (realization,)
    plans: dict[str, Plan] = {}
    errors: dict[str, str] = {}
    for name in names:
        try:
            if name == "difference+feedback":
                base = plans.get("difference") or _plan_program(spec, realized.programs["difference"], arith, margin)
                plans[name] = _feedback_plan(spec, base, arith, margin)
            else:
                plans[name] = _plan_program(spec, realized.programs[name], arith, margin)
        except PlanError as exc:
            if realization is not None:
                raise
            errors[name] = str(exc)
    if not plans:
        raise PlanError(next(iter(errors.values())))
    planned = [candidate_row(plans[n]) for n in names if n in plans]
    tracked = next(iter(plans.values())).tracked
    row, selection = select(planned, max_error_y, forced=realization is not None, tracked=tracked)
    rows = tuple(planned) + tuple({"realization": n, "error": e} for n, e in errors.items())
    return replace(plans[row["realization"]], candidates=rows, selection=selection)
