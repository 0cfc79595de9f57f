"""What every command line handler shares (the generator's and the SIL stage's): option types,
the controllers a command works on, the progress line, the config and design of --config."""

from __future__ import annotations

import argparse
import sys

from ctrlgen.config import load_config
from ctrlgen.errors import ConfigError


def plan_word(text: str) -> int:
    """A --word of ``plan``: an integer of :data:`ctrlgen.fixed.arith.WORDS`."""
    from ctrlgen.fixed.arith import WORDS

    try:
        w = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if w not in WORDS:
        raise argparse.ArgumentTypeError(f"{w} outside {WORDS.start}..{WORDS.stop - 1}")
    return w


def positive_int(text: str) -> int:
    if not text.isdigit() or int(text) < 1 or int(text) > 256:
        raise argparse.ArgumentTypeError(f"must be an integer in [1, 256], got {text!r}")
    return int(text)


def positive_float(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (x > 0 and x < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text!r}")
    return x


def controller_names(design, args: argparse.Namespace) -> list[str]:
    """The controllers a command works on: --controller, or every one of the design."""
    if not args.controller:
        return list(design.names)
    if args.controller not in design.controllers:
        raise ConfigError(f"--controller {args.controller}: not a controller of this config (known: {', '.join(design.names)})")
    return [args.controller]


def progress(text: str) -> None:
    """A progress line on a terminal (never into a pipe or a log that is parsed)."""
    if sys.stderr.isatty():
        print(text, file=sys.stderr, flush=True)


THESIS_ONLY = {
    "robust": "the (k, m2) stability region",
    "run": "the main job's summary and review site",
    "report": "the review site",
}


def thesis_only(cfg, command: str) -> None:
    """Refuse ``command`` (one of :data:`THESIS_ONLY`) for a config with its own plant or controllers."""
    if not cfg.plant.two_mass or cfg.controllers:
        raise ConfigError(
            f"{command}: {THESIS_ONLY[command]} is made for the four thesis controllers on the two-mass plant; "
            "this config has its own [plant] model or [[controller]] tables (use design, plan, generate, sil, simulate)"
        )


def load_design(args: argparse.Namespace, state: dict):
    """The designs of ``--config``; the config is kept in ``state`` to name the keys behind a
    later failure."""
    from ctrlgen.pipeline import design_all

    state["cfg"] = load_config(args.config)
    return design_all(state["cfg"])
