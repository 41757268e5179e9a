"""Backends execute composite controllers on a robot (simulated or real).

The learning and CLI layers only ever talk to :class:`dedsctl.backends.base.Backend`.
"""

from dedsctl.backends.base import Backend, Observation, StepResult

__all__ = ["Backend", "Observation", "StepResult"]
