"""What a stage run's metrics.json says of its training episodes: the greedy chain and the MMI's payments.

Plain functions of the recorded steps (:class:`~dedsctl.learning.episodic.EpisodeRecord` and their step
dicts), apart from the run itself (:mod:`dedsctl.learning.stage`), so that they can be read and tested
alone.  (The quadruped's long-run chain of a policy on its empirical MDP is
:func:`dedsctl.learning.analysis.chain_of`, another thing.)
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from typing import Any


def policy_chain(policy: Mapping[str, str], steps: list[dict[str, Any]], start: str, goal_index: int,
             limit: int = 20) -> list[dict[str, Any]]:
    """The greedy policy's chain of actions from ``start``.

    Each link is the state, its greedy action and the most frequent next state training observed
    after it, a self-loop (the action failed and is retried: ``retried`` counts how often) set
    aside; the chain ends at the goal (1), at a state without policy or never left, or on a cycle.
    """
    nexts: dict[tuple[str, str], Counter[str]] = {}
    for s in steps:
        nexts.setdefault((s["state"], s["action"]), Counter())[s["next"]] += 1
    chain: list[dict[str, Any]] = []
    seen = set()
    state = start
    while len(chain) < limit and state[goal_index] != "1" and state in policy and state not in seen:
        seen.add(state)
        action = policy[state]
        counts = nexts.get((state, action), Counter())
        moves = [(n, y) for y, n in counts.most_common() if y != state]
        nxt = moves[0][1] if moves else None
        chain.append({"state": state, "action": action, "next": nxt, "retried": counts.get(state, 0)})
        if nxt is None:
            break
        state = nxt
    return chain


def _value(r: Any) -> str:
    return f"{float(r):g}"


def mmi_rewards(episodes: list[Any]) -> dict[str, Any]:
    """The level's reward per episode and in all; how often each value was paid -- per step (this
    level's reward) and per MMI event (eq. 3's |C|, at any depth: inside programs too)."""
    per = [float(e.reward) for e in episodes]
    steps: Counter[str] = Counter()
    events: Counter[str] = Counter()
    for e in episodes:
        for s in e.steps:
            if s.get("reward"):
                steps[_value(s["reward"])] += 1
            for ev in s.get("events") or ():
                if ev.get("reward"):
                    events[_value(ev["reward"])] += 1
    return {"total": sum(per), "per_episode": per, "paid_steps_by_value": dict(sorted(steps.items())),
            "paid_events_by_value": dict(sorted(events.items()))}
