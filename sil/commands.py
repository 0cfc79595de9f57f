"""The commands that run a closed loop: ``simulate``, ``plan`` (its evidence runs the loop),
``sil``, ``run``, ``report``, ``campaign``, ``robust``.

``ctrlgen.cli`` finds :func:`add_commands` through the ``ctrlgen.commands`` entry point, so the
generator never imports this stage.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

from ctrlgen.cli_options import controller_names, load_design, plan_word, positive_float, positive_int, progress, thesis_only
from ctrlgen.config import config_from_dict, load_config
from ctrlgen.errors import ConfigError, PlanError
from ctrlgen.jsonio import dumps
from ctrlgen.realization.program import REALIZATIONS


def max_error_y(text: str) -> float:
    """``--max-error-y X``: checked by the rule of the config key it overrides."""
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    try:
        return config_from_dict({"fixed": {"max_error_y": x}}).fixed.max_error_y
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("config: ")) from None


_CONTROLLER_HELP = "one controller (default: all of the config: the four thesis ones, or its [[controller]] tables)"


def _plan_command(cmd) -> None:
    plan = cmd("plan", "fixed-point plan: formats, integer coefficients, proven ranges and error bounds")
    plan.add_argument("--controller", metavar="NAME", help=_CONTROLLER_HELP)
    plan.add_argument(
        "--word",
        type=plan_word,
        metavar="N",
        help="word length 12..32 (default: the config's fixed.word; C is generated for 16 and 32)",
    )
    plan.add_argument(
        "--realization",
        choices=REALIZATIONS,
        help="force a realization (default: the cheapest offset-free one whose bound on y2 meets fixed.max_error_y, else the most accurate)",
    )
    plan.add_argument(
        "--max-error-y",
        type=max_error_y,
        metavar="X",
        help="the accuracy asked of the tracked output, for the choice of realization (default: the config's fixed.max_error_y)",
    )
    plan.add_argument(
        "--max-error-u",
        type=positive_float,
        metavar="X",
        help="report which word length keeps the error on u (rounding plus coefficients) below X",
    )


def _sil_command(cmd) -> None:
    sil = cmd("sil", "software in the loop: compile the C, run it against the exact sampled plant")
    sil.add_argument("--controller", metavar="NAME", help=_CONTROLLER_HELP)
    sil.add_argument("--word", type=int, choices=(16, 32), help="word length (default: the config's fixed.word)")
    sil.add_argument(
        "--scenario",
        default=None,
        help="thesis, random:SEED, large_load, saturating_step, white_noise, or a .toml/.csv file (default: thesis on"
        " the two-mass plant, else the thesis's shape on the loop's own settling time)",
    )
    sil.add_argument(
        "--from",
        dest="source",
        type=Path,
        metavar="DIR",
        help="use the C in DIR (written by ctrlgen generate) instead of rendering it",
    )
    sil.add_argument("--plot", type=Path, metavar="DIR", help="write PNG plots (float vs fixed point) into DIR")


def _campaign_and_robust_commands(cmd) -> None:
    camp = cmd(
        "campaign", "run a campaign: controllers x words x scenarios x plant variants, with pass/fail criteria", config=False
    )
    camp.add_argument("file", type=Path, help="campaign TOML")
    camp.add_argument("--out", type=Path, help="results folder (default: campaign-<file stem>)")
    camp.add_argument("--jobs", type=positive_int, default=os.cpu_count() or 1, help="parallel processes (default: all cores)")
    camp.add_argument("--replay", metavar="ID", help="re-run one run of the campaign (ids in results.jsonl and the summary)")
    camp.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the tasks on the Dask cluster whose scheduler is at ADDRESS (tcp://host:8786; needs ctrlgen[cluster])",
    )
    camp.add_argument("--plot", type=Path, metavar="DIR", help="with --replay: plot its trajectories beside the float run")
    camp.add_argument("--quiet", action="store_true", help="no progress bar")
    rob = cmd("robust", "margins of the sampled loops and stability regions in (k, m2), float and fixed point")
    rob.add_argument("--controller", metavar="NAME", help=_CONTROLLER_HELP)
    rob.add_argument("--grid", type=positive_int, default=41, help="grid points per axis of the (k, m2) region (default 41)")
    rob.add_argument("--plot", type=Path, metavar="DIR", help="write the rho = 1 contours into DIR")


def _run_and_report_commands(cmd) -> None:
    run = cmd("run", "the main job: design, plan, generate, compile and SIL for every controller at 32 and 16 bits")
    run.add_argument("--out", type=Path, help="also write the generated C into this folder (default: a temporary one)")
    run.add_argument("--report", type=Path, default=Path("report"), help="summary, plots and the review site (default: report)")
    rep = cmd("report", "the review report: a static HTML site (index, one page per controller, thesis table and figures, diff)")
    rep.add_argument("--out", type=Path, default=Path("report"), help="site folder (default: report)")
    rep.add_argument(
        "--generated", type=Path, default=Path("generated"), help="the generated tree the pages show (default: generated)"
    )
    rep.add_argument("--against", type=Path, metavar="DIR", help="diff the config's C against DIR (default: --generated)")
    rep.add_argument("--target-json", type=Path, metavar="FILE", help="the output of python -m ctrlgen.sil.target --cost --json")
    rep.add_argument("--eva-json", type=Path, metavar="FILE", help="the results of python -m ctrlgen.sil.checks.eva --json FILE")
    rep.add_argument(
        "--misra-json", type=Path, metavar="FILE", help="the results of python -m ctrlgen.sil.checks.misra --json FILE"
    )
    rep.add_argument("--wp-json", type=Path, metavar="FILE", help="the results of python -m ctrlgen.sil.checks.wp --json FILE")
    rep.add_argument("--campaign", type=Path, metavar="DIR", help="a campaign folder (ctrlgen campaign FILE --out DIR)")


def add_commands(cmd) -> dict:
    """Add this stage's commands (``cmd(name, help, config=True)`` makes a subparser), in the
    order of ``ctrlgen --help``; returns a handler ``(args, state) -> exit status`` per command."""
    sim = cmd("simulate", "float closed-loop simulation of the thesis scenario")
    sim.add_argument("--plot", type=Path, metavar="DIR", help="write PNG plots into DIR")
    _plan_command(cmd)
    _sil_command(cmd)
    _campaign_and_robust_commands(cmd)
    _run_and_report_commands(cmd)
    return {
        "campaign": lambda args, state: _campaign(args),
        "report": _report_command,
        "simulate": _designed(_simulate_command),
        "plan": _designed(_plan),
        "sil": _designed(_sil),
        "robust": _designed(_robust_command),
        "run": _designed(_run_command),
    }


def _designed(fn):
    """A handler that designs from --config first (the config is kept to name failing keys)."""
    return lambda args, state: fn(load_design(args, state), args)


def _report_command(args: argparse.Namespace, state: dict) -> int:
    state["cfg"] = load_config(args.config)
    thesis_only(state["cfg"], "report")
    return _report(state["cfg"], args)


def _simulate_command(design, args: argparse.Namespace) -> int:
    from ctrlgen.sil.plots import plot_all
    from ctrlgen.sil.simulate import simulate_all

    runs = simulate_all(design)
    if args.plot:
        plot_all({k: tr for k, (tr, _) in runs.items()}, args.plot)
    metrics = {k: m for k, (_, m) in runs.items()}
    sys.stdout.write(dumps(metrics) if args.json else _metrics_text(metrics))
    return 0


def _robust_command(design, args: argparse.Namespace) -> int:
    thesis_only(design.config, "robust")
    from ctrlgen.sil.robust import format_robustness, plot_regions, robustness

    r = robustness(design, controller_names(design, args), n=args.grid)
    if args.plot:
        args.plot.mkdir(parents=True, exist_ok=True)
        plot_regions(r, args.plot / "stability_regions.png")
    sys.stdout.write(dumps(r) if args.json else format_robustness(r))
    return 0


def _run_command(design, args: argparse.Namespace) -> int:
    thesis_only(design.config, "run")
    from ctrlgen.codegen.outdir import check_replaceable
    from ctrlgen.sil.main_job import main_job
    from ctrlgen.sil.review.site import build_report

    check_replaceable(args.report, "--report")  # a folder of the user's: refused before any work
    with tempfile.TemporaryDirectory(prefix="ctrlgen-run-") as tmp:  # generated/ only when asked (--out)
        rows, text, made = main_job(design.config, args.out or Path(tmp) / "generated", Path(tmp) / "report")
        sys.stdout.write(dumps(rows) if args.json else text)
        build_report(
            args.config,
            args.report,
            args.out or Path("generated"),
            cfg=design.config,
            made=made,
            extra=Path(tmp) / "report",
            flag="--report",
        )
    return 0 if all(r["within_bounds"] for r in rows) else 1


def _campaign(args: argparse.Namespace) -> int:
    from ctrlgen.sil.campaign.spec import load_campaign
    from ctrlgen.sil.campaign.store import run_campaign
    from ctrlgen.sil.campaign.summary import format_summary

    c = load_campaign(args.file)
    if args.replay:
        from ctrlgen.sil.campaign.replay import replay

        rec = replay(c, args.replay, args.plot)
        sys.stdout.write(dumps(rec))
        return 0
    out = args.out or Path(f"campaign-{args.file.stem}")
    try:
        s, timing = run_campaign(c, out, args.jobs, progress=not args.quiet, scheduler=args.scheduler)
    except KeyboardInterrupt:
        print(f"ctrlgen: interrupted; the finished runs are in {out}/results.jsonl, rerun to resume", file=sys.stderr)
        return 130
    if args.json:
        sys.stdout.write(dumps(s))
    else:
        sys.stdout.write(format_summary(s))
        if timing.steps:
            rate = timing.steps / timing.seconds / timing.jobs
            sys.stdout.write(
                f"{timing.steps} closed-loop steps in {timing.seconds:.1f} s on {timing.jobs} processes: {rate:.3g} steps/s per process\n"
            )
        sys.stdout.write(f"summary, results and plots in {out}\n")
    return 0


def _report(cfg, args: argparse.Namespace) -> int:
    """Write the review site; exit 1 if a check of the index fails."""
    from ctrlgen.sil.review.site import build_report

    meta = build_report(
        args.config,
        args.out,
        args.generated,
        args.against,
        args.target_json,
        args.eva_json,
        args.misra_json,
        args.campaign,
        cfg=cfg,
        wp_json=args.wp_json,
    )
    sys.stdout.write(
        dumps({k: meta[k] for k in ("commit", "diff_clean", "rows", "seconds")})
        if args.json
        else f"report: {args.out / 'index.html'} ({meta['seconds']:.1f} s)\n"
    )
    return 0 if all(r.get("within_bounds", False) for r in meta["rows"]) and meta["thesis_rows_match"] else 1


def _scenario(text: str | None, h: float, signals):
    from ctrlgen.sil.scenario_file import resolve_scenario

    return None if text is None else resolve_scenario(text, h, signals)


def _sil_manifest(design, args: argparse.Namespace):
    """``--from DIR``: its manifest, once every file's bytes and the config are checked (None
    without --from)."""
    from ctrlgen.codegen.generate import config_problem, manifest_problems, read_manifest

    if args.source is None:
        return None
    problems = manifest_problems(args.source)  # every file's bytes, once
    if problems:
        raise ConfigError(f"--from {args.source}: {problems[0]}")
    manifest = read_manifest(args.source)
    other = config_problem(manifest, design.config)
    if other:
        raise ConfigError(f"--from {args.source}: {other}; pass the --config it was generated from")
    return manifest


def _sil_source(args: argparse.Namespace, manifest, plan, word: int) -> Path | None:
    """The folder of ``--from`` that holds ``plan``'s C (None: render it)."""
    from ctrlgen.codegen.generate import WORD_DIRS, plan_problems

    if manifest is None:
        return None
    problems = plan_problems(manifest, [plan])
    if problems and problems[0].startswith("holds no"):
        raise ConfigError(
            f"--from {args.source}: {problems[0]} (generated with --controller/--word); pass --controller and --word"
        )
    if problems:
        raise ConfigError(f"--from {args.source}: {problems[0]}; pass the --config it was generated from")
    return args.source / WORD_DIRS[word]


def _sil_line(name: str, word: int, scenario, res: dict, tracked: str) -> str:
    return (
        f"{name}{word} {scenario.name}: {res['steps']} steps, bit-true diff {res['max_abs_diff_bittrue']}, "
        f"|du| {res['max_abs_err_u']:.3g} <= {res['error_bound_u']:.3g}, |d{tracked}| {res[f'max_abs_err_{tracked}']:.3g} <= {res[f'error_bound_{tracked}']:.3g}, "
        f"saturations {res['saturations']}: {'ok' if res['within_bounds'] else 'FAILED'}"
        + ("" if res["declared_signals"] else " (the scenario exceeds the declared [signals]: the bounds are not promised)")
        + (f"; {res['inputs_clipped']} inputs clipped to the word" if res["inputs_clipped"] else "")
    )


def _sil_one(design, args: argparse.Namespace, plan, name: str, word: int, src: Path | None, scenario) -> tuple[dict, str | None]:
    """One controller's SIL check (with the scenario's [effects], if any): its result and its
    line of the text output (None when the C failed: the other controllers still run)."""
    from ctrlgen.sil.build import build
    from ctrlgen.sil.child import SILError
    from ctrlgen.sil.compiled import sil_check

    try:
        if scenario.effects is not None and not scenario.effects.nominal:
            if not design.plant.thesis:
                raise ConfigError(
                    f"--scenario {args.scenario}: [effects] model the two-mass plant (bumpers, encoder, mismatch of k, m1, m2)"
                )
            from ctrlgen.sil.effects_sil import effects_check, effects_line

            res, traces = effects_check(design, build(plan, source_dir=src), scenario)
            _sil_plot(args, traces, name, word, scenario)
            return res, effects_line(res)
        res = sil_check(build(plan, source_dir=src), scenario)
    except SILError as exc:  # the C crashed, hung, exited or printed
        print(f"ctrlgen: error: {exc}", file=sys.stderr)
        return {"controller": name, "word": word, "scenario": scenario.name, "error": str(exc), "within_bounds": False}, None
    _sil_plot(args, res.traces, name, word, scenario)
    res = res.to_json()
    return res, _sil_line(name, word, scenario, res, plan.tracked)


def _sil(design, args: argparse.Namespace) -> int:
    from ctrlgen.fixed.plans import cached_plan
    from ctrlgen.pipeline import realize_controller
    from ctrlgen.sil.scenario import scenario_for

    names = controller_names(design, args)
    word = args.word or design.config.fixed.word
    # one scenario per controller period (a file is read once); built here first so that a bad
    # --scenario is refused before any work
    scenarios = {design.h: _scenario(args.scenario, design.h, design.config.signals)}
    results, lines = {}, []
    manifest = _sil_manifest(design, args)
    for name in names:
        plan = cached_plan(realize_controller(design, name), word)
        src = _sil_source(args, manifest, plan, word)
        h = plan.program.h
        if h not in scenarios:
            scenarios[h] = _scenario(args.scenario, h, design.config.signals)
        scenario = scenarios[h] or scenario_for(plan)
        progress(
            f"sil: {name}{word} ({len(results) + 1}/{len(names)}): compile, run {int(round(scenario.t_end / plan.program.h)) + 1} steps, check"
        )
        results[name], line = _sil_one(design, args, plan, name, word, src, scenario)
        if line is not None:
            lines.append(line)
    sys.stdout.write(dumps(results) if args.json else "".join(f"{x}\n" for x in lines))
    return 0 if all(r["within_bounds"] for r in results.values()) else 1


def _sil_plot(args: argparse.Namespace, traces: dict, name: str, word: int, scenario) -> None:
    if args.plot:
        from ctrlgen.sil.plots import plot_run

        args.plot.mkdir(parents=True, exist_ok=True)
        plot_run(
            {"float": traces["float"], f"fixed {word}-bit": traces["fixed"]},
            args.plot / f"sil_{name}{word}.png",
            f"{name}{word}: float vs generated C ({scenario.name})",
        )


def _plan(design, args: argparse.Namespace) -> int:
    from ctrlgen.fixed.plan_json import plan_to_json
    from ctrlgen.fixed.plan_report import format_evidence, format_plan
    from ctrlgen.pipeline import make_plans
    from ctrlgen.sil.evidence import evidence
    from ctrlgen.sil.steady import format_steady

    names = controller_names(design, args)
    if args.max_error_u is not None:
        return _max_error(design, names, args)
    progress(f"plan {', '.join(names)}: candidate realizations, formats and bounds, then the evidence runs")
    made = make_plans(
        design, [(n, args.word) for n in names], progress, realization=args.realization, max_error_y=args.max_error_y
    )
    plans = {(n, made[(n, args.word)].word): made[(n, args.word)] for n in names}
    found = evidence(design, plans, ("plan",))
    results, text = {}, []
    for (name, _), plan in plans.items():
        runs, steady = found[(name, plan.word)]["plan"]
        peaks = runs[0]["peaks"]
        results[name] = plan_to_json(plan, peaks) | {
            "evidence": [{k: v for k, v in e.items() if k != "peaks"} for e in runs],
            "steady_state": steady,
        }
        text.append(format_plan(plan, peaks) + format_evidence(plan, runs) + (format_steady(plan, steady) if steady else ""))
    sys.stdout.write(dumps(results) if args.json else "\n".join(text))
    return 0


def _max_error(design, names: list[str], args: argparse.Namespace) -> int:
    """The smallest word length whose bound on u meets --max-error-u: the words 12..32 tried
    in order, each with a progress line, stopping at the first that meets it."""
    rows = {name: _smallest_word(design, name, args.max_error_u, args.realization) for name in names}
    if args.json:
        sys.stdout.write(dumps(rows))
    else:
        sys.stdout.write("".join(_max_error_line(name, r) for name, r in rows.items()))
    return 0 if all(r["smallest_word"] for r in rows.values()) else 1


def _smallest_word(design, name: str, X: float, realization: str | None) -> dict:
    from ctrlgen.fixed.arith import WORDS
    from ctrlgen.fixed.plans import cached_plan
    from ctrlgen.pipeline import realize_controller

    per_word: dict = {}
    for word in WORDS:
        progress(f"plan {name} --max-error-u {X:g}: {word}-bit words ({word - WORDS.start + 1}/{len(WORDS)} at most)")
        try:
            plan = cached_plan(realize_controller(design, name), word, realization=realization)
        except PlanError as exc:
            per_word[word] = {"error": str(exc), "meets": False}
            continue
        total = plan.error_bound["u"] + plan.coefficient_error_bound["u"]
        per_word[word] = {
            "error_bound_u": plan.error_bound["u"],
            "coefficient_error_bound_u": plan.coefficient_error_bound["u"],
            "total": total,
            "realization": plan.realization,
            "meets": total <= X,
        }
        if total <= X:
            return {"max_error_u": X, "words": per_word, "smallest_word": word}
    return {"max_error_u": X, "words": per_word, "smallest_word": None}


def _max_error_line(name: str, r: dict) -> str:
    parts = []
    sw = r["smallest_word"]
    for w, info in r["words"].items():
        if len(r["words"]) > 2 and w not in (16, 32, sw, sw and sw - 1):
            continue
        parts.append(f"{w}-bit: " + (f"|error on u| <= {info['total']:.3g}" if "total" in info else info["error"]))
    if sw:
        verdict = f"{sw}-bit words meet it" + ("" if sw in (16, 32) else " (an analysis result: the C is int16/int32)")
    else:
        verdict = "no word length meets it"
    return f"{name}: max error on u {r['max_error_u']:g}: {verdict} ({'; '.join(parts)})\n"


def _metrics_text(metrics: dict[str, dict[str, float]]) -> str:
    cols = ["overshoot", "settling_time", "peak_u", "load_peak", "load_recovery", "noise_u"]
    heads = ["overshoot %", "settle 2% s", "peak |u|", "load peak", "recovery s", "noise u"]
    w = max(len(k) for k in metrics)
    lines = [" " * w + "  " + "  ".join(f"{h:>11}" for h in heads)]
    for name, m in metrics.items():
        lines.append(f"{name:<{w}}  " + "  ".join(f"{m.get(c, float('nan')):>11.4g}" for c in cols))
    return "\n".join(lines) + "\n"
