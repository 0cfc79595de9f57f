"""The sign-off box: one verdict per controller, made once from the plan, its SIL evidence and
the analyses given, and shown at the top of the index and of each controller page and written
into report.json, so the three cannot disagree.

A criterion is the C's (it does what its plan says), the plan's (the accuracy asked of the
word length) or the design's (a campaign failure the float design shares): the verdict names
whose failure it is, since each calls for a different fix.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from ctrlgen.sil.review.analyses import Analyses
from ctrlgen.sil.review.html import esc, table, verdict

HEADROOM_RISK = 1.0  # bits: a proven range within one bit of its format's limit
COEF_RISK = 0.01  # a coefficient's relative error above 1 %
STEADY_RISK = 10.0  # the C's steady-state |r - y| this many times the float design's
SHOWN = 6  # risks in the box (its first screen); report.json has them all


@dataclass(frozen=True)
class Criterion:
    name: str
    threshold: str
    value: str
    ok: bool | None  # None: not run
    whose: str  # "C", "plan" or "design"
    anchor: str  # where the page shows it


@dataclass(frozen=True)
class Risk:
    weight: float  # larger first
    text: str
    anchor: str


@dataclass(frozen=True)
class SignOff:
    criteria: tuple[Criterion, ...]
    assumptions: tuple[str, ...]
    risks: tuple[Risk, ...]

    @property
    def failed(self) -> tuple[Criterion, ...]:
        return tuple(c for c in self.criteria if c.ok is False)

    @property
    def verdict(self) -> str:
        return "fail" if self.failed else "pass"

    def reason(self) -> str:
        """The verdict in one line: whose failure, and which criteria."""
        if not self.failed:
            skipped = [c.name for c in self.criteria if c.ok is None]
            return "pass" + (f" ({', '.join(skipped)}: not run)" if skipped else "")
        by = {}
        for c in self.failed:
            by.setdefault(c.whose, []).append(f"{c.name} {c.value} (threshold {c.threshold})")
        return "fail: " + "; ".join(f"the {w}'s: " + ", ".join(v) for w, v in by.items())

    def to_json(self) -> dict:
        return {
            "verdict": self.verdict,
            "reason": self.reason(),
            "criteria": [asdict(c) for c in self.criteria],
            "assumptions": list(self.assumptions),
            "risks": [asdict(r) for r in self.risks],
        }


def sign_off(plan, result: dict | None, analyses: Analyses, prefix: str, stale: bool) -> SignOff:
    """The sign-off of one controller: ``result`` is its SIL result (``ctrlgen sil --json``'s
    row, with the evidence's ``steady_error`` and ``steady_error_float``), None when no run was
    made; ``stale``: generated/ does not hold this config's C."""
    name, word = plan.controller, plan.word
    crit = _run_criteria(result) + _plan_criteria(plan) + _analysis_criteria(analyses, prefix, name, word)
    return SignOff(tuple(crit), _assumptions(plan, result), _risks(plan, result, crit, stale))


def _ratio(e: float, b: float) -> str:
    return f"{e:.3g} ≤ {b:.3g}" if e <= b else f"{e:.3g} > {b:.3g}"


def _run_criteria(r: dict | None) -> list[Criterion]:
    if r is None:
        return [Criterion("SIL run", "made", "not run", None, "C", "evidence")]
    out = [
        Criterion(
            "C = bit-true model",
            "0 LSB on every step",
            f"{r['max_abs_diff_bittrue']} LSB",
            r["max_abs_diff_bittrue"] == 0,
            "C",
            "evidence",
        )
    ]
    for k in sorted(k for k in r if k.startswith("max_abs_err_")):
        z = k[len("max_abs_err_") :]
        b = r.get(f"error_bound_{z}", r.get(f"bound_{z}"))
        if b is None:
            continue
        label = f"|Δ{z.removesuffix('_ideal')}| {'vs the ideal design' if z.endswith('_ideal') else 'vs the float program'}"
        out.append(Criterion(label, "the proven bound", _ratio(r[k], b), r[k] <= b, "C", "evidence"))
    return out


def _plan_criteria(plan) -> list[Criterion]:
    s = plan.selection
    if s is None or not s.max_error_y > 0:
        return []
    ok = s.bound <= s.max_error_y
    return [
        Criterion(
            f"accuracy asked on {s.tracked}",
            f"fixed.max_error_y = {s.max_error_y:.3g}",
            f"bound {s.bound:.3g}",
            ok,
            "plan",
            "proofs",
        )
    ]


def _analysis_criteria(a: Analyses, prefix: str, name: str, word: int) -> list[Criterion]:
    out = []
    eva = a.eva.get(prefix)
    n = sum(r["alarms"] for r in eva) if eva else None
    out.append(
        Criterion(
            "Frama-C Eva", "0 alarms", "not run" if n is None else f"{n} alarms", None if n is None else n == 0, "C", "analyses"
        )
    )
    w = a.wp.get(prefix)
    out.append(
        Criterion(
            "Frama-C WP",
            "every goal proved",
            "not run" if w is None else f"{w['proved']}/{w['goals']} proved",
            None if w is None else w["proved"] == w["goals"],
            "C",
            "analyses",
        )
    )
    m = a.misra.get(prefix)
    ok_m = None if m is None else m.get("mandatory", 1) == 0 and m.get("unjustified", 1) == 0
    out.append(
        Criterion(
            "MISRA C:2012",
            "every finding justified",
            "not run" if m is None else f"{m.get('unjustified')} unjustified",
            ok_m,
            "C",
            "analyses",
        )
    )
    return out + _campaign_criteria(a, name, word)


def _campaign_criteria(a: Analyses, name: str, word: int) -> list[Criterion]:
    groups = (a.campaign or {}).get("groups", {}).get(name, {})
    g, f = groups.get(str(word)), groups.get("float", {})
    if not g or not g.get("pass"):
        return [Criterion("campaign", "every run passes", "not run", None, "C", "analyses")]
    out = []
    for k, p in sorted(g["pass"].items()):
        fp = f.get("pass", {}).get(k)
        whose = "design" if fp is not None and fp <= p else "C"
        shared = f", float {100 * fp:.1f} %" if fp is not None and p < 1.0 else ""
        out.append(
            Criterion(
                f"campaign: {k}", "100 % of runs", f"{100 * p:.1f} % of {g.get('runs')}{shared}", p == 1.0, whose, "analyses"
            )
        )
    return out


def _assumptions(plan, r: dict | None) -> tuple[str, ...]:
    b = plan.bounds
    out = [
        f"the plant is the model the design was made for, sampled exactly (h = {plan.program.h:g} s)",
        f"the declared signals: |r| ≤ {b.r_max:g}, |d| ≤ {b.d_max:g}, |n| ≤ {b.n_max:g}"
        + ("" if r is None or r.get("declared_signals", True) else " (the thesis scenario exceeds them)"),
        "the output limits stay inactive: "
        + ("proven for the declared signals" if plan.linear_guarantee else "NOT guaranteed for the declared signals"),
    ]
    return tuple(out)


def _evidence_risks(plan, crit: list[Criterion], stale: bool) -> list[Risk]:
    """What the evidence does not show: C that is not the config's, an accuracy asked and not
    met, a campaign's failed criteria, output limits that can engage."""
    out = []
    if stale:
        out.append(Risk(100.0, "generated/ does not hold this config's C: the evidence is about the C rendered here", "code"))
    s = plan.selection
    if s is not None and s.max_error_y > 0 and s.bound > s.max_error_y:
        out.append(
            Risk(
                50.0 + math.log10(s.bound / s.max_error_y),
                f"accuracy asked not met: bound on {s.tracked} {s.bound:.3g} > {s.max_error_y:.3g} (a longer word or a looser fixed.max_error_y)",
                "proofs",
            )
        )
    for c in crit:
        if c.name.startswith("campaign") and c.ok is False:
            out.append(
                Risk(
                    40.0,
                    f"{c.name}: {c.value}" + (" (the design's: the float design fails as often)" if c.whose == "design" else ""),
                    "analyses",
                )
            )
    if not plan.linear_guarantee:
        out.append(Risk(30.0, "the output limits can engage for the declared signals: the bounds assume they do not", "proofs"))
    return out


def _format_risks(plan) -> list[Risk]:
    """The plan's notes of lost or dropped precision, and variables with little headroom."""
    out = []
    for note in plan.notes:
        if "lost" in note:
            out.append(Risk(25.0, note, "plan"))
        elif "dropped" in note and "low word" not in note:
            out.append(Risk(4.0, note, "plan"))
    for v in plan.formats:
        if v.removesuffix("_next") in plan.program.residues:
            continue  # a residue's range is half an LSB by construction
        h = plan.headroom_bits(v)
        if h < HEADROOM_RISK:
            out.append(Risk(10.0 + HEADROOM_RISK - h, f"{v}: {h:.2f} bits of headroom above its proven range", f"v-{v}"))
    return out


def _assign_risks(plan, asg) -> list[Risk]:
    """An assignment's accumulator with little headroom, and its coefficients far from ideal."""
    out = []
    h = plan.acc_headroom_bits(asg)
    if h < HEADROOM_RISK:
        out.append(
            Risk(
                3.0 + HEADROOM_RISK - h,
                f"{asg.target}: accumulator headroom {h:.2f} bits (proven for any word values)",
                f"a-{asg.target}",
            )
        )
    fine = asg.target in {f for f, _ in plan.program.fine}
    for j, t in enumerate(asg.terms):
        # a two-part coefficient's low word, or a residue's feedback, is a correction of a
        # correction: its own relative error says nothing of the sum's
        part = fine or "low word" in t.source or t.var in plan.program.residues
        if t.rel_error > COEF_RISK and not part:
            out.append(
                Risk(
                    5.0 + t.rel_error,
                    f"{asg.target}: coefficient {t.source} of {t.var} off by {100 * t.rel_error:.3g} %",
                    f"t-{asg.target}-{j}",
                )
            )
    return out


def _risks(plan, r: dict | None, crit: list[Criterion], stale: bool) -> tuple[Risk, ...]:
    """The risks, largest first (equal weights in the order found); a campaign's from its
    failed criteria in ``crit``."""
    out = _evidence_risks(plan, crit, stale) + _format_risks(plan)
    for asg in plan.assigns:
        out += _assign_risks(plan, asg)
    if r is not None and r.get("steady_error") is not None:
        e, ef = r["steady_error"], r.get("steady_error_float", 0.0)
        if e > STEADY_RISK * ef and e > 0:
            out.append(Risk(8.0, f"steady-state |r - y2| of the C {e:.3g} against {ef:.3g} in float", "evidence"))
    return tuple(sorted(out, key=lambda x: -x.weight))


def box(s: SignOff, href: str = "") -> str:
    """The sign-off box of a controller page (``href`` "" ) or of one index row (``href`` the page)."""
    rows = [
        [
            esc(c.name),
            esc(c.threshold),
            esc(c.value),
            verdict(c.ok, "pass", "FAIL") if c.ok is not None else '<span class="muted">not run</span>',
            esc(c.whose),
        ]
        for c in s.criteria
    ]
    risks = (
        "".join(f'<li><a href="{esc(href)}#{esc(k.anchor)}">{esc(k.text)}</a></li>' for k in s.risks[:SHOWN])
        or "<li>none found</li>"
    )
    if len(s.risks) > SHOWN:
        risks += f'<li class="muted">{len(s.risks) - SHOWN} more (report.json lists every one)</li>'

    assume = "".join(f"<li>{esc(x)}</li>" for x in s.assumptions)
    return (
        f'<section class="signoff" id="signoff"><p class="verdict">Verdict: {verdict(s.verdict == "pass", "PASS", "FAIL")} '
        f"<span>{esc(s.reason())}</span></p>"
        f'<div class="cols"><div>{table(["criterion", "threshold", "value", "result", "whose"], rows, left=3)}</div>'
        f"<div><h3>Risks, largest first</h3><ol>{risks}</ol><h3>Assumes</h3><ul>{assume}</ul></div></div></section>"
    )


def site_box(rows: list[dict]) -> str:
    """The index's sign-off: the site's verdict and each failing controller's reason."""
    bad = [r for r in rows if r["signoff"]["verdict"] != "pass"]
    items = "".join(
        f'<li><a href="{esc(r["prefix"])}.html#signoff">{esc(r["prefix"])}</a>: {esc(r["signoff"]["reason"])}</li>' for r in bad
    )
    head = f"all {len(rows)} controllers pass" if not bad else f"{len(bad)} of {len(rows)} controllers fail"
    return (
        f'<section class="signoff" id="signoff"><p class="verdict">Verdict: {verdict(not bad, "PASS", "FAIL")} <span>{esc(head)}</span></p>'
        + (f"<ul>{items}</ul>" if items else "")
        + "</section>"
    )


CSS = (
    ".signoff{border:2px solid #999;padding:4px 10px;margin:0 0 12px;background:#fcfcfc}"
    ".signoff .verdict{font-size:16px;margin:4px 0}.signoff .cols{display:flex;gap:16px}.signoff .cols>div{flex:1 1 0}"
    ".signoff h3{font-size:14px;margin:6px 0 2px}.signoff ol,.signoff ul{margin:2px 0;padding-left:20px}"
    ".signoff table{margin:4px 0}"
)
