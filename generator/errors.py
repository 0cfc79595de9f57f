"""Domain exceptions. Each subclasses a built-in so callers can catch broadly."""

import functools


class ConfigError(ValueError):
    """A configuration value is missing, unknown, of the wrong type or out of range.

    The message is one line and names the offending key (``section.key``).
    """


class DesignError(ValueError):
    """A design cannot be computed for the given parameters (for example an unstable loop)."""


class PlanError(ValueError):
    """A fixed-point plan cannot be built (a variable does not fit its word, an unstable
    quantized loop, an accumulator that could overflow)."""


class InstallError(RuntimeError):
    """ctrlgen's own files are missing or damaged (a template, say): exit 1, never "bad input"."""


# Numeric failures of numpy, scipy and math: overflow, domain errors, singular or non-finite
# matrices (LinAlgError is a ValueError), runaway recursion in a library.
NUMERIC_FAILURES = (ArithmeticError, ValueError, RecursionError)


def numeric_stage(stage: str, error: type[ValueError]):
    """Decorator for a stage whose first argument is a Config or has one (``.config``): a
    numeric failure inside becomes ``error`` ("stage: numeric failure (...)"), one line; the
    caller adds which config keys led there (see :func:`ctrlgen.config.blame`)."""

    def deco(fn):
        @functools.wraps(fn)
        def wrapped(*args, **kwargs):
            try:
                return fn(*args, **kwargs)
            except (ConfigError, DesignError, PlanError):
                raise
            except NUMERIC_FAILURES as exc:
                raise error(f"{stage}: numeric failure ({describe(exc)})") from None

        return wrapped

    return deco


def describe(exc: BaseException) -> str:
    """'Type: first line of the message', at most 160 characters."""
    text = str(exc).splitlines()[0] if str(exc) else ""
    out = f"{type(exc).__name__}: {text}" if text else type(exc).__name__
    return out if len(out) <= 160 else out[:157] + "..."
