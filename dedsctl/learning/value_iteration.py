"""Off-line learning on the empirical model: value iteration over p̂ and mean rewards.

Once the counts have identified the system (Section 4.1), a policy for *any* task
whose reward can be priced on the model's transitions can be computed without
touching the robot:

    Q(x, a) = Σ_y p̂(x, a, y) [ r̄(x, a, y) + γ max_b Q(y, b) ].

Only (x, a) pairs that were actually tried take part (the model knows nothing
about the others); a state with no tried action, or an unsafe/terminal state, has
value 0.  The iteration is vectorised over the model's observed triples (a few
thousand for the quadruped), so it runs in milliseconds.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from dedsctl.learning.model import TransitionModel

RewardFn = Callable[[str, str, str], float]


@dataclass(frozen=True)
class ValueIterationResult:
    """Optimal values on the model; ``q3`` are the implied triple values r̄ + γ V(y)."""

    v: dict[str, float]
    q: dict[tuple[str, str], float]
    q3: dict[tuple[str, str, str], float]
    policy: dict[str, str]
    iterations: int
    converged: bool


def value_iteration(
    model: TransitionModel,
    gamma: float,
    reward: RewardFn | None = None,
    *,
    is_terminal: Callable[[str], bool] | None = None,
    allowed: Callable[[str], Sequence[str]] | None = None,
    tol: float = 1e-10,
    max_iter: int = 100_000,
) -> ValueIterationResult:
    """Value iteration over the model's observed triples.

    ``reward(x, a, y)`` defaults to the model's mean observed reward; ``is_terminal``
    marks states whose value is 0 (unsafe states, where the learner resets);
    ``allowed(x)`` restricts the actions considered in x (e.g. to the supervisor's).
    """
    if not 0.0 <= gamma < 1.0:
        raise ValueError("value iteration needs 0 <= gamma < 1")
    rfn = reward or model.mean_reward
    terminal = is_terminal or (lambda _s: False)
    states = sorted(model.states())
    sidx = {s: i for i, s in enumerate(states)}
    pairs: list[tuple[str, str]] = []
    allowed_cache: dict[str, set[str]] = {}
    for x, a in model.pairs():
        if terminal(x):
            continue
        if allowed is not None:
            ok = allowed_cache.setdefault(x, set(allowed(x)))
            if a not in ok:
                continue
        pairs.append((x, a))
    pairs.sort()
    p_of, y_of, prob, rew = [], [], [], []
    triples: list[tuple[str, str, str]] = []
    for i, (x, a) in enumerate(pairs):
        for y, p in sorted(model.p_hat(x, a).items()):
            p_of.append(i)
            y_of.append(sidx[y])
            prob.append(p)
            rew.append(rfn(x, a, y))
            triples.append((x, a, y))
    p_of_a = np.asarray(p_of, dtype=np.intp)
    y_of_a = np.asarray(y_of, dtype=np.intp)
    prob_a = np.asarray(prob, dtype=float)
    rew_a = np.asarray(rew, dtype=float)
    x_of_pair = np.asarray([sidx[x] for x, _ in pairs], dtype=np.intp)
    has_pair = np.zeros(len(states), dtype=bool)
    has_pair[x_of_pair] = True
    v = np.zeros(len(states))
    qpair = np.zeros(len(pairs))
    converged = False
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 -- the count is reported
        qpair = np.bincount(p_of_a, weights=prob_a * (rew_a + gamma * v[y_of_a]), minlength=len(pairs))
        v_new = np.full(len(states), -np.inf)
        np.maximum.at(v_new, x_of_pair, qpair)
        v_new[~has_pair] = 0.0
        delta = float(np.max(np.abs(v_new - v))) if len(states) else 0.0
        v = v_new
        if delta < tol:
            converged = True
            break
    q = {pair: float(val) for pair, val in zip(pairs, qpair, strict=True)}
    policy: dict[str, str] = {}
    for (x, a), val in sorted(q.items()):
        if x not in policy or val > q[(x, policy[x])] + 1e-12:
            policy[x] = a
    q3 = {t: float(r + gamma * v[yi]) for t, r, yi in zip(triples, rew_a, y_of_a, strict=True)}
    return ValueIterationResult(
        v={s: float(v[i]) for i, s in enumerate(states)}, q=q, q3=q3, policy=policy, iterations=it, converged=converged
    )
