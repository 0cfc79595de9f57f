"""The pictures of one controller page: which SVGs to draw (for
:func:`ctrlgen.sil.drawn.drawn_all`) and the HTML that shows them, section by section."""

from __future__ import annotations

from pathlib import Path

from ctrlgen.design.poles import format_poles
from ctrlgen.sil.review import matrices, pictures
from ctrlgen.sil.review.html import SIGNAL_UNITS, esc


def figure(src: str, alt: str, caption: str) -> str:
    return f'<figure><img src="{esc(src)}" alt="{esc(alt)}"><figcaption>{esc(caption)}</figcaption></figure>'


class _Calls:
    """The drawing calls of a page's figures, each ``(path, fn, args)`` with the path put before
    the last argument (the title). A file already in ``drawn`` (a design shared by both word
    lengths) is not drawn again."""

    def __init__(self, plots: Path, drawn: set[str]):
        self.plots, self.drawn, self.calls = plots, drawn, []

    def add(self, fname: str, fn, *args) -> str:
        if fname not in self.drawn:
            self.drawn.add(fname)
            self.calls.append((self.plots / fname, fn, (*args[:-1], self.plots / fname, args[-1])))
        return f"plots/{fname}"


def _plan_pictures(calls: _Calls, prefix: str, plan) -> str:
    """The plan section's figures: headroom per variable and accumulator, coefficient errors."""
    variables, accs = pictures.headroom_data(plan)
    head = calls.add(
        f"headroom_{prefix}.svg",
        pictures.headroom_chart,
        variables,
        accs,
        plan.margin_bits,
        f"{prefix}: headroom (bits) between the proven range and the format's limit, smallest first",
    )
    coef = calls.add(
        f"coef_{prefix}.svg",
        pictures.coefficient_chart,
        pictures.coefficient_errors(plan),
        f"{prefix}: relative error of every coefficient (target: source), largest first",
    )
    return figure(
        head,
        "headroom per variable and accumulator",
        f"Headroom of every variable (its format's largest value over its proven |x|, in bits; red below the plan's "
        f"{plan.margin_bits} margin bit(s): a format that holds the output limits, or an accumulator) and of every "
        "assignment's accumulator (for any word values).",
    ) + figure(
        coef,
        "coefficient relative errors",
        "Relative error |real − ideal| / |ideal| of every coefficient, log axis; 'exact' where the integer is the value.",
    )


def _proof_pictures(calls: _Calls, prefix: str, plan) -> str:
    """The proofs section's figures: the parts of the rounding bound, the z-plane."""
    tracked, total, parts = pictures.bound_parts(plan)
    unit = SIGNAL_UNITS.get(tracked, "")
    bound = calls.add(
        f"bound_{prefix}.svg",
        pictures.bound_chart,
        tracked,
        total,
        parts,
        f"{prefix}: the rounding bound on {tracked}, {total:.4g} {unit}, by source",
    )
    zi, zq = pictures.z_poles(plan)
    zp = calls.add(f"zplane_{prefix}.svg", pictures.zplane_chart, zi, zq, f"{prefix}: closed-loop poles, z = exp(s h)")
    h = plan.program.h
    return figure(
        bound,
        "parts of the rounding bound",
        f"The rounding bound on {tracked} ({total:.4g} {unit}): each part is one assignment's rounding or one input's "
        "quantization; the parts sum to the bound.",
    ) + figure(
        zp,
        "z-plane",
        "Closed-loop poles of the float design (×) and with the quantized coefficients (○) against the unit circle. "
        f"As s = log(z)/h, h = {h:g} s: float {format_poles(plan.ideal_poles, h)}; quantized "
        f"{format_poles(plan.quantized_poles, h)}.",
    )


def page_figures(prefix: str, plan, dj: dict, ev, plots: Path, drawn: set[str]) -> tuple[list, dict]:
    """(figure calls, the page's pictures): ``pictures["matrices"]`` maps a design quantity to
    its grid's SVG, ``"plan"``, ``"proofs"`` are HTML, ``"evidence"`` maps a label to an SVG.
    A file already in ``drawn`` (a design shared by both word lengths) is not drawn again."""
    calls, name = _Calls(plots, drawn), plan.controller
    mats = {
        k: calls.add(matrices.file_name(name, k), matrices.heatmap, a, f"{name}: {k} ({a.shape[0]}×{a.shape[1]})")
        for k, a in matrices.matrices(dj).items()
    }
    plan_html = _plan_pictures(calls, prefix, plan)
    proofs_html = _proof_pictures(calls, prefix, plan)
    evidence = {}
    if ev is not None:
        B = {z: plan.error_bound[z] + plan.coefficient_error_bound[z] for z in ("u", "y1", "y2")}
        src = calls.add(
            f"errlog_{prefix}.svg",
            pictures.error_log,
            ev.fixed,
            ev.ideal,
            B,
            f"{prefix}: |generated C − ideal float design| on a log scale, thesis scenario",
        )
        evidence["|fixed minus float (ideal design)| on a log scale, the proven bound as a line"] = src
    return calls.calls, {"matrices": mats, "plan": plan_html, "proofs": proofs_html, "evidence": evidence}
