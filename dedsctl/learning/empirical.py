"""The learned empirical model as a Markov decision process, by written rules (docs/verify.md).

One construction serves dedsctl's own exact analysis (:mod:`dedsctl.learning.analysis`) and every
export for a model checker (:mod:`dedsctl.export.mdp`), so Storm and dedsctl judge the same MDP:

* **states**: the predicate states the model saw (as origin or outcome) that are reachable from the
  start state through its choices, sorted; plus one pseudo-state ``fell`` when the run recorded falls;
* **choices**: at a safe state, one per (state, action) pair the run tried -- p̂ is defined only
  there; the probabilities are p̂(x, a, y) and the state-action reward is the mean observed reward
  r̄(x, a) = Σ_y p̂(x, a, y) r̄(x, a, y);
* **unsafe states** (not supervisor states, and ``fell``) **reset**: the learner ends the episode
  there and takes its next step from the start state, so an unsafe state's choices are the start
  state's choices (same actions, successors and rewards).  Reaching it is what ``unsafe`` labels; no
  extra step is counted for the reset, just as the learner counts none;
* a **fall** on (x, a, y) -- the backend said the robot fell although y may read as a safe state --
  moves that share of p̂(x, a, y) to ``fell``;
* a safe state with **no tried action** gets one self-loop with reward 0 (label ``deadlock``), so
  the MDP never deadlocks.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction

from dedsctl.learning.model import TransitionModel
from dedsctl.learning.value_iteration import RewardFn

#: The pseudo-state that collects observed falls.
FELL = "fell"
#: The action name of the self-loop added at a state with no tried action.
NO_ACTION = "none"


@dataclass(frozen=True)
class Choice:
    """One (state, action) choice: successors (state index, probability) and its mean reward.

    Probabilities are exact fractions of counts, so that a model checker working in exact
    arithmetic reads a distribution that sums to exactly 1.
    """

    action: str
    successors: tuple[tuple[int, Fraction], ...]
    reward: float


@dataclass(frozen=True)
class EmpiricalMDP:
    """The MDP of a learned model; states are indices into ``states``."""

    states: tuple[str, ...]
    start: int
    choices: tuple[tuple[Choice, ...], ...]
    unsafe: frozenset[int]
    deadlock: frozenset[int]
    resets: frozenset[int] = frozenset()  # unsafe states that act as the start state
    predicates: tuple[str, ...] = ()
    index: dict[str, int] = field(default_factory=dict, compare=False, repr=False)

    @property
    def n_states(self) -> int:
        return len(self.states)

    @property
    def n_choices(self) -> int:
        return sum(len(c) for c in self.choices)

    @property
    def n_transitions(self) -> int:
        return sum(len(ch.successors) for cs in self.choices for ch in cs)

    def labels(self, i: int) -> list[str]:
        """The labels of state ``i``: ``init``, ``safe`` or ``unsafe``, ``deadlock``."""
        out = ["init"] if i == self.start else []
        out.append("unsafe" if i in self.unsafe else "safe")
        if i in self.deadlock:
            out.append("deadlock")
        return out

    def choice_of(self, i: int, action: str | None) -> Choice | None:
        """The choice of ``action`` at state ``i`` (None if the action was never tried there)."""
        for ch in self.choices[i]:
            if ch.action == action:
                return ch
        return None


def empirical_mdp(
    model: TransitionModel,
    start: str,
    *,
    is_unsafe: Callable[[str], bool] | None = None,
    reward: RewardFn | None = None,
    allowed: Callable[[str], Sequence[str]] | None = None,
    falls: Mapping[tuple[str, str, str], int] | None = None,
    reset_on_violation: bool = True,
) -> EmpiricalMDP:
    """The MDP of ``model`` from ``start`` by the rules of this module.

    ``is_unsafe(x)``: x is not a supervisor state (default: none is unsafe); ``reward(x, a, y)``: the
    per-transition reward (default: the model's mean observed reward); ``allowed(x)``: restrict the
    choices at x (e.g. to the supervisor's actions); ``falls[(x, a, y)]``: how many observations of
    the triple were falls; ``reset_on_violation=False`` keeps an unsafe, non-fall state's own tried
    actions, as a learner configured so does (falls always reset).
    """
    rfn = reward or model.mean_reward
    unsafe_fn = is_unsafe or (lambda _s: False)
    falls = {k: v for k, v in (falls or {}).items() if v > 0}
    names = sorted(model.states() | {start})
    if falls:
        names.append(FELL)
    index = {s: i for i, s in enumerate(names)}
    unsafe = frozenset(index[s] for s in names if s == FELL or unsafe_fn(s))
    if index[start] in unsafe:
        raise ValueError(f"the start state {start} is unsafe")
    tried: dict[str, list[str]] = {}
    for x, a in model.pairs():
        tried.setdefault(x, []).append(a)

    def own_choices(x: str) -> list[Choice]:
        acts = sorted(tried.get(x, ()))
        if allowed is not None:
            ok = set(allowed(x))
            acts = [a for a in acts if a in ok]
        out = []
        for a in acts:
            ph = model.p_hat(x, a)
            n = model.count(x, a)
            succ: dict[int, Fraction] = {}
            fell = 0
            for y in ph:
                c = model.count(x, a, y)
                f = min(falls.get((x, a, y), 0), c)
                fell += f
                if c > f:
                    succ[index[y]] = Fraction(c - f, n)
            if fell:
                succ[index[FELL]] = Fraction(fell, n)
            r = sum(p * rfn(x, a, y) for y, p in ph.items())
            out.append(Choice(a, tuple(sorted(succ.items())), float(r)))
        return out

    start_choices = own_choices(start) or [Choice(NO_ACTION, ((index[start], Fraction(1)),), 0.0)]
    choices: list[tuple[Choice, ...]] = []
    deadlock: set[int] = set()
    resets: set[int] = set()
    for i, s in enumerate(names):
        if i in unsafe and (reset_on_violation or s == FELL):
            choices.append(tuple(start_choices))
            resets.add(i)
            continue
        own = start_choices if s == start else own_choices(s)
        if not own or own[0].action == NO_ACTION:
            own = [Choice(NO_ACTION, ((i, Fraction(1)),), 0.0)]
            deadlock.add(i)
        choices.append(tuple(own))
    return _reachable(names, index[start], choices, unsafe, deadlock, resets, tuple(model.predicates))


def _reachable(
    names: list[str],
    start: int,
    choices: list[tuple[Choice, ...]],
    unsafe: frozenset[int],
    deadlock: set[int],
    resets: set[int],
    predicates: tuple[str, ...],
) -> EmpiricalMDP:
    """Keep the states reachable from the start state (every analysis starts there), re-indexed."""
    seen = {start}
    queued = [start]
    while queued:
        i = queued.pop()
        for ch in choices[i]:
            for j, _p in ch.successors:
                if j not in seen:
                    seen.add(j)
                    queued.append(j)
    keep = sorted(seen)
    new = {old: k for k, old in enumerate(keep)}

    def remap(ch: Choice) -> Choice:
        return Choice(ch.action, tuple((new[j], p) for j, p in ch.successors), ch.reward)

    kept = tuple(names[i] for i in keep)
    return EmpiricalMDP(
        states=kept,
        start=new[start],
        choices=tuple(tuple(remap(c) for c in choices[i]) for i in keep),
        unsafe=frozenset(new[i] for i in unsafe if i in new),
        deadlock=frozenset(new[i] for i in deadlock if i in new),
        resets=frozenset(new[i] for i in resets if i in new),
        predicates=predicates,
        index={s: k for k, s in enumerate(kept)},
    )


def policy_choices(mdp: EmpiricalMDP, policy: Mapping[str, str]) -> list[Choice]:
    """The choice the policy takes at each state of ``mdp``.

    At an unsafe (reset) state the policy acts as at the start state.  A policy action never tried
    (or no action at all) is absorbing with reward 0: a self-loop -- the model knows nothing more.
    """
    start_name = mdp.states[mdp.start]
    out = []
    for i, s in enumerate(mdp.states):
        act = policy.get(start_name if i in mdp.resets else s)
        ch = mdp.choice_of(i, act)
        if ch is None and mdp.choices[i][0].action == NO_ACTION:
            ch = mdp.choices[i][0]
        out.append(ch if ch is not None else Choice(act or NO_ACTION, ((i, Fraction(1)),), 0.0))
    return out


def fall_counts(records: Sequence[Mapping[str, object]]) -> dict[tuple[str, str, str], int]:
    """How many step records of each (state, action, next state) triple were falls."""
    out: dict[tuple[str, str, str], int] = {}
    for r in records:
        if r.get("fell"):
            key = (str(r["state"]), str(r["action"]), str(r["next_state"]))
            out[key] = out.get(key, 0) + 1
    return out


def run_mdp(
    model: TransitionModel,
    start: str,
    is_safe: Callable[[str], bool],
    allowed: Callable[[str], Sequence[str]] | None = None,
    records: Sequence[Mapping[str, object]] = (),
) -> EmpiricalMDP:
    """The MDP of a learning run: unsafe = not a supervisor state; falls taken from the step records.

    The run summary (:mod:`dedsctl.learning.metrics`), ``dedsctl verify`` and ``dedsctl export`` all
    build a run's MDP here, so their figures are of the same MDP.
    """
    return empirical_mdp(
        model, start, is_unsafe=lambda s: not is_safe(s), allowed=allowed, falls=fall_counts(records)
    )
