"""Command line: ``ctrlgen design | thesis | simulate | plan | generate | sil``.

Bad input (config, options) prints one line ``ctrlgen: error: ...`` naming the field and exits
with status 2; nothing is written.
"""

from __future__ import annotations

import argparse
import codecs
import io
import os
import signal
import sys
import tempfile
import threading
import warnings
from collections.abc import Sequence
from pathlib import Path

from ctrlgen.config import blame, load_config
from ctrlgen.errors import NUMERIC_FAILURES, ConfigError, DesignError, PlanError, describe
from ctrlgen.jsonio import dumps
from ctrlgen.realization.program import REALIZATIONS


def _plan_word(text: str) -> int:
    from ctrlgen.fixed.arith import WORDS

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
    from ctrlgen.codegen.render import ctrlgen_version

    ap = _Parser(prog="ctrlgen", description="Thesis controllers for the ECP 210 and fixed-point C for them.")
    ap.add_argument("--version", action="version", version=f"ctrlgen {ctrlgen_version()}")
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
    plan.add_argument("--controller", metavar="NAME", help="one controller (default: all of the config: the four thesis ones, or its [[controller]] tables)")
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
    gen.add_argument("--controller", metavar="NAME", help="only this controller (default: all of the config)")
    gen.add_argument("--word", type=int, choices=(16, 32), help="only this word length (default: 16 and 32)")
    gen.add_argument("--check", action="store_true", help="exit 1 if the folder differs from what would be generated")
    sil = cmd("sil", "software in the loop: compile the C, run it against the exact sampled plant")
    sil.add_argument("--controller", metavar="NAME", help="one controller (default: all of the config: the four thesis ones, or its [[controller]] tables)")
    sil.add_argument("--word", type=int, choices=(16, 32), help="word length (default: the config's fixed.word)")
    sil.add_argument(
        "--scenario",
        default="thesis",
        help="thesis (default), random:SEED, large_load, saturating_step, white_noise, or a .toml/.csv file",
    )
    sil.add_argument(
        "--from",
        dest="source",
        type=Path,
        metavar="DIR",
        help="use the C in DIR (written by ctrlgen generate) instead of rendering it",
    )
    sil.add_argument("--plot", type=Path, metavar="DIR", help="write PNG plots (float vs fixed point) into DIR")
    camp = cmd("campaign", "run a campaign: controllers x words x scenarios x plant variants, with pass/fail criteria", config=False)
    camp.add_argument("file", type=Path, help="campaign TOML")
    camp.add_argument("--out", type=Path, help="results folder (default: campaign-<file stem>)")
    camp.add_argument("--jobs", type=_positive_int, default=os.cpu_count() or 1, help="parallel processes (default: all cores)")
    camp.add_argument("--replay", metavar="ID", help="re-run one run of the campaign (ids in results.jsonl and the summary)")
    camp.add_argument("--plot", type=Path, metavar="DIR", help="with --replay: plot its trajectories beside the float run")
    camp.add_argument("--quiet", action="store_true", help="no progress bar")
    rob = cmd("robust", "margins of the sampled loops and stability regions in (k, m2), float and fixed point")
    rob.add_argument("--controller", metavar="NAME", help="one controller (default: all of the config: the four thesis ones, or its [[controller]] tables)")
    rob.add_argument("--grid", type=_positive_int, default=41, help="grid points per axis of the (k, m2) region (default 41)")
    rob.add_argument("--plot", type=Path, metavar="DIR", help="write the rho = 1 contours into DIR")
    run = cmd("run", "the main job: design, plan, generate, compile and SIL for every controller at 32 and 16 bits")
    run.add_argument("--out", type=Path, help="also write the generated C into this folder (default: a temporary one)")
    run.add_argument("--report", type=Path, default=Path("report"), help="summary, plots and the review site (default: report)")
    rep = cmd("report", "the review report: a static HTML site (index, one page per controller, thesis table and figures, diff)")
    rep.add_argument("--out", type=Path, default=Path("report"), help="site folder (default: report)")
    rep.add_argument("--generated", type=Path, default=Path("generated"), help="the generated tree the pages show (default: generated)")
    rep.add_argument("--against", type=Path, metavar="DIR", help="diff the config's C against DIR (default: --generated)")
    rep.add_argument("--target-json", type=Path, metavar="FILE", help="the output of python -m ctrlgen.sil.target --cost --json")
    return ap


def _positive_int(text: str) -> int:
    if not text.isdigit() or int(text) < 1 or int(text) > 256:
        raise argparse.ArgumentTypeError(f"must be an integer in [1, 256], got {text!r}")
    return int(text)


def _positive_float(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (x > 0 and x < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text!r}")
    return x


# Characters of the output that a non-UTF-8 stdout (LC_ALL=C, PYTHONIOENCODING=ascii) cannot
# encode, and their ASCII spelling.
ASCII = {"\u00b1": "+/-", "\u00b2": "^2", "\u00b5": "u", "\u00d7": "x", "\u2264": "<=", "\u2265": ">=", "\u2212": "-"}


def _ascii_fallback(exc: UnicodeError) -> tuple[str, int]:
    bad = exc.object[exc.start : exc.end]  # type: ignore[attr-defined]
    return "".join(ASCII.get(c, "?") for c in bad), exc.end  # type: ignore[attr-defined]


codecs.register_error("ctrlgen-ascii", _ascii_fallback)


def _streams() -> str | None:
    """Make stdout and stderr safe to write: any encoding (ASCII spelling for what it lacks).
    Returns why stdout cannot be used, if it cannot."""
    for stream in (sys.stdout, sys.stderr):
        if isinstance(stream, io.TextIOWrapper):
            stream.reconfigure(errors="ctrlgen-ascii")
    if sys.stdout is None or getattr(sys.stdout, "closed", False):
        return "stdout is closed (redirect it to /dev/null to discard the output)"
    return None


def main(argv: Sequence[str] | None = None) -> int:
    closed = _streams()
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv:  # a bare call: the usage, as for a usage error
        if sys.stderr is not None:
            sys.stderr.write(_parser().format_help())
        return 2
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:  # usage errors: argparse has printed one line, status 2
        return int(exc.code or 0)
    if closed:
        return _fail(closed, 2)
    if getattr(args, "max_error_u", None) is not None and args.word is not None:
        return _fail("plan: --word cannot be combined with --max-error-u, which tries every word length", 2)
    state: dict = {}  # the loaded config, to name the keys behind a failure
    real_stdout, sys.stdout = sys.stdout, _NamedStdout(sys.stdout)
    old_term = _on_sigterm(_terminated)
    try:
        with warnings.catch_warnings():
            # numerical warnings of the libraries; the designs and plans check their results
            warnings.simplefilter("ignore")
            status = _run(args, state)
        sys.stdout.flush()  # a full disk or a closed pipe shows here, not at exit
        return status
    except BrokenPipeError:  # the reader went away (| head): nothing more to say
        _discard_stdout(real_stdout)
        return 1
    except ConfigError as exc:
        return _fail(str(exc), 2)
    except (DesignError, PlanError) as exc:
        return _fail(blame(state.get("cfg"), str(exc)), 2)
    except OSError as exc:  # an unwritable --out or --plot folder, a full disk, say
        if exc.filename == STDOUT:
            _discard_stdout(real_stdout)
        return _fail(f"{exc.filename or ''}: {exc.strerror or exc}", 2)
    except (*NUMERIC_FAILURES, MemoryError) as exc:  # outside the design and plan stages
        return _fail(blame(state.get("cfg"), f"{args.command}: numeric failure ({describe(exc)})"), 2)
    except RuntimeError as exc:  # ctrlgen.sil.build.BuildError: the compiler's own message follows
        return _fail(str(exc), 1)
    except KeyboardInterrupt:
        return _fail("interrupted", 130)
    except _Terminated:
        return _fail("terminated", 143)
    finally:
        sys.stdout = real_stdout
        _on_sigterm(old_term)


class _Terminated(BaseException):
    """SIGTERM: unwinds like Ctrl-C, so that children, build folders and temporary trees are
    cleaned up on the way out."""


def _terminated(signum, frame):
    raise _Terminated


def _on_sigterm(handler):
    """Install ``handler`` for SIGTERM (main thread only); returns the previous one."""
    if handler is None or threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGTERM, handler)


def _fail(message: str, status: int) -> int:
    if sys.stderr is not None:
        print(f"ctrlgen: error: {message}", file=sys.stderr)
    return status


STDOUT = "<stdout>"


class _NamedStdout:
    """stdout whose write errors (a full disk, a closed pipe) name it, like a file's would."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror, STDOUT) from None

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror, STDOUT) from None

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


def _discard_stdout(stream) -> None:
    """Point stdout at /dev/null, so that the interpreter's final flush stays silent."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, stream.fileno())
        os.close(devnull)
    except (OSError, AttributeError, ValueError, io.UnsupportedOperation):
        pass


THESIS_ONLY = {"robust": "the (k, m2) stability region", "run": "the main job's summary and review site", "report": "the review site"}


def _thesis_only(cfg, command: str) -> None:
    if cfg.plant.model != "two_mass" or cfg.controllers:
        raise ConfigError(
            f"{command}: {THESIS_ONLY[command]} is made for the four thesis controllers on the two-mass plant; "
            "this config has its own [plant] model or [[controller]] tables (use design, plan, generate, sil, simulate)"
        )


def _run(args: argparse.Namespace, state: dict) -> int:
    if args.command == "thesis":
        from ctrlgen.design.thesis import format_table, reproduction_table

        rows = reproduction_table()
        sys.stdout.write(dumps([r.to_json() for r in rows]) if args.json else format_table(rows))
        return 0 if all(r.match for r in rows) else 1

    if args.command == "campaign":
        return _campaign(args)
    if args.command == "report":
        _thesis_only(load_config(args.config), "report")
        return _report(args)

    from ctrlgen.design.designs import design_all, design_to_json

    state["cfg"] = load_config(args.config)
    design = design_all(state["cfg"])
    if args.command == "design":
        sys.stdout.write(dumps(design_to_json(design)) if args.json else _design_text(design))
        return 0
    if args.command in THESIS_ONLY:
        _thesis_only(state["cfg"], args.command)
    if args.command == "simulate":
        from ctrlgen.sil.plots import plot_all
        from ctrlgen.sil.simulate import simulate_all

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
    if args.command == "robust":
        from ctrlgen.sil.robust import format_robustness, plot_regions, robustness

        r = robustness(design, _names(design, args), n=args.grid)
        if args.plot:
            args.plot.mkdir(parents=True, exist_ok=True)
            plot_regions(r, args.plot / "stability_regions.png")
        sys.stdout.write(dumps(r) if args.json else format_robustness(r))
        return 0
    if args.command == "run":
        from ctrlgen.sil.report import main_job
        from ctrlgen.sil.review.site import build_report

        with tempfile.TemporaryDirectory(prefix="ctrlgen-run-") as tmp:  # generated/ only when asked (--out)
            rows, text = main_job(design.config, args.out or Path(tmp) / "generated", args.report)
        sys.stdout.write(dumps(rows) if args.json else text)
        build_report(args.config, args.report, args.out or Path("generated"))
        return 0 if all(r["within_bounds"] for r in rows) else 1
    raise AssertionError(args.command)


def _campaign(args: argparse.Namespace) -> int:
    from ctrlgen.sil.campaign import run_campaign
    from ctrlgen.sil.campaign_spec import load_campaign
    from ctrlgen.sil.campaign_summary import format_summary

    c = load_campaign(args.file)
    if args.replay:
        from ctrlgen.sil.campaign_replay import replay

        rec = replay(c, args.replay, args.plot)
        sys.stdout.write(dumps(rec))
        return 0
    out = args.out or Path(f"campaign-{args.file.stem}")
    try:
        s = run_campaign(c, out, args.jobs, progress=not args.quiet)
    except KeyboardInterrupt:
        print(f"ctrlgen: interrupted; the finished runs are in {out}/results.jsonl, rerun to resume", file=sys.stderr)
        return 130
    timing = s.pop("_timing")
    if args.json:
        sys.stdout.write(dumps(s))
    else:
        sys.stdout.write(format_summary(s))
        if timing["steps"]:
            rate = timing["steps"] / timing["seconds"] / timing["jobs"]
            sys.stdout.write(f"{timing['steps']} closed-loop steps in {timing['seconds']:.1f} s on {timing['jobs']} processes: {rate:.3g} steps/s per process\n")
        sys.stdout.write(f"summary, results and plots in {out}\n")
    return 0


def _generate(design, args: argparse.Namespace) -> int:
    from ctrlgen.codegen.generate import generate_files, stale_files, write_tree
    from ctrlgen.codegen.render import prefix_for

    files, plans = generate_files(
        design.config,
        design,
        progress=_progress,
        controllers=_names(design, args) if args.controller else None,
        words=[args.word] if args.word else None,
    )
    if args.check:
        problems = stale_files(files, args.out)
        for p in problems:
            print(f"ctrlgen generate --check: {p}", file=sys.stderr)
        if problems:
            from ctrlgen.sil.review.diff import diff_trees, format_diff

            print(format_diff(diff_trees(files, args.out, design, {prefix_for(n, w, design.config): p for (n, w), p in plans.items()})), end="", file=sys.stderr)
        if args.json:
            sys.stdout.write(dumps({"stale": problems}))
        return 1 if problems else 0
    write_tree(files, args.out)
    if args.json:
        sys.stdout.write(dumps({"written": sorted(files)}))
    else:
        print(f"wrote {len(files)} files into {args.out}")
    return 0


def _report(args: argparse.Namespace) -> int:
    """Write the review site; exit 1 if a check of the index fails."""
    from ctrlgen.sil.review.site import build_report

    meta = build_report(args.config, args.out, args.generated, args.against, args.target_json)
    sys.stdout.write(dumps({k: meta[k] for k in ("commit", "diff_clean", "rows", "seconds")}) if args.json else f"report: {args.out / 'index.html'} ({meta['seconds']:.1f} s)\n")
    return 0 if all(r.get("within_bounds", False) for r in meta["rows"]) and meta["thesis_rows_match"] else 1


def _scenario(text: str, h: float, signals):
    from ctrlgen.sil.scenario_file import resolve_scenario

    return resolve_scenario(text, h, signals)


def _names(design, args: argparse.Namespace) -> list[str]:
    """The controllers a command works on: --controller, or every one of the design."""
    if not args.controller:
        return list(design.names)
    if args.controller not in design.controllers:
        raise ConfigError(f"--controller {args.controller}: not a controller of this config (known: {', '.join(design.names)})")
    return [args.controller]


def _sil(design, args: argparse.Namespace) -> int:
    import hashlib

    from ctrlgen.codegen.generate import WORD_DIRS, manifest_entry, plan_digest, read_manifest
    from ctrlgen.fixed.plan import make_plan
    from ctrlgen.sil.build import build
    from ctrlgen.sil.child import SILError
    from ctrlgen.sil.sil import sil_check

    names = _names(design, args)
    word = args.word or design.config.fixed.word
    # one scenario per controller period (a file is read once); built here first so that a bad
    # --scenario is refused before any work
    scenarios = {design.h: _scenario(args.scenario, design.h, design.config.signals)}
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
            found = manifest_entry(manifest, name, word)
            if found is None:
                raise ConfigError(f"--from {args.source}: holds no {name} at {word} bits (generated with --controller/--word); pass --controller and --word")
            entry = found[1]
            if entry.get("plan_sha256") != plan_digest(plan):
                raise ConfigError(
                    f"--from {args.source}: {name}{word} was generated from another config (plan digest differs); pass the same --config"
                )
            src = args.source / WORD_DIRS[word]
        h = plan.program.h
        if h not in scenarios:
            scenarios[h] = _scenario(args.scenario, h, design.config.signals)
        scenario = scenarios[h]
        _progress(f"sil: {name}{word} ({len(results) + 1}/{len(names)}): compile, run {int(round(scenario.t_end / plan.program.h)) + 1} steps, check")
        try:
            if scenario.effects is not None and not scenario.effects.nominal:
                if design.plant.model != "two_mass":
                    raise ConfigError(f"--scenario {args.scenario}: [effects] model the two-mass plant (bumpers, encoder, mismatch of k, m1, m2)")
                from ctrlgen.sil.effects_sil import effects_check, effects_line

                res = effects_check(design, build(design, plan, source_dir=src), scenario)
                _sil_plot(args, res.pop("_traces"), name, word, scenario)
                results[name] = res
                lines.append(effects_line(res))
                continue
            res = sil_check(design, build(design, plan, source_dir=src), scenario)
        except SILError as exc:  # the C crashed, hung, exited or printed: the other controllers still run
            print(f"ctrlgen: error: {exc}", file=sys.stderr)
            results[name] = {"controller": name, "word": word, "scenario": scenario.name, "error": str(exc), "within_bounds": False}
            continue
        _sil_plot(args, res.pop("_traces"), name, word, scenario)
        results[name] = res
        lines.append(
            f"{name}{word} {scenario.name}: {res['steps']} steps, bit-true diff {res['max_abs_diff_bittrue']}, "
            f"|du| {res['max_abs_err_u']:.3g} <= {res['error_bound_u']:.3g}, |d{plan.tracked}| {res[f'max_abs_err_{plan.tracked}']:.3g} <= {res[f'error_bound_{plan.tracked}']:.3g}, "
            f"saturations {res['saturations']}: {'ok' if res['within_bounds'] else 'FAILED'}"
            + ("" if res["declared_signals"] else " (the scenario exceeds the declared [signals]: the bounds are not promised)")
            + (f"; {res['inputs_clipped']} inputs clipped to the word" if res["inputs_clipped"] else "")
        )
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


def _progress(text: str) -> None:
    """A progress line on a terminal (never into a pipe or a log that is parsed)."""
    if sys.stderr.isatty():
        print(text, file=sys.stderr, flush=True)


def _plan(design, args: argparse.Namespace) -> int:
    from ctrlgen.fixed.plan import make_plan, plan_to_json
    from ctrlgen.fixed.plan_report import format_evidence, format_plan
    from ctrlgen.sil.simulate import plan_evidence

    names = _names(design, args)
    if args.max_error_u is not None:
        return _max_error(design, names, args)
    results, text = {}, []
    for name in names:
        _progress(f"plan {name}: candidate realizations, formats and bounds, then the evidence runs")
        plan = make_plan(design, name, word=args.word, realization=args.realization)
        evidence = plan_evidence(design, plan)
        peaks = evidence[0]["peaks"]
        results[name] = plan_to_json(plan, peaks) | {"evidence": [{k: v for k, v in e.items() if k != "peaks"} for e in evidence]}
        text.append(format_plan(plan, peaks) + format_evidence(plan, evidence))
    sys.stdout.write(dumps(results) if args.json else "\n".join(text))
    return 0


def _max_error(design, names: list[str], args: argparse.Namespace) -> int:
    from ctrlgen.fixed.arith import WORDS
    from ctrlgen.fixed.plan import make_plan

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
    from ctrlgen.kinds import KINDS, closed_loop_poles

    p = d.plant
    ours = [
        f"{n} ({e.kind}): " + "; ".join(x.strip() for x in KINDS[e.kind].lines(d, e, lambda x, k=6: f"{x:.{k}g}", lambda s, h=None: _fmt_poles(s)))
        + f"; closed-loop |z| max {max(abs(closed_loop_poles(d, n))):.6f}"
        for n, e in d.controllers.items()
    ] if d.config.controllers else []
    if p.model == "statespace":
        return "\n".join([f"plant: state space, {p.n} state(s), {p.p} output(s), y{p.tracked + 1} tracked; h = {d.h:g} s"] + ours) + "\n"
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
    return "\n".join(lines + ours) + "\n"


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
