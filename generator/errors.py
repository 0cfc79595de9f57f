"""Domain exceptions. Each subclasses a built-in so callers can catch broadly."""


class ConfigError(ValueError):
    """A configuration value is missing, unknown, of the wrong type or out of range.

    The message is one line and names the offending key (``section.key``).
    """


class DesignError(ValueError):
    """A design cannot be computed for the given parameters (for example an unstable loop)."""


class PlanError(ValueError):
    """A fixed-point plan cannot be built (a variable does not fit its word, an unstable
    quantized loop, an accumulator that could overflow)."""
