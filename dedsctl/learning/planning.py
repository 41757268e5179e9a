"""Planning on the empirical model after every step, and count-based optimism for exploration.

Why planning: with on-line Q-learning alone (the paper's update rule) a triple's value
moves only when that triple occurs, by a fraction α of one backup.  The counts may
already show a fast gait cycle while the values still favour a slow self-loop the
greedy policy keeps repeating (recorded: −0.02 rad/step repeated with a +0.20 rad/step
cycle in the model).  Solving the Bellman equation on p̂ and the mean rewards after
each step makes the values say what the model knows; a physics step costs ~0.1 s,
value iteration on the quadruped's model a few milliseconds.

* ``vi``: value iteration over the whole model, warm-started from the last values;
* ``sweep``: prioritized sweeping (Moore & Atkeson 1993): back up the state whose pair
  just changed, then its predecessors in order of how much their values may move,
  up to a budget of state backups per step;
* ``none``: no planning (the paper's Q-learning).

Two value functions are kept: the *exploitation* values (the model as it is; written
into the model's Q(x, a, y), so the greedy policy, the frozen evaluation policy and
``model.json`` use them) and, for ``rmax`` / ``ucb`` exploration, *optimistic* values
(:class:`~dedsctl.learning.value_iteration.Optimism`) that only choose actions while
learning.  Optimism never widens the action set: only the supervisor's actions are
considered, so exploring optimistically is as safe as exploring at random.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable, Mapping, Sequence
from typing import Literal

import numpy as np

from dedsctl.learning.model import TransitionModel
from dedsctl.learning.value_iteration import Optimism, confidence_term, value_iteration

PlanMethod = Literal["none", "vi", "sweep"]
ExploreMethod = Literal["egreedy", "rmax", "ucb"]

#: A value change below this (reward units) does not queue the predecessors in prioritized sweeping.
SWEEP_THETA = 1e-4


def reward_span(model: TransitionModel) -> float:
    """max − min of the observed mean rewards r̄(x, a, y): the scale of both confidence bounds."""
    means = [model.mean_reward(x, a, y) for x, a, y, _ in model.triples()]
    return max(means) - min(means) if means else 0.0


def optimism_for(
    method: ExploreMethod, model: TransitionModel, gamma: float, known: int, r_max: float | None, ucb_c: float
) -> Optimism | None:
    """The optimism of exploration ``method`` on the model as it is now (None for ε-greedy).

    R_max, the reward an unknown pair is assumed to pay forever, is ``r_max`` if given, else
    the largest mean reward observed on any transition so far plus the span of the observed
    mean rewards (0 before anything is seen).  Why the span: R-max needs an upper bound, and
    "the best seen" is not one -- if the best seen is a self-loop, repeating it is worth as
    much as any unknown pair and the agent never pays the way to them (the deceptive loop).
    MBIE-EB's bonus is ``ucb_c`` times that span, over √n(x, a); an unknown pair then pays
    R_max plus the first bonus.
    """
    if method == "egreedy":
        return None
    means = [model.mean_reward(x, a, y) for x, a, y, _ in model.triples()]
    span = reward_span(model)
    best = r_max if r_max is not None else (max(means) + span if means else 0.0)
    bonus = ucb_c * span if method == "ucb" else 0.0
    # An unknown pair is at least as good as a known pair with its first bonus, or the bonus of
    # a rarely tried self-loop would outbid every untried action.
    return Optimism(
        unknown_value=(best + bonus) / (1.0 - gamma), known=known if method == "rmax" else 1, bonus=bonus
    )


def weighted_support(
    model: TransitionModel, own: Mapping[tuple[str, str], int], weight: float
) -> dict[tuple[str, str], float]:
    """n(x, a) for the confidence bounds: the run's own tries plus ``weight`` × the transferred ones."""
    out: dict[tuple[str, str], float] = {}
    for x, a in model.pairs():
        mine = own.get((x, a), 0)
        out[(x, a)] = mine + weight * (model.count(x, a) - mine)
    return out


class Planner:
    """Keeps the exploitation (and optimistic) values consistent with the model, one step at a time."""

    def __init__(
        self,
        method: PlanMethod,
        gamma: float,
        is_terminal: Callable[[str], bool],
        allowed: Callable[[str], Sequence[str]],
        budget: int = 100,
    ) -> None:
        self.method = method
        self.gamma = gamma
        self.is_terminal = is_terminal
        self.allowed = allowed
        self.budget = budget
        self.v: dict[str, float] = {}
        self.v_opt: dict[str, float] = {}
        self.optimism: Optimism | None = None
        self.penalty = 0.0
        self.support: Mapping[tuple[str, str], float] | None = None

    def tries(self, model: TransitionModel, x: str, a: str) -> float:
        """n(x, a) as the confidence bounds see it (the support given to :meth:`update`, else the count)."""
        if self.support is not None and (x, a) in self.support:
            return self.support[(x, a)]
        return model.count(x, a)

    # ------------------------------------------------------------------ values of pairs
    def q_value(self, model: TransitionModel, x: str, a: str, optimistic: bool = False) -> float:
        """Σ_y p̂(x, a, y) [r̄ + γ V(y)] (+ bonus; unknown pairs: the optimistic value)."""
        opt = self.optimism if optimistic else None
        n = self.tries(model, x, a)
        if opt is not None and model.count(x, a) < opt.known:
            return opt.unknown_value
        if not model.count(x, a):
            return 0.0
        v = self.v_opt if optimistic else self.v
        extra = confidence_term(opt.bonus if opt is not None else 0.0, 0.0 if optimistic else self.penalty, n)
        return sum(
            p * (model.mean_reward(x, a, y) + extra + self.gamma * v.get(y, 0.0))
            for y, p in model.p_hat(x, a).items()
        )

    def optimistic_choice(
        self, model: TransitionModel, x: str, names: Sequence[str], rng: np.random.Generator
    ) -> str:
        """argmax of the optimistic Q(x, ·) over ``names``; ties: the least tried, then uniformly at random.

        Why the least tried: with R_max the best mean reward seen, repeating the best-seen
        transition forever is worth exactly the unknown value; the tie must go to the
        unknown pair, or exploration stops at the first lucky self-loop.
        """
        vals = np.asarray([self.q_value(model, x, a, optimistic=True) for a in names])
        ties = np.flatnonzero(vals >= vals.max() - 1e-6)
        counts = np.asarray([self.tries(model, x, names[i]) for i in ties])
        ties = ties[counts == counts.min()]
        return names[int(ties[int(rng.integers(len(ties)))])]

    # ------------------------------------------------------------------ planning
    def update(
        self,
        model: TransitionModel,
        changed: str | None,
        optimism: Optimism | None,
        penalty: float = 0.0,
        support: Mapping[tuple[str, str], float] | None = None,
    ) -> None:
        """Re-plan after the model changed at state ``changed`` (None: everything may have changed).

        ``penalty`` β: the exploitation values are planned on the lower confidence bound
        r̄(x, a) − β/√n(x, a) (pessimism to exploit); ``support``: n(x, a) of every bound
        where it is not the count (transferred observations weighted).
        """
        if self.method == "none":
            return
        full = self.method == "vi" or changed is None or not self.v
        full = full or penalty != self.penalty or support != self.support
        self.penalty, self.support = penalty, support
        self.v = self._plan(model, self.v, None, changed, full)
        if optimism is not None:
            # A new R_max or bonus scale moves every optimistic value: plan those in full.
            full_opt = full or optimism != self.optimism or not self.v_opt
            self.optimism = optimism
            self.v_opt = self._plan(model, self.v_opt, optimism, changed, full_opt)
        else:
            self.optimism, self.v_opt = None, {}

    def _plan(
        self,
        model: TransitionModel,
        v: dict[str, float],
        opt: Optimism | None,
        changed: str | None,
        full: bool,
    ) -> dict[str, float]:
        if full:
            vi = value_iteration(
                model,
                self.gamma,
                is_terminal=self.is_terminal,
                allowed=self.allowed,
                optimism=opt,
                v0=v or None,
                penalty=0.0 if opt is not None else self.penalty,
                support=self.support,
            )
            return dict(vi.v)
        return self._sweep(model, dict(v), opt, changed)

    def _backup(self, model: TransitionModel, x: str, v: dict[str, float], opt: Optimism | None) -> float:
        if self.is_terminal(x):
            return 0.0
        best = -np.inf
        known = opt.known if opt is not None else 1
        for a in self.allowed(x):
            n = self.tries(model, x, a)
            if model.count(x, a) < known:
                if opt is not None:
                    best = max(best, opt.unknown_value)
                continue
            extra = confidence_term(opt.bonus if opt is not None else 0.0, 0.0 if opt else self.penalty, n)
            q = sum(
                p * (model.mean_reward(x, a, y) + extra + self.gamma * v.get(y, 0.0))
                for y, p in model.p_hat(x, a).items()
            )
            best = max(best, q)
        if best == -np.inf:
            return self.unknown_state_value(model) if opt is None and self.penalty else 0.0
        return float(best)

    def unknown_state_value(self, model: TransitionModel) -> float:
        """Pessimism: a safe state with no tried pair is worth the lowest bound seen, forever."""
        bounds = [
            model.mean_reward(x, a, y) + confidence_term(0.0, self.penalty, self.tries(model, x, a))
            for x, a, y, _ in model.triples()
            if not self.is_terminal(x)
        ]
        return min(bounds) / (1.0 - self.gamma) if bounds else 0.0

    def _sweep(
        self, model: TransitionModel, v: dict[str, float], opt: Optimism | None, start: str | None
    ) -> dict:
        """Prioritized sweeping from ``start``: at most ``budget`` state backups."""
        preds: dict[str, dict[str, float]] = {}
        for x, a in model.pairs():
            for y, p in model.p_hat(x, a).items():
                row = preds.setdefault(y, {})
                row[x] = max(row.get(x, 0.0), p)
        for s in model.states():
            v.setdefault(s, 0.0)
        heap: list[tuple[float, str]] = [(-np.inf, start)] if start is not None else []
        queued = {start: np.inf} if start is not None else {}
        done = 0
        while heap and done < self.budget:
            _, s = heapq.heappop(heap)
            queued.pop(s, None)
            new = self._backup(model, s, v, opt)
            delta = abs(new - v.get(s, 0.0))
            v[s] = new
            done += 1
            if delta <= SWEEP_THETA:
                continue
            for p_state, p in preds.get(s, {}).items():
                pr = self.gamma * p * delta
                if pr > SWEEP_THETA and pr > queued.get(p_state, 0.0):
                    queued[p_state] = pr
                    heapq.heappush(heap, (-pr, p_state))
        return v

    def exploitation_q3(self, model: TransitionModel) -> dict[tuple[str, str, str], float]:
        """Q(x, a, y) = r̄(x, a, y) − β/√n(x, a) + γ V(y) for every observed triple (the model's values)."""
        out = {}
        for x, a, y, _ in model.triples():
            if self.is_terminal(x):
                out[(x, a, y)] = 0.0
                continue
            pen = confidence_term(0.0, self.penalty, self.tries(model, x, a))
            out[(x, a, y)] = model.mean_reward(x, a, y) + pen + self.gamma * self.v.get(y, 0.0)
        return out
