"""Off-line learning on the empirical model: value iteration over p̂ and mean rewards.

Once the counts have identified the system (Section 4.1), a policy for *any* task
whose reward can be priced on the model's transitions can be computed without
touching the robot:

    Q(x, a) = Σ_y p̂(x, a, y) [ r̄(x, a, y) + γ max_b Q(y, b) ].

Only (x, a) pairs that were actually tried take part (the model knows nothing
about the others); a state with no tried action, or an unsafe/terminal state, has
value 0.  The iteration is vectorised over the model's observed triples (a few
thousand for the quadruped), so it runs in milliseconds -- cheap enough to run
after every physics step, which is what keeps the learner's values equal to what
its model knows (:mod:`dedsctl.learning.planning`).

With an :class:`Optimism` the same iteration computes *optimistic* values for
exploration, as R-max (Brafman & Tennenholtz 2002) and MBIE-EB (Strehl & Littman
2008) do: a pair tried fewer than ``known`` times is worth ``unknown_value``, and a
known pair's expected reward gets a bonus β/√n(x, a) that shrinks as it is tried.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from dedsctl.learning.model import TransitionModel

RewardFn = Callable[[str, str, str], float]

#: Every this many sweeps, the current greedy policy is evaluated exactly (modified policy iteration).
EVALUATE_EVERY = 8
#: The least support a confidence bound divides by (a transferred pair weighted to almost nothing).
MIN_SUPPORT = 1e-3


@dataclass(frozen=True)
class Optimism:
    """How the empirical model's unknown and rarely tried pairs are valued for exploration.

    ``unknown_value``: the value of a pair tried fewer than ``known`` times (R-max:
    R_max/(1−γ), the best reward forever).  ``bonus``: β in the bonus β/√n(x, a) added
    to a known pair's expected reward (MBIE-EB; 0 for R-max).
    """

    unknown_value: float
    known: int = 1
    bonus: float = 0.0


@dataclass(frozen=True)
class ValueIterationResult:
    """Optimal values on the model; ``q3`` are the implied triple values r̄ + γ V(y)."""

    v: dict[str, float]
    q: dict[tuple[str, str], float]
    q3: dict[tuple[str, str, str], float]
    policy: dict[str, str]
    iterations: int
    converged: bool


def confidence_term(bonus: float, penalty: float, n: float) -> float:
    """(bonus − penalty)/√n: what a confidence bound adds to a pair's mean reward after n tries."""
    if not (bonus or penalty):
        return 0.0
    return (bonus - penalty) / float(np.sqrt(max(n, MIN_SUPPORT)))


def value_iteration(
    model: TransitionModel,
    gamma: float,
    reward: RewardFn | None = None,
    *,
    is_terminal: Callable[[str], bool] | None = None,
    allowed: Callable[[str], Sequence[str]] | None = None,
    tol: float = 1e-10,
    max_iter: int = 100_000,
    optimism: Optimism | None = None,
    v0: Mapping[str, float] | None = None,
    penalty: float = 0.0,
    support: Mapping[tuple[str, str], float] | None = None,
) -> ValueIterationResult:
    """Value iteration over the model's observed triples.

    ``reward(x, a, y)`` defaults to the model's mean observed reward; ``is_terminal``
    marks states whose value is 0 (unsafe states, where the learner resets);
    ``allowed(x)`` restricts the actions considered in x (e.g. to the supervisor's).
    With ``optimism``, pairs tried fewer than ``optimism.known`` times are left out
    of the iteration and a state with such a pair among ``allowed(x)`` is worth at
    least ``optimism.unknown_value``.  ``v0`` warm-starts the iteration (the values of
    the previous step: one new observation moves them little).

    ``penalty`` β makes the values *pessimistic*: a pair's expected reward is lowered by
    β/√n(x, a) (a lower confidence bound), so a pair tried once must look much better than
    a well-tried one to be preferred.  ``support`` gives the n(x, a) of both bounds where it
    is not the count (``optimism.known`` stays on the counts): a transferred observation may count for
    less than one of the run's own (:class:`~dedsctl.learning.settings.LearnerConfig`'s
    ``transfer_weight``).  Under a penalty, a safe state with no tried pair is worth the
    lowest bound seen forever (min r̄ − β/√n, over 1 − γ) instead of 0.
    """
    if not 0.0 <= gamma < 1.0:
        raise ValueError("value iteration needs 0 <= gamma < 1")
    rfn = reward or model.mean_reward
    terminal = is_terminal or (lambda _s: False)
    states = sorted(model.states())
    sidx = {s: i for i, s in enumerate(states)}
    pairs: list[tuple[str, str]] = []
    allowed_cache: dict[str, set[str]] = {}
    known = optimism.known if optimism is not None else 1
    rows = {(x, a): (row, rsum) for x, a, row, rsum in model.rows()}
    n_of = {pair: sum(row.values()) for pair, (row, _) in rows.items()}

    def tries(x: str, a: str) -> float:
        return support.get((x, a), n_of.get((x, a), 0)) if support is not None else n_of.get((x, a), 0)

    for x, a in rows:
        if terminal(x):
            continue
        if allowed is not None:
            ok = allowed_cache.setdefault(x, set(allowed(x)))
            if a not in ok:
                continue
        if n_of[(x, a)] < known:
            continue
        pairs.append((x, a))
    pairs.sort()
    floor = np.full(len(states), -np.inf)
    if optimism is not None:
        tried_in: dict[str, list[str]] = {}
        for x, a in rows:
            tried_in.setdefault(x, []).append(a)
        for x in states:
            if terminal(x):
                continue
            acts = allowed(x) if allowed is not None else tried_in.get(x, [])
            if any(n_of.get((x, a), 0) < known for a in acts):
                floor[sidx[x]] = optimism.unknown_value
    p_of, y_of, prob, rew = [], [], [], []
    triples: list[tuple[str, str, str]] = []
    for i, (x, a) in enumerate(pairs):
        row, rsum = rows[(x, a)]
        n = n_of[(x, a)]
        extra = confidence_term(optimism.bonus if optimism is not None else 0.0, penalty, tries(x, a))
        for y in sorted(row):
            p_of.append(i)
            y_of.append(sidx[y])
            prob.append(row[y] / n)
            rew.append((rsum[y] / row[y] if reward is None else rfn(x, a, y)) + extra)
            triples.append((x, a, y))
    p_of_a = np.asarray(p_of, dtype=np.intp)
    y_of_a = np.asarray(y_of, dtype=np.intp)
    prob_a = np.asarray(prob, dtype=float)
    rew_a = np.asarray(rew, dtype=float)
    x_of_pair = np.asarray([sidx[x] for x, _ in pairs], dtype=np.intp)
    has_pair = np.zeros(len(states), dtype=bool)
    has_pair[x_of_pair] = True
    has_pair |= np.isfinite(floor)
    # pairs are sorted by state, so each state's pairs are one contiguous segment (reduceat)
    seg_starts = np.flatnonzero(np.r_[True, x_of_pair[1:] != x_of_pair[:-1]]) if len(pairs) else x_of_pair
    seg_states = x_of_pair[seg_starts]
    base = np.where(has_pair, floor, 0.0)
    if penalty and optimism is None and len(rew_a):
        # Pessimism: a safe state where nothing was tried is worth the worst bound seen, forever --
        # not 0, or every tried pair's (negative) bound would make walking into the unknown look best.
        unknown_state = ~has_pair & np.asarray([not terminal(s) for s in states], dtype=bool)
        base[unknown_state] = float(rew_a.min()) / (1.0 - gamma)
    v = np.zeros(len(states)) if v0 is None else np.asarray([float(v0.get(s, 0.0)) for s in states])
    v[~has_pair] = base[~has_pair]
    qpair = np.zeros(len(pairs))
    converged = False
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 -- the count is reported
        qpair = np.bincount(p_of_a, weights=prob_a * (rew_a + gamma * v[y_of_a]), minlength=len(pairs))
        v_new = base.copy()
        if len(pairs):
            v_new[seg_states] = np.maximum(v_new[seg_states], np.maximum.reduceat(qpair, seg_starts))
        delta = float(np.max(np.abs(v_new - v))) if len(states) else 0.0
        v = v_new
        if delta < tol:
            converged = True
            break
        if it % EVALUATE_EVERY == 0 and len(pairs):
            # modified policy iteration: jump to the exact values of the current greedy policy
            # (a few n×n solves instead of hundreds of sweeps at γ = 0.9 … 0.99)
            best = np.full(len(states), -np.inf)
            best[seg_states] = np.maximum.reduceat(qpair, seg_starts)
            idx = np.flatnonzero(qpair >= best[x_of_pair] - 1e-12)
            _, first = np.unique(x_of_pair[idx], return_index=True)
            chosen = np.zeros(len(pairs), dtype=bool)
            chosen[idx[first]] = True
            chosen &= best[x_of_pair] >= floor[x_of_pair]  # where an unknown pair wins, V is the floor
            m = chosen[p_of_a]
            rows = x_of_pair[p_of_a[m]]
            P = np.zeros((len(states), len(states)))
            np.add.at(P, (rows, y_of_a[m]), prob_a[m])
            r = np.bincount(rows, weights=prob_a[m] * rew_a[m], minlength=len(states))
            fixed = np.ones(len(states), dtype=bool)
            fixed[rows] = False
            r[fixed] = base[fixed]
            v = np.linalg.solve(np.eye(len(states)) - gamma * P, r)
    q = {pair: float(val) for pair, val in zip(pairs, qpair, strict=True)}
    policy: dict[str, str] = {}
    for (x, a), val in sorted(q.items()):
        if x not in policy or val > q[(x, policy[x])] + 1e-12:
            policy[x] = a
    q3 = {t: float(r + gamma * v[yi]) for t, r, yi in zip(triples, rew_a, y_of_a, strict=True)}
    return ValueIterationResult(
        v={s: float(v[i]) for i, s in enumerate(states)},
        q=q,
        q3=q3,
        policy=policy,
        iterations=it,
        converged=converged,
    )
