"""Command line: ``ctrlgen design | thesis | simulate | plan | generate | sil``.

Bad input (config, options) prints one line ``ctrlgen: error: ...`` naming the field and exits
with status 2; nothing is written.
"""

from __future__ import annotations

import argparse
import codecs
import importlib.metadata
import io
import os
import signal
import sys
import threading
import warnings
from collections.abc import Sequence
from pathlib import Path

import ctrlgen.threads  # noqa: F401  (sets the BLAS threads: before anything loads numpy)
from ctrlgen.cli_options import THESIS_ONLY, controller_names, load_design, progress, thesis_only
from ctrlgen.config import blame
from ctrlgen.errors import NUMERIC_FAILURES, ConfigError, DesignError, PlanError, describe
from ctrlgen.jsonio import dumps


class _Parser(argparse.ArgumentParser):
    """Usage errors as one line (the usage text is in --help)."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def _parser() -> tuple[argparse.ArgumentParser, dict]:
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
    gen = cmd("generate", "render the C of every controller at both word lengths into a folder")
    gen.add_argument("--out", type=Path, default=Path("generated"), help="output folder (default: generated)")
    gen.add_argument("--controller", metavar="NAME", help="only this controller (default: all of the config)")
    gen.add_argument("--word", type=int, choices=(16, 32), help="only this word length (default: 16 and 32)")
    gen.add_argument("--check", action="store_true", help="exit 1 if the folder differs from what would be generated")
    handlers: dict = {}
    for add_commands in _plugins():
        handlers.update(add_commands(cmd))
    return ap, handlers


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
            sys.stderr.write(_parser()[0].format_help())
        return 2
    parser, handlers = _parser()
    try:
        args = parser.parse_args(argv)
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
            status = handlers[args.command](args, state) if args.command in handlers else _run(args, state)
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


def _plugins() -> list:
    """The ``add_commands(cmd) -> {name: handler}`` functions of the installed plugins (the
    SIL's, ``ctrlgen.sil.commands``), once each: an editable and a regular install of the same
    package list the same one twice."""
    seen: dict = {}
    for ep in importlib.metadata.entry_points(group="ctrlgen.commands"):
        seen.setdefault(ep.value, ep)
    return [ep.load() for ep in seen.values()]


def _run(args: argparse.Namespace, state: dict) -> int:
    if args.command == "thesis":
        from ctrlgen.design.thesis import format_table, reproduction_table

        rows = reproduction_table()
        sys.stdout.write(dumps([r.to_json() for r in rows]) if args.json else format_table(rows))
        return 0 if all(r.match for r in rows) else 1

    from ctrlgen.pipeline import design_to_json

    design = load_design(args, state)
    if args.command == "design":
        sys.stdout.write(dumps(design_to_json(design)) if args.json else _design_text(design))
        return 0
    if args.command in THESIS_ONLY:
        thesis_only(state["cfg"], args.command)
    if args.command == "generate":
        return _generate(design, args)
    raise AssertionError(args.command)


def _generate(design, args: argparse.Namespace) -> int:
    from ctrlgen.codegen.generate import stale_files, write_tree
    from ctrlgen.codegen.render import prefix_for
    from ctrlgen.pipeline import generate_files

    files, plans = generate_files(
        design.config,
        design,
        progress=progress,
        controllers=controller_names(design, args) if args.controller else None,
        words=[args.word] if args.word else None,
    )
    if args.check:
        problems = stale_files(files, args.out)
        for p in problems:
            print(f"ctrlgen generate --check: {p}", file=sys.stderr)
        if problems:
            from ctrlgen.codegen.diff import diff_trees, format_diff

            print(
                format_diff(
                    diff_trees(files, args.out, design, {prefix_for(n, w, design.config): p for (n, w), p in plans.items()})
                ),
                end="",
                file=sys.stderr,
            )
        if args.json:
            sys.stdout.write(dumps({"stale": problems}))
        return 1 if problems else 0
    write_tree(files, args.out)
    if args.json:
        sys.stdout.write(dumps({"written": sorted(files)}))
    else:
        print(f"wrote {len(files)} files into {args.out}")
    return 0


def _design_text(d) -> str:
    """The plant and each controller's design in the words of its C header (the registry's
    lines), with its period and the largest |z| of its closed loop."""
    from ctrlgen.design.poles import format_poles
    from ctrlgen.kinds import KINDS, closed_loop_poles, plant_lines
    from ctrlgen.numbers import number_text

    lines = plant_lines(d)
    for n, e in d.controllers.items():
        kind = KINDS[e.kind]
        lines.append(f"{n} ({e.kind}, h = {e.h:g} s): {kind.title}")
        lines += [f"    {x}" for x in kind.lines(d, e, number_text, format_poles)]
        lines.append(f"    closed-loop |z| max {max(abs(closed_loop_poles(d, n))):.6f}")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
