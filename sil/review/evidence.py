"""The SIL evidence the report shows: each controller's generated C run against the exact
plant on the thesis scenario (the SIL's own checks), its simulated peaks, steady-state error
and PFOH DAC staircase; computed once per plan by :mod:`ctrlgen.sil.evidence`."""

from ctrlgen.sil.evidence import STEADY, Evidence, steady_error

__all__ = ["STEADY", "Evidence", "steady_error"]
