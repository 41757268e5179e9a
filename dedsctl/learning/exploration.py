"""The exploration schedule: ε-greedy, from 100 % down to a floor, then an evaluation phase.

The paper (Section 6) starts with purely random actions, reduces exploration
"incrementally" to a 10 % minimum, holds that minimum until step 1000 "to allow the
system to visit different parts of the predicate space even after a locally optimal
gait pattern is found", and then turns exploration off to measure the learned gait.
Every number here is configurable because other robots and tasks need other ones;
the defaults are the paper's.  How fast ε decays is not stated in the paper: we
decay geometrically to the floor over ``decay_steps`` (fast early, when random
actions teach the most, slow later), and offer a linear decay too.  The default
of 300 steps is measured, not the paper's: with optimistic exploration every step
of the decay is exploratory, and on the quadruped 300 steps put the gait in the
model as often as 500 did while the floor's greedy steps start correcting lucky
first tries 200 steps sooner (docs/results.md, issue 9, "A shorter optimistic phase").
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator


class EpsilonSchedule(BaseModel):
    """ε(t) for step t = 0, 1, …; ε = 0 from ``explore_until`` on (the evaluation phase)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    start: float = Field(1.0, ge=0.0, le=1.0, description="ε at step 0 (1.0: purely random actions)")
    floor: float = Field(0.1, ge=0.0, le=1.0, description="minimum ε held until explore_until")
    decay_steps: int = Field(300, ge=0, description="steps from start to floor")
    kind: Literal["exponential", "linear"] = "exponential"
    explore_until: int | None = Field(
        1000, ge=0, description="first step of the evaluation phase (ε = 0); None: never stop exploring"
    )

    @model_validator(mode="after")
    def _floor_below_start(self) -> EpsilonSchedule:
        if self.floor > self.start:
            raise ValueError(f"the ε floor ({self.floor}) is above the start value ({self.start})")
        return self

    def in_evaluation(self, step: int) -> bool:
        return self.explore_until is not None and step >= self.explore_until

    def decaying(self, step: int, experience: int = 0) -> bool:
        """Is ε still above the floor at step ``step``, ``experience`` steps taken before step 0?"""
        return step + experience < self.decay_steps

    def epsilon(self, step: int, experience: int = 0) -> float:
        """Exploration probability at step ``step`` (0-based).

        ``experience``: steps of experience the decay counts as already taken (a transfer run's
        transferred observations); the evaluation phase still begins at the run's own ``explore_until``.
        """
        if self.in_evaluation(step):
            return 0.0
        if not self.decaying(step, experience):
            return self.floor
        frac = (step + experience) / self.decay_steps
        if self.kind == "linear":
            return self.start + (self.floor - self.start) * frac
        if self.floor == 0.0 or self.start == 0.0:  # geometric decay to 0 is undefined; fall back to linear
            return self.start * (1.0 - frac)
        return self.start * (self.floor / self.start) ** frac


#: optimism_end=plateau: a greedy rate counts as a new best if it beats the best so far by this fraction.
PLATEAU_RISE = 0.01


def plateau_reached(records: Sequence[Mapping[str, Any]], step: int, patience: int) -> bool:
    """Has the greedy rate (``greedy_rate`` of the step records) not risen for ``patience`` steps?

    A rise counts if it beats the best so far by ``PLATEAU_RISE`` (relative): a re-try that
    moves a mean by a hair is not a new cycle.  Only a positive rate counts as found.  The
    learner's own figure, no task threshold: what "good" is stays the model's business.
    """
    best: float | None = None
    since = 0
    for rec in records:
        g = rec.get("greedy_rate")
        if g is not None and g > 0.0 and (best is None or g > best + PLATEAU_RISE * abs(best)):
            best, since = g, int(rec["step"])
    return best is not None and step - since >= patience
