"""What the stages after the realization need of a controller besides its program.

A :class:`ControllerSpec` says how the controller meets the plant (the plant itself, the
period, the hold, what it measures), the signal bounds it is planned for, the text of its C
header and its float reference. :class:`Realized` is the realization stage's output: the spec
and the program of every realization that applies. The plan carries the spec, so that code
generation and the SIL need nothing but the plan.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

from ctrlgen.config_sections import FixedConfig, SignalsConfig
from ctrlgen.design.plant import Plant
from ctrlgen.realization.program import Program


@dataclass(frozen=True)
class ControllerSpec:
    """One controller as the plan, the C and the SIL see it.

    Attributes
    ----------
    name : str
        The controller's name (its C prefix without the word length).
    prefix_base : str
        The configured prefix base (default ``name``).
    kind, title, template : str
        Its kind (a key of :data:`ctrlgen.kinds.KINDS`), the kind's title and template base name.
    plant : Plant
        The continuous plant the controller is designed for (the SIL samples it exactly).
    h : float
        The controller's period.
    hold : str
        "zoh", or "foh" (the PFOH ramp; the C has a ramp() helper).
    measure_all : bool
        True: the controller reads every plant output; False: the tracked one.
    dac_updates : int
        DAC updates per period of the ramp (the PFOH's staircase).
    signals : SignalsConfig
        The declared signal bounds and output limits.
    header : tuple of str
        The plant and design lines of the C header.
    reference : object
        The float reference controller, never stepped (:meth:`new_reference` copies it).
    word, margin_bits : int
        The configured word length and margin (the plan's defaults).
    max_error_y : float
        The accuracy asked of the tracked output (``[fixed] max_error_y``): the plan's rule
        for picking a realization.
    """

    name: str
    prefix_base: str
    kind: str
    title: str
    template: str
    plant: Plant
    h: float
    hold: str
    measure_all: bool
    dac_updates: int
    signals: SignalsConfig
    header: tuple[str, ...]
    reference: Any
    word: int = 32
    margin_bits: int = 1
    max_error_y: float = FixedConfig.max_error_y

    @property
    def ramp(self) -> bool:
        return self.hold == "foh"

    @property
    def limits(self) -> tuple[float, float]:
        return (self.signals.u_min, self.signals.u_max)

    def new_reference(self) -> Any:
        """A fresh (reset) float reference controller."""
        return copy.deepcopy(self.reference)


@dataclass(frozen=True)
class Realized:
    """The realization stage's output for one controller: its spec and the program of each
    realization that applies to its plant (``realizations`` in order; "difference+feedback" is
    derived by the plan from "difference" and has no program here)."""

    spec: ControllerSpec
    realizations: tuple[str, ...]
    programs: dict[str, Program]

    @property
    def controller(self) -> str:
        return self.spec.name
