"""Planning on a stage's empirical model (``replay: model``): the paper's update run to its fixpoint on p̂.

Why: with α = 0.1 and 25 episodes the on-line values are a handful of small increments, so the order of the
first rewarded episodes decides the greedy policy, and an action that leaves the state unchanged keeps its
value by bootstrapping from itself (Q(s, a) ← 0.9 Q + 0.1 · 0.8 · Q decays 2 % a visit while it is the row's
maximum).  Both were measured in stage 1: a frozen SaccadeTrack that repeats track at ``0-`` with no cue in
view.  The counts of what each action did in each state are the model the quadruped's learner already keeps
(:class:`~dedsctl.learning.model.TransitionModel`); Dyna-Q backs the same update up on that model instead of
only on the step just taken.  Run to convergence, the update's fixpoint is

    Q(s, a) = Σ_y p̂(y | s, a) [ r̄(s, a, y) + γ max_{a' enabled at y} Q(y, a') ]

whatever α is (α sets how fast the sweeps get there, not where), so :func:`value_iteration` computes it
directly.  A transition that ended the episode (a new reward of the level, or the goal) goes to an absorbing
copy of its next state (``<state>|end``, value 0), exactly the on-line update's ``terminal``; one cut by the
action cap bootstraps, as on-line.  Only pairs tried at least once have a model; the others keep the value the
on-line update gave them (0: never updated).  Plain data in, plain data out: no simulator here.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from dedsctl.learning.model import TransitionModel
from dedsctl.learning.value_iteration import value_iteration

#: suffix of the absorbing copy of a state an episode ended in
END = "|end"


class StageModel:
    """The counts n(s, a, y) and reward sums of one stage's training, and the Q values they imply."""

    def __init__(self, predicates: Sequence[str]) -> None:
        self.model = TransitionModel(predicates)

    def observe(self, s: str, a: str, r: float, s2: str, terminal: bool) -> None:
        """Count one transition; ``terminal``: it ended the episode (no bootstrap from ``s2``)."""
        self.model.record(s, a, s2 + END if terminal else s2, r)

    def plan(self, gamma: float, enabled: Callable[[str], list[str]]) -> dict[tuple[str, str], float]:
        """Q(s, a) of every tried pair at the model's fixpoint; ``enabled(s)``: the actions enabled at s."""
        result = value_iteration(
            self.model,
            gamma,
            is_terminal=lambda s: s.endswith(END),
            allowed=lambda s: [] if s.endswith(END) else enabled(s),
        )
        return result.q
