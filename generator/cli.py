"""Command line: ``ctrlgen design | thesis | simulate | plan | generate | sil``.

Bad input (config, options) prints one line ``ctrlgen: error: ...`` naming the field and exits
with status 2; nothing is written.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path

from .config import load_config
from .design import CONTROLLERS
from .errors import ConfigError, DesignError, PlanError
from .jsonio import dumps
from .realization import REALIZATIONS


def _plan_word(text: str) -> int:
    from .fixedpoint import WORDS

    try:
        w = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if w not in WORDS:
        raise argparse.ArgumentTypeError(f"{w} outside {WORDS.start}..{WORDS.stop - 1}")
    return w


class _Parser(argparse.ArgumentParser):
    """Usage errors as one line (the usage text is in --help)."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="ctrlgen", description="Thesis controllers for the ECP 210 and fixed-point C for them.")
    sub = ap.add_subparsers(dest="command", required=True)

    def cmd(name: str, help_: str, config: bool = True) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_, description=help_)
        if config:
            p.add_argument("--config", type=Path, help="TOML configuration (default: the thesis designs)")
        p.add_argument("--json", action="store_true", help="machine-readable output")
        return p

    cmd("design", "the four float designs")
    cmd("thesis", "every printed number of the thesis beside the reproduced value", config=False)
    sim = cmd("simulate", "float closed-loop simulation of the thesis scenario")
    sim.add_argument("--plot", type=Path, metavar="DIR", help="write PNG plots into DIR")
    plan = cmd("plan", "fixed-point plan: formats, integer coefficients, proven ranges and error bounds")
    plan.add_argument("--controller", choices=CONTROLLERS, help="one controller (default: all four)")
    plan.add_argument(
        "--word",
        type=_plan_word,
        metavar="N",
        help="word length 12..32 (default: the config's fixed.word; C is generated for 16 and 32)",
    )
    plan.add_argument("--realization", choices=REALIZATIONS, help="force a realization (default: the best candidate)")
    plan.add_argument(
        "--max-error-u",
        type=_positive_float,
        metavar="X",
        help="report which word length keeps the error on u (rounding plus coefficients) below X",
    )
    gen = cmd("generate", "render the C of every controller at both word lengths into a folder")
    gen.add_argument("--out", type=Path, default=Path("generated"), help="output folder (default: generated)")
    gen.add_argument("--check", action="store_true", help="exit 1 if the folder differs from what would be generated")
    sil = cmd("sil", "software in the loop: compile the C, run it against the exact sampled plant")
    sil.add_argument("--controller", choices=CONTROLLERS, help="one controller (default: all four)")
    sil.add_argument("--word", type=int, choices=(16, 32), help="word length (default: the config's fixed.word)")
    sil.add_argument("--scenario", default="thesis", help="'thesis' (default) or 'random:SEED'")
    sil.add_argument(
        "--from",
        dest="source",
        type=Path,
        metavar="DIR",
        help="use the C in DIR (written by ctrlgen generate) instead of rendering it",
    )
    sil.add_argument("--plot", type=Path, metavar="DIR", help="write PNG plots (float vs fixed point) into DIR")
    run = cmd("run", "the main job: design, plan, generate, compile and SIL for every controller at 32 and 16 bits")
    run.add_argument("--out", type=Path, default=Path("generated"), help="generated C folder (default: generated)")
    run.add_argument("--report", type=Path, default=Path("report"), help="summary and plots (default: report)")
    return ap


def _positive_float(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (x > 0 and x < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text!r}")
    return x


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:  # usage errors: argparse has printed one line, status 2
        return int(exc.code or 0)
    try:
        with warnings.catch_warnings():
            # numerical warnings of the libraries; the designs and plans check their results
            warnings.simplefilter("ignore")
            return _run(args)
    except (ConfigError, DesignError, PlanError) as exc:
        print(f"ctrlgen: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # an unwritable --out or --plot folder, say
        print(f"ctrlgen: error: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # sil.build.BuildError: the compiler's own message follows
        print(f"ctrlgen: error: {exc}", file=sys.stderr)
        return 1


def _run(args: argparse.Namespace) -> int:
    if args.command == "thesis":
        from .thesis import format_table, reproduction_table

        rows = reproduction_table()
        sys.stdout.write(dumps([r.to_json() for r in rows]) if args.json else format_table(rows))
        return 0 if all(r.match for r in rows) else 1

    from .design import design_all, design_to_json

    design = design_all(load_config(args.config))
    if args.command == "design":
        sys.stdout.write(dumps(design_to_json(design)) if args.json else _design_text(design))
        return 0
    if args.command == "simulate":
        from sil.plots import plot_all
        from sil.simulate import simulate_all

        runs = simulate_all(design)
        if args.plot:
            plot_all({k: tr for k, (tr, _) in runs.items()}, args.plot)
        metrics = {k: m for k, (_, m) in runs.items()}
        sys.stdout.write(dumps(metrics) if args.json else _metrics_text(metrics))
        return 0
    if args.command == "plan":
        return _plan(design, args)
    if args.command == "generate":
        return _generate(design, args)
    if args.command == "sil":
        return _sil(design, args)
    if args.command == "run":
        from sil.report import main_job

        rows, text = main_job(design.config, args.out, args.report)
        sys.stdout.write(dumps(rows) if args.json else text)
        return 0 if all(r["within_bounds"] for r in rows) else 1
    raise AssertionError(args.command)


def _generate(design, args: argparse.Namespace) -> int:
    from .generate import generate_files, stale_files, write_tree

    files, _ = generate_files(design.config, design)
    if args.check:
        problems = stale_files(files, args.out)
        for p in problems:
            print(f"ctrlgen generate --check: {p}", file=sys.stderr)
        if args.json:
            sys.stdout.write(dumps({"stale": problems}))
        return 1 if problems else 0
    write_tree(files, args.out)
    if args.json:
        sys.stdout.write(dumps({"written": sorted(files)}))
    else:
        print(f"wrote {len(files)} files into {args.out}")
    return 0


def _scenario(text: str, h: float, signals):
    from sil.scenario import THESIS, random_scenario

    if text == "thesis":
        return THESIS
    if text.startswith("random:") and text[7:].isdigit():
        return random_scenario(int(text[7:]), 60.0, h, signals.r_max, signals.d_max, signals.n_max)
    raise ConfigError(f"--scenario must be 'thesis' or 'random:SEED', got {text!r}")


def _sil(design, args: argparse.Namespace) -> int:
    import hashlib

    from sil.build import build
    from sil.plots import plot_run
    from sil.sil import sil_check

    from .generate import WORD_DIRS, plan_digest, read_manifest
    from .plan import make_plan

    names = [args.controller] if args.controller else list(CONTROLLERS)
    word = args.word or design.config.fixed.word
    results, lines = {}, []
    manifest = None
    if args.source is not None:
        manifest = read_manifest(args.source)
        for rel, digest in manifest["files"].items():
            f = args.source / rel
            if not f.is_file() or hashlib.sha256(f.read_bytes()).hexdigest() != digest:
                raise ConfigError(f"--from {args.source}: {rel} differs from its manifest (edited or missing)")
    for name in names:
        plan = make_plan(design, name, word=word)
        src = None
        if manifest is not None:
            entry = manifest["controllers"].get(f"{name}{word}")
            if not isinstance(entry, dict) or entry.get("plan_sha256") != plan_digest(plan):
                raise ConfigError(
                    f"--from {args.source}: {name}{word} was generated from another config (plan digest differs); pass the same --config"
                )
            src = args.source / WORD_DIRS[word]
        scenario = _scenario(args.scenario, plan.program.h, design.config.signals)
        res = sil_check(design, build(design, plan, source_dir=src), scenario)
        traces = res.pop("_traces")
        if args.plot:
            args.plot.mkdir(parents=True, exist_ok=True)
            plot_run(
                {"float": traces["float"], f"fixed {word}-bit": traces["fixed"]},
                args.plot / f"sil_{name}{word}.png",
                f"{name}{word}: float vs generated C ({scenario.name})",
            )
        results[name] = res
        lines.append(
            f"{name}{word} {scenario.name}: {res['steps']} steps, bit-true diff {res['max_abs_diff_bittrue']}, "
            f"|du| {res['max_abs_err_u']:.3g} <= {res['error_bound_u']:.3g}, |dy2| {res['max_abs_err_y2']:.3g} <= {res['error_bound_y2']:.3g}, "
            f"saturations {res['saturations']}: {'ok' if res['within_bounds'] else 'FAILED'}"
            + ("" if res["declared_signals"] else " (the scenario exceeds the declared [signals]: the bounds are not promised)")
            + (f"; {res['inputs_clipped']} inputs clipped to the word" if res["inputs_clipped"] else "")
        )
    sys.stdout.write(dumps(results) if args.json else "\n".join(lines) + "\n")
    return 0 if all(r["within_bounds"] for r in results.values()) else 1


def _plan(design, args: argparse.Namespace) -> int:
    from sil.simulate import plan_evidence

    from .plan import make_plan, plan_to_json
    from .plan_report import format_evidence, format_plan

    names = [args.controller] if args.controller else list(CONTROLLERS)
    if args.max_error_u is not None:
        return _max_error(design, names, args)
    results, text = {}, []
    for name in names:
        plan = make_plan(design, name, word=args.word, realization=args.realization)
        evidence = plan_evidence(design, plan)
        peaks = evidence[0]["peaks"]
        results[name] = plan_to_json(plan, peaks) | {"evidence": [{k: v for k, v in e.items() if k != "peaks"} for e in evidence]}
        text.append(format_plan(plan, peaks) + format_evidence(plan, evidence))
    sys.stdout.write(dumps(results) if args.json else "\n".join(text))
    return 0


def _max_error(design, names: list[str], args: argparse.Namespace) -> int:
    from .plan import make_plan

    from .fixedpoint import WORDS

    X = args.max_error_u
    words = [args.word] if args.word else list(WORDS)
    rows, ok_all = {}, True
    for name in names:
        per_word = {}
        for word in words:
            try:
                plan = make_plan(design, name, word=word, realization=args.realization)
                total = plan.error_bound["u"] + plan.coefficient_error_bound["u"]
                per_word[word] = {
                    "error_bound_u": plan.error_bound["u"],
                    "coefficient_error_bound_u": plan.coefficient_error_bound["u"],
                    "total": total,
                    "realization": plan.realization,
                    "meets": total <= X,
                }
            except PlanError as exc:
                per_word[word] = {"error": str(exc), "meets": False}
        meeting = [w for w in words if per_word[w]["meets"]]
        rows[name] = {"max_error_u": X, "words": per_word, "smallest_word": meeting[0] if meeting else None}
        ok_all &= bool(meeting)
    if args.json:
        sys.stdout.write(dumps(rows))
    else:
        for name, r in rows.items():
            parts = []
            for w, info in r["words"].items():
                if len(r["words"]) > 2 and w not in (16, 32, r["smallest_word"]):
                    continue
                parts.append(f"{w}-bit: " + (f"|error on u| <= {info['total']:.3g}" if "total" in info else info["error"]))
            sw = r["smallest_word"]
            verdict = (
                f"{sw}-bit words meet it" + ("" if sw in (16, 32) else " (an analysis result: the C is int16/int32)")
                if sw
                else "no word length meets it"
            )
            sys.stdout.write(f"{name}: max error on u {X:g}: {verdict} ({'; '.join(parts)})\n")
    return 0 if ok_all else 1


def _fmt_poles(poles) -> str:
    return ", ".join(f"{p.real:.4f}{p.imag:+.4f}i" if abs(p.imag) > 1e-12 else f"{p.real:.4f}" for p in poles if p.imag >= -1e-12)


def _design_text(d) -> str:
    p = d.plant
    lines = [
        f"plant: Kp = {p.Kp:.5g}, a = {p.a:.6g}, omega_p = {p.omega_p:.6g}, zeta_p = {p.zeta_p:.5g}, b = {p.b:.5g}; h = {d.h:g} s",
        f"PI:  Kc = {d.pi.Kc:.4f}, Ti = {d.pi.Ti:.4f}, alpha = {d.pi.alpha:.4f}, beta = {d.pi.beta:g}, Smax = {d.pi.Smax:.3f}",
        f"     closed-loop poles: {_fmt_poles(d.pi.closed_loop_poles)}",
        f"PID: Kc = {d.pid.Kc:g}, Td = {d.pid.Td:.4f}, Ti = {d.pid.Ti:.4f}, N = {d.pid.N:g}, Kc_max = {d.pid.Kc_max:.4f}, Smax = {d.pid.Smax:.3f}",
        f"     closed-loop poles: {_fmt_poles(d.pid.closed_loop_poles)}",
        f"ZOH state feedback: L = {d.zoh_lqg.L.round(4).tolist()[0]}",
        f"     controller poles: {_fmt_poles(d.zoh_lqg.controller_poles)}",
        f"     observer poles:   {_fmt_poles(d.zoh_lqg.observer_poles)}",
        f"PFOH state feedback ({d.pfoh_lqg.estimator_model} estimator model): L = {d.pfoh_lqg.L.round(4).tolist()[0]}, l_u = {d.pfoh_lqg.l_u:.4f}, s = {d.pfoh_lqg.s:.4f}",
        f"     controller poles: {_fmt_poles(d.pfoh_lqg.controller_poles)}",
        f"     observer poles:   {_fmt_poles(d.pfoh_lqg.observer_poles)}",
        f"     estimator error:  {_fmt_poles(d.pfoh_lqg.estimator_error_poles)}",
    ]
    return "\n".join(lines) + "\n"


def _metrics_text(metrics: dict[str, dict[str, float]]) -> str:
    cols = ["overshoot", "settling_time", "peak_u", "load_peak", "load_recovery", "noise_u"]
    heads = ["overshoot %", "settle 2% s", "peak |u|", "load peak", "recovery s", "noise u"]
    w = max(len(k) for k in metrics)
    lines = [" " * w + "  " + "  ".join(f"{h:>11}" for h in heads)]
    for name, m in metrics.items():
        lines.append(f"{name:<{w}}  " + "  ".join(f"{m.get(c, float('nan')):>11.4g}" for c in cols))
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
