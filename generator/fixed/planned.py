"""The plan as a value: :class:`Plan` (every format, integer coefficient, proven range and
bound of one realized controller, made by :func:`ctrlgen.fixed.plan.make_plan`) and the
:class:`Selection` that says why its realization was chosen among the candidates."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ctrlgen.config_sections import SignalsConfig
from ctrlgen.fixed.arith import Arith, Format
from ctrlgen.fixed.bound import ErrorBound
from ctrlgen.fixed.scaling import PlannedAssign, quantized_program
from ctrlgen.realization.program import Program
from ctrlgen.realization.rest import OffsetProof
from ctrlgen.realization.spec import ControllerSpec

TIE = 1e-6
"""A coefficient this close (in LSB) to a rounding tie is named in the plan's facts: double
precision, with its 1e-11 relative noise on the state-feedback designs, could not decide it."""


@dataclass(frozen=True)
class Selection:
    """The rule that picked a realization: ``rule`` is "forced", "only", "cheapest" (the
    cheapest offset-free candidate whose bound on the tracked output meets ``max_error_y``)
    or "most accurate" (``max_error_y`` 0, or no such candidate: ``fallback``)."""

    rule: str
    max_error_y: float
    tracked: str = "y2"
    bound: float = 0.0
    """The chosen candidate's bound on the tracked output against the ideal design."""
    fallback: bool = False

    def text(self) -> str:
        req = f"fixed.max_error_y = {self.max_error_y:.3g}"
        y = self.tracked
        if self.rule == "forced":
            return "forced"
        if self.rule == "only":
            return "the only realization of this controller"
        if self.rule == "cheapest":
            return f"the cheapest offset-free candidate whose bound on {y} ({self.bound:.3g}) meets {req}"
        if self.fallback:
            return (
                f"realization choice: no offset-free candidate's bound on {y} meets {req}; "
                f"the most accurate is used (bound on {y} {self.bound:.3g})"
            )
        return f"the most accurate candidate ({req})"

    def to_json(self) -> dict[str, Any]:
        return {
            "rule": self.rule,
            "max_error_y": self.max_error_y,
            "bound": self.bound,
            "fallback": self.fallback,
            "text": self.text(),
        }


@dataclass(frozen=True)
class Plan:
    """Everything the C templates and the bit-true model print or run.

    Attributes
    ----------
    controller : str
    arith : Arith
        Word, accumulator and coefficient widths.
    margin_bits : int
    program : Program
        The ideal (float-coefficient) program.
    formats : dict
        Variable -> Format.
    assigns : tuple of PlannedAssign
    guaranteed : dict
        Proven bound of |v| (real units) with quantized coefficients and rounding.
    ideal_range : dict
        Bound of |v| for the ideal float loop (no rounding).
    error_bound, coefficient_error_bound : ErrorBound
        On u and the plant outputs y1 .. yp (y1, y2 for the two-mass plant): |integer - float
        with the same coefficients| and |float quantized - float ideal|.
    ideal_poles, quantized_poles : ndarray
        Closed-loop poles (log(z)/h) with ideal and quantized coefficients.
    linear_guarantee : bool
        The unlimited output stays inside the limits for every declared input, so the output
        clamp never engages and the linear analysis holds.
    bounds : SignalsConfig
        The declared signal bounds and output limits used.
    spec : ControllerSpec
        The controller's plant, period, hold, header and float reference: with the plan, all
        that code generation and the SIL need.
    """

    controller: str
    arith: Arith
    margin_bits: int
    program: Program
    formats: dict[str, Format]
    assigns: tuple[PlannedAssign, ...]
    guaranteed: dict[str, float]
    ideal_range: dict[str, float]
    error_bound: ErrorBound
    coefficient_error_bound: ErrorBound
    ideal_poles: np.ndarray
    quantized_poles: np.ndarray
    linear_guarantee: bool
    bounds: SignalsConfig
    u_var: str
    spec: ControllerSpec
    notes: tuple[str, ...] = field(default=())
    limited_regime: dict[str, float] = field(default_factory=dict)
    """Ranges held with the output limits engaged (only where the limits can engage)."""
    offset: OffsetProof | None = None
    """The rest-point proof of the integers (:mod:`ctrlgen.realization.rest`)."""
    authority: dict[str, tuple[float, int]] = field(default_factory=dict)
    """Variables that carry the control effort, sized for any load the output limits can
    balance: var -> (range, integer bits this adds beyond the declared signals' range)."""
    candidates: tuple[dict[str, Any], ...] = ()
    """Every realization the plan evaluated, with its bounds (the chosen one included)."""
    tracked: str = "y2"
    """The plant output that follows r (a key of the error bounds: y1 .. yp)."""
    selection: Selection | None = None
    """Which rule picked this realization among the candidates (:func:`select`)."""
    bound_sources: tuple[tuple[str, float], ...] = ()
    """The rounding bound on the tracked output split by its sources (``error_inputs``: q_<input>
    the quantization of an input, e_<target> the rounding of an assignment), largest first:
    (source, its part of the bound in real units); the parts sum to the bound."""

    @property
    def realization(self) -> str:
        return self.program.realization

    @property
    def multiplies(self) -> int:
        return sum(len(a.terms) for a in self.assigns if a.copy_of is None and not (len(a.terms) == 1 and a.clamp))

    @property
    def state_words(self) -> int:
        return len(self.program.states)

    @property
    def word(self) -> int:
        return self.arith.word

    def quantized_program(self) -> Program:
        """The program with each coefficient replaced by the real value of its integer."""
        return quantized_program(self.program, self.assigns)

    @property
    def double_words(self) -> tuple[str, ...]:
        """States read as double words (state + its residue) by the other assignments."""
        read = {t.var for a in self.assigns for t in a.terms}
        return tuple(s for s in self.program.states if f"{s}_res" in read and f"{s}_res" in self.program.residues)

    def facts(self) -> tuple[str, ...]:
        """The realization's facts, one sentence each, worded once for the plan report and the
        C header: the rest-point proof, the rounding-error feedback, the double-word states, a
        choice of realization that could not meet the accuracy asked (``max_error_y``) and the
        authority sizing."""
        out = []
        if self.offset is not None:
            o = self.offset
            out.append(f"rest point: {o.text()}; {o.dc_text()}")
        fb = [a.target for a in self.assigns if a.residue]
        if fb:
            out.append(
                f"rounding-error feedback (the residue of each rounding is added back next step) on {len(fb)} "
                f"assignment(s): {', '.join(fb)}"
            )
        for f, t in self.program.fine:
            fa = self.assign(f)
            out.append(
                f"two-part coefficients: {t} adds the fine sum {f} ({len(fa.terms)} terms, accumulator Q.{fa.acc_frac} against "
                f"{t}'s Q.{self.assign(t).acc_frac}), so its coefficients carry the bits of two integers"
            )
        if self.double_words:
            out.append(f"read as double words (state + residue) wherever they are read: {', '.join(self.double_words)}")
        if self.selection is not None and self.selection.fallback:
            out.append(self.selection.text())
        ties = self.near_ties()
        if ties:
            out.append(
                f"near a rounding tie (within {TIE:g} LSB, decided by the design's exact value, the same on every machine): "
                + ", ".join(ties)
            )
        for v, (rng, bits) in self.authority.items():
            if not v.endswith("_next"):
                out.append(
                    f"authority: {v} covers any load the output limits can balance (|{v}| <= {rng:.4g}), "
                    f"{bits} bit(s) of precision beyond the declared signals' range"
                )
        return tuple(out)

    def near_ties(self) -> tuple[str, ...]:
        """Coefficients whose ideal value lies within :data:`TIE` LSB of a rounding tie: a
        design computed in double precision could round them either way on another machine."""
        out = []
        for a in self.assigns:
            for t in a.terms:
                x = math.ldexp(t.ideal / t.scale, t.frac)
                if abs(abs(x - math.floor(x)) - 0.5) < TIE and abs(x) >= 1.0:
                    out.append(f"{a.target}: {t.source} = {t.coef}")
        return tuple(out)

    def headroom_bits(self, var: str) -> float:
        """Bits between the proven range of ``var`` and the largest value of its format (inf for
        a variable that is always 0)."""
        g = self.guaranteed[var]
        return math.log2(self.formats[var].max_real / g) if g > 0 else math.inf

    def acc_headroom_bits(self, assign: PlannedAssign | None = None) -> float:
        """Bits between an assignment's proven accumulator bound and the accumulator's limit;
        without ``assign``, the smallest over the program."""
        assigns = self.assigns if assign is None else [assign]
        return min(math.log2(self.arith.acc_max / a.acc_bound) for a in assigns)

    def assign(self, target: str) -> PlannedAssign:
        for a in self.assigns:
            if a.target == target:
                return a
        raise KeyError(target)


# ---------------------------------------------------------------------------------------
