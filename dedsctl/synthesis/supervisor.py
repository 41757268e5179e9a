"""The maximally permissive safe (optionally nonblocking) supervisor, on whole state sets.

Semantics (docs/semantics.md states them for users):

* An action (composite) with effect set E at state x may end in any state y that
  agrees with x outside E and satisfies the domain constraints (its *outcomes*,
  uncontrollable events).
* An action is *enabled* at x w.r.t. a state set Z iff x ∈ Z, the guards of all its
  constituents' laws hold at x, and all its outcomes lie in Z.
* The supervisor is the greatest Z ⊆ domain ∧ safety in which every state has an
  enabled action -- and, when the spec has ``marked``, from which every state can
  reach a marked state of Z through enabled actions and possible outcomes (the
  nested fixpoint of supremal controllable nonblocking synthesis).

Composites are handled per :class:`~dedsctl.synthesis.controllers.Group`: all
members of a group are enabled in the same states, so one cube quantifier per
distinct effect set decides them all.  No (state, action, outcome) triple is ever
listed here; :mod:`dedsctl.synthesis.automaton` does that only on request.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from dedsctl.errors import Position, UserError
from dedsctl.spec.model import Spec
from dedsctl.synthesis.controllers import (
    Composite,
    ControlBasis,
    Group,
    build_control_basis,
    group_composites,
)
from dedsctl.synthesis.stateset import StateSpace


@dataclass
class _Removal:
    round: int
    reason: str  # "no-action" or "cannot-reach-marked"


@dataclass
class Supervisor:
    """The result of synthesis: the supervisor state set and how to query it."""

    spec: Spec
    basis: ControlBasis
    space: StateSpace
    groups: list[Group]
    domain: np.ndarray  # states satisfying every domain constraint
    safe: np.ndarray  # states satisfying every safety constraint
    admissible: np.ndarray  # the supervisor's states
    guard_sets: dict[str, np.ndarray]
    good: dict[int, np.ndarray]  # effect mask -> per-cube "all outcomes stay admissible"
    removed: dict[int, _Removal] = field(default_factory=dict)
    rounds: int = 0
    seconds: float = 0.0

    # --- basic queries ---------------------------------------------------------------------------
    @property
    def predicates(self) -> tuple[str, ...]:
        return self.space.predicates

    @cached_property
    def states(self) -> list[str]:
        return self.space.members(self.admissible)

    def is_admissible(self, state: str) -> bool:
        return bool(self.admissible[self.space.index(state)])

    def composites(self) -> Iterator[Composite]:
        """All concurrent controllers of the spec (e.g. for an unsupervised run)."""
        return self.basis.composites()

    def group_of(self, composite: Composite) -> Group:
        key = (self.basis.effect_of(composite), frozenset(c.law for c in composite.controllers) & frozenset(self.guard_sets))
        return self._group_index[key]

    @cached_property
    def _group_index(self) -> dict[tuple[int, frozenset[str]], Group]:
        return {(g.effect, g.guarded_laws): g for g in self.groups}

    def _guard(self, group: Group) -> np.ndarray:
        out = self.space.const(True)
        for law in group.guarded_laws:
            out &= self.guard_sets[law]
        return out

    def enabled_set(self, group: Group) -> np.ndarray:
        """The supervisor states where the group's composites are enabled (flat)."""
        return self.admissible & self._guard(group) & self.space.broadcast(self.good[group.effect])

    def _cube_index(self, x: int, effect: int) -> tuple[int, ...]:
        n = self.space.n
        return tuple(0 if effect >> (n - 1 - i) & 1 else (x >> (n - 1 - i)) & 1 for i in range(n))

    def _enabled_at(self, group: Group, x: int) -> bool:
        if not self.admissible[x]:
            return False
        if not all(self.guard_sets[law][x] for law in group.guarded_laws):
            return False
        return bool(self.good[group.effect][self._cube_index(x, group.effect)])

    @cached_property
    def _members(self) -> dict[tuple[int, frozenset[str]], list[Composite]]:
        out: dict[tuple[int, frozenset[str]], list[Composite]] = {}
        guarded = frozenset(self.guard_sets)
        for comp in self.basis.composites():
            key = (self.basis.effect_of(comp), frozenset(c.law for c in comp.controllers) & guarded)
            out.setdefault(key, []).append(comp)
        return out

    def members(self, group: Group) -> list[Composite]:
        """The composites of a group (enumerated once, on first use)."""
        return self._members[(group.effect, group.guarded_laws)]

    def enabled_groups(self, state: str) -> list[Group]:
        x = self.space.index(state)
        return [g for g in self.groups if self._enabled_at(g, x)]

    def enabled(self, state: str) -> list[Composite]:
        """The supervisor-enabled actions at ``state`` (empty outside the supervisor)."""
        return [c for g in self.enabled_groups(state) for c in self.members(g)]

    def is_enabled(self, state: str, composite: Composite) -> bool:
        return self._enabled_at(self.group_of(composite), self.space.index(state))

    def outcome_indices(self, x: int, effect: int) -> list[int]:
        free = [1 << (self.space.n - 1 - i) for i in self.space.axes(effect)]
        base = x & ~effect
        out = []
        for k in range(1 << len(free)):
            y = base
            for j, b in enumerate(free):
                if k >> j & 1:
                    y |= b
            if self.domain[y]:
                out.append(y)
        return sorted(out)

    def outcomes(self, state: str, composite: Composite) -> list[str]:
        """The states ``composite`` may end in from ``state`` (domain-feasible)."""
        x = self.space.index(state)
        return [self.space.state(y) for y in self.outcome_indices(x, self.basis.effect_of(composite))]

    # --- figures ---------------------------------------------------------------------------------
    @cached_property
    def figures(self) -> dict[str, int | float]:
        """The paper's figures, exact, computed per group on state sets."""
        sp = self.space
        safe_controllers = 0
        actions = 0
        transitions = 0
        count_cache: dict[int, np.ndarray] = {}
        for g in self.groups:
            en = self.enabled_set(g)
            k = int(en.sum())
            if k == 0:
                continue
            safe_controllers += g.count
            actions += g.count * k
            if g.effect not in count_cache:
                count_cache[g.effect] = sp.count(self.domain, g.effect)
            per_state = np.broadcast_to(count_cache[g.effect], sp.shape).reshape(sp.size)
            transitions += g.count * int(per_state[en].sum())
        n_states = int(self.admissible.sum())
        return {
            "predicates": sp.n,
            "controllers": len(self.basis.controllers),
            "concurrent_controllers": self.basis.concurrent_count(),
            "safe_controllers": safe_controllers,
            "predicate_states": sp.size,
            "admissible_states": n_states,
            "actions": actions,
            "transitions": transitions,
            "mean_actions_per_state": actions / n_states if n_states else 0.0,
            "mean_outcomes_per_action": transitions / actions if actions else 0.0,
            "groups": len(self.groups),
            "rounds": self.rounds,
            "seconds": self.seconds,
        }

    # --- explanations ----------------------------------------------------------------------------
    def why_excluded(self, state: str) -> str | None:
        """Why ``state`` is not a supervisor state (``None`` if it is one)."""
        x = self.space.index(state)
        if self.admissible[x]:
            return None
        val = self.space.valuation(state)
        for name, e in self.spec.domain.items():
            if not e.holds(val):
                return f"{state} cannot occur: domain constraint {name!r} ({e}) is false there"
        for name, e in self.spec.safety.items():
            if not e.holds(val):
                return f"{state} is unsafe: safety constraint {name!r} ({e}) is false there"
        r = self.removed.get(x)
        if r is not None and r.reason == "cannot-reach-marked":
            return f"{state} is blocking: no enabled actions lead to a marked state ({self.spec.marked}) (pruned in round {r.round})"
        rnd = f" (pruned in round {r.round})" if r else ""
        return f"{state} has no safe action: every action may end outside the supervisor or is not allowed by its guard{rnd}"

    def why_disabled(self, state: str, composite: Composite) -> str | None:
        """Why ``composite`` is not enabled at ``state`` (``None`` if it is)."""
        excluded = self.why_excluded(state)
        if excluded:
            return f"{composite.name} is not offered: {excluded}"
        x = self.space.index(state)
        val = self.space.valuation(state)
        for c in composite.controllers:
            guard = self.spec.guards.get(c.law)
            if guard is not None and not guard.holds(val):
                return f"{composite.name} is disabled at {state}: the guard of law {c.law!r} ({guard}) is false"
        for y in self.outcome_indices(x, self.basis.effect_of(composite)):
            if not self.admissible[y]:
                ys = self.space.state(y)
                return f"{composite.name} is disabled at {state}: it may end in {ys}, and {self.why_excluded(ys)}"
        return None


def _enabled_union(space: StateSpace, group_guards: list[tuple[Group, np.ndarray | None]],
                   good: dict[int, np.ndarray], z: np.ndarray,
                   extra: dict[int, np.ndarray] | None = None) -> np.ndarray:
    """States of ``z`` where some group is enabled (and, with ``extra``, meets it in some outcome)."""
    acc = space.const(False)
    for g, gd in group_guards:
        cube = good[g.effect] if extra is None else good[g.effect] & extra[g.effect]
        en = space.broadcast(cube)
        acc |= en if gd is None else (en & gd)
    return acc & z


def synthesize(spec: Spec) -> Supervisor:
    """Compute the supervisor of ``spec``; raise UserError if it is empty."""
    t0 = time.perf_counter()
    basis = build_control_basis(spec)
    space = StateSpace(basis.predicates)
    guarded = sorted(spec.guards)
    guard_sets = {law: space.evaluate(spec.guards[law]) for law in guarded}
    groups = group_composites(basis, guarded)
    domain = space.all_of(list(spec.domain.values()))
    safe = space.all_of(list(spec.safety.values()))
    marked = space.evaluate(spec.marked_expr) if spec.marked_expr is not None else None
    effects = sorted({g.effect for g in groups})

    def guard(g: Group) -> np.ndarray | None:
        if not g.guarded_laws:
            return None
        out = space.const(True)
        for law in g.guarded_laws:
            out &= guard_sets[law]
        return out

    group_guards = [(g, guard(g)) for g in groups]
    z = domain & safe
    removed: dict[int, _Removal] = {}
    rounds = 0
    while True:
        rounds += 1
        stay = ~domain | z  # an outcome y is fine iff it cannot occur or lies in z
        good = {e: space.forall(stay, e) for e in effects}

        has_action = _enabled_union(space, group_guards, good, z)
        new = z & has_action
        for x in np.flatnonzero(z & ~has_action):
            removed[int(x)] = _Removal(rounds, "no-action")
        if marked is not None:
            reach = new & marked
            while True:
                hit = {e: space.exists(domain & reach, e) for e in effects}
                grown = reach | (new & _enabled_union(space, group_guards, good, z, hit))
                if np.array_equal(grown, reach):
                    break
                reach = grown
            for x in np.flatnonzero(new & ~reach):
                removed[int(x)] = _Removal(rounds, "cannot-reach-marked")
            new = reach
        if np.array_equal(new, z):
            break
        z = new
    sup = Supervisor(
        spec=spec,
        basis=basis,
        space=space,
        groups=groups,
        domain=domain,
        safe=safe,
        admissible=z,
        guard_sets=guard_sets,
        good=good,
        removed=removed,
        rounds=rounds,
    )
    sup.seconds = time.perf_counter() - t0
    if not z.any():
        raise UserError(
            f"the supervisor of spec {spec.name!r} is empty: no state satisfies the constraints with a safe action "
            "(try `dedsctl explain` on a state)",
            Position(spec.source),
        )
    return sup
