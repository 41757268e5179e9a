"""What a learned policy does on the empirical model: its long-run rate and its central cycle.

The paper judges a turning gait by its rotation per step and by the "central gait
cycle" it settles into (Fig. 6: a cycle whose transition probabilities exceed
98 %).  Both follow from the Markov chain the policy induces on the model:

* the *rate*: the Cesàro average Σ_t d_t·r̄ / T of the expected reward, starting
  from the initial state (Cesàro, because gait cycles make the chain periodic);
  unsafe states restart from the initial state, as the learner does;
* the *central cycle*: from the state the chain visits most, follow the most
  likely successor until a state repeats.

Comparing the learned policy's rate with the rate of the value-iteration policy
on the same model gives the "ratio to the best cycle" the issue asks for.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from dedsctl.learning.model import TransitionModel
from dedsctl.learning.value_iteration import RewardFn


@dataclass(frozen=True)
class PolicyChain:
    """The policy's Markov chain on the model and its long-run behaviour from ``start``."""

    states: list[str]
    occupancy: dict[str, float]  # long-run fraction of steps spent in each state
    rate: float  # long-run expected reward per step
    unknown_mass: float  # fraction of steps in states whose policy action was never tried


def policy_chain(
    model: TransitionModel,
    policy: Mapping[str, str],
    start: str,
    reward: RewardFn | None = None,
    *,
    is_terminal: Callable[[str], bool] | None = None,
    horizon: int = 20_000,
) -> PolicyChain:
    """Long-run occupancy and reward rate of ``policy`` from ``start`` on the model.

    A state whose policy action was never tried has no known successor: it is
    treated as absorbing with reward 0 and its mass is reported as ``unknown_mass``.
    """
    rfn = reward or model.mean_reward
    terminal = is_terminal or (lambda _s: False)
    states = sorted(model.states() | {start})
    idx = {s: i for i, s in enumerate(states)}
    n = len(states)
    P = np.zeros((n, n))
    r = np.zeros(n)
    unknown = np.zeros(n, dtype=bool)
    for s in states:
        i = idx[s]
        if terminal(s):
            P[i, idx[start]] = 1.0  # a fall ends the episode; the learner resets
            continue
        a = policy.get(s)
        ph = model.p_hat(s, a) if a is not None else {}
        if not ph:
            P[i, i] = 1.0
            unknown[i] = True
            continue
        for y, p in ph.items():
            P[i, idx[y]] += p
            r[i] += p * rfn(s, a, y)
    d = np.zeros(n)
    d[idx[start]] = 1.0
    acc = np.zeros(n)
    for _ in range(horizon):
        acc += d
        d = d @ P
    occ = acc / horizon
    return PolicyChain(
        states=states,
        occupancy={s: float(occ[idx[s]]) for s in states},
        rate=float(occ @ r),
        unknown_mass=float(occ[unknown].sum()),
    )


@dataclass(frozen=True)
class Cycle:
    """A cycle x0 → x1 → … → x0 of most likely successors under the policy."""

    states: list[str]
    actions: list[str]
    probabilities: list[float]  # p̂(x_i, π(x_i), x_{i+1})
    rewards: list[float]  # mean reward of each transition

    @property
    def min_probability(self) -> float:
        return min(self.probabilities) if self.probabilities else 0.0

    @property
    def rate(self) -> float:
        return float(np.mean(self.rewards)) if self.rewards else 0.0


def central_cycle(
    model: TransitionModel,
    policy: Mapping[str, str],
    start: str,
    reward: RewardFn | None = None,
    *,
    is_terminal: Callable[[str], bool] | None = None,
) -> Cycle | None:
    """The cycle the policy's most likely transitions settle into (None if there is none)."""
    rfn = reward or model.mean_reward
    chain = policy_chain(model, policy, start, rfn, is_terminal=is_terminal, horizon=2000)
    x = max(chain.occupancy, key=lambda s: (chain.occupancy[s], s))
    path: list[str] = []
    seen: dict[str, int] = {}
    while x not in seen:
        seen[x] = len(path)
        path.append(x)
        a = policy.get(x)
        ph = model.p_hat(x, a) if a is not None else {}
        if not ph:
            return None
        x = max(ph, key=lambda y: (ph[y], y))
    cyc = path[seen[x] :]
    acts, probs, rews = [], [], []
    for i, s in enumerate(cyc):
        t = cyc[(i + 1) % len(cyc)]
        a = policy[s]
        acts.append(a)
        probs.append(model.p_hat(s, a)[t])
        rews.append(rfn(s, a, t))
    return Cycle(cyc, acts, probs, rews)
