"""The supervisor fixpoint as small named steps over whole state sets (any engine of engine.py).

The greatest Z ⊆ domain ∧ safety such that every state of Z has an enabled action
(:func:`safe_step`) and, with ``marked``, reaches a marked state of Z through enabled
actions (:func:`reach_marked`, the inner least fixpoint).  An action of a group g is
enabled at x w.r.t. Z iff x ∈ Z, g's guard holds at x, and x ∈ pre_g(Z) =
∀E_g.((domain ∧ post_g) → Z) (:func:`controllable_pre`).

What keeps it fast on dense specs (the mechanism, not a tuning):

* **Shared quantification.**  ∀(E' ∪ F).S = ∀F.∀E'.S, so the predecessor for effect E is
  quantified from the one already computed for the largest E' ⊂ E with the same outcome
  restriction; the "may reach" terms likewise, each one relational product from its parent's.
* **Dominance.**  If E' ⊆ E and g' has a subset of g's guarded laws (and the same outcome
  restriction), g' is enabled wherever g is; the safe step needs only the minimal groups.
* **Don't-cares.**  The reachability only looks at R inside cubes where pre(Z) holds, which lie
  in Z; it carries R ∨ ¬Z, the smaller diagram on dense specs (:func:`reach_marked`).
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field

from dedsctl.synthesis.controllers import Group
from dedsctl.synthesis.engine import StateSet, StateSets

Key = tuple[int, Hashable]  # (effect mask, outcome restriction's name): what pre(Z) depends on


@dataclass(frozen=True)
class Removal:
    """States pruned by the fixpoint beyond the constraints: in which round, and why."""

    round: int
    reason: str  # "no-action" or "cannot-reach-marked"
    states: StateSet


@dataclass
class Fixpoint:
    """The supervisor's states, the predecessors computed on them, and the pruning record."""

    admissible: StateSet
    pre: dict[Key, StateSet]
    removed: list[Removal] = field(default_factory=list)
    rounds: int = 0


def key_of(group: Group) -> Key:
    return (group.effect, group.post)


def guard_of(space: StateSets, guard_sets: Mapping[str, StateSet], group: Group) -> StateSet | None:
    """Where all the group's guarded laws may start (None: the group has no guard)."""
    out = None
    for law in sorted(group.guarded_laws):
        out = guard_sets[law] if out is None else out & guard_sets[law]
    return out


def minimal_groups(groups: Sequence[Group]) -> list[Group]:
    """The groups no other group dominates (smaller effect, fewer guards, same outcome restriction)."""
    order = sorted(groups, key=lambda g: (g.effect.bit_count(), len(g.guarded_laws)))
    out: list[Group] = []
    for g in order:
        if not any(m.post == g.post and m.effect & ~g.effect == 0 and m.guarded_laws <= g.guarded_laws
                   for m in out):
            out.append(g)
    return out


Schedule = list[tuple[Key, Key | None]]


def schedule(keys: Iterable[Key]) -> Schedule:
    """Each key after its parent: the largest proper subset of its effect among the keys (same post).

    Quantifying over E from the parent's result leaves only E minus the parent's effect to do,
    on a set that no longer depends on the parent's variables.  Static: computed once.
    """
    done: list[Key] = []
    out: Schedule = []
    for key in sorted(set(keys), key=lambda k: (k[0].bit_count(), k[0])):
        parent = next(
            (d for d in reversed(done) if d[1] == key[1] and d[0] & ~key[0] == 0 and d != key), None
        )
        out.append((key, parent))
        done.append(key)
    return out


def _quantified(
    space: StateSets, sched: Schedule, base: Mapping[Hashable, StateSet], quantify
) -> dict[Key, StateSet]:
    done: dict[Key, StateSet] = {}
    for key, parent in sched:
        if parent is None:
            done[key] = quantify(base[key[1]], key[0])
        else:
            done[key] = quantify(done[parent], key[0] & ~parent[0])
    return done


def _outcome_sets(domain: StateSet, posts: Mapping[Hashable, StateSet], names: Iterable[Hashable]) -> dict:
    return {p: domain if p is None else domain & posts[p] for p in set(names)}


def controllable_pre(space: StateSets, domain: StateSet, z: StateSet, sched: Schedule,
                     posts: Mapping[Hashable, StateSet]) -> dict[Key, StateSet]:
    """pre(Z) = ∀E.((domain ∧ post) → Z) per (effect, post): where every outcome lies in Z."""
    outcomes = _outcome_sets(domain, posts, (k[1] for k, _ in sched))
    stay = {p: ~o | z for p, o in outcomes.items()}
    return _quantified(space, sched, stay, space.forall)


def disjunction(space: StateSets, sets: Sequence[StateSet]) -> StateSet:
    """The union of ``sets``, pairwise in a balanced tree: operands stay of like size,
    unlike a running union."""
    sets = list(sets)
    if not sets:
        return space.const(False)
    while len(sets) > 1:
        sets = [sets[i] | sets[i + 1] if i + 1 < len(sets) else sets[i] for i in range(0, len(sets), 2)]
    return sets[0]


def enabled_somewhere(space: StateSets, groups: Sequence[Group], guards: Mapping[Group, StateSet | None],
                      sets: Mapping[Key, StateSet]) -> StateSet:
    """∨_g guard_g ∧ sets[key(g)], with the disjunction taken per guard first."""
    by_laws: dict[frozenset[str], tuple[StateSet | None, StateSet]] = {}
    for g in groups:
        s = sets[key_of(g)]
        gd, prev = by_laws.get(g.guarded_laws, (guards[g], None))
        by_laws[g.guarded_laws] = (gd, s if prev is None else prev | s)
    acc = space.const(False)
    for gd, s in by_laws.values():
        acc = acc | (s if gd is None else s & gd)
    return acc


def safe_step(
    space: StateSets,
    z: StateSet,
    minimal: Sequence[Group],
    guards: Mapping[Group, StateSet | None],
    pre: Mapping[Key, StateSet],
) -> StateSet:
    """The states of Z with at least one enabled action (only minimal groups need asking)."""
    return z & enabled_somewhere(space, minimal, guards, pre)


def _key_guards(space: StateSets, groups: Sequence[Group],
                guards: Mapping[Group, StateSet | None]) -> dict[Key, StateSet | None]:
    """Per key, where some group with that key may start (None: everywhere)."""
    out: dict[Key, StateSet | None] = {}
    for g in groups:
        k, gd = key_of(g), guards[g]
        if k in out and out[k] is None:
            continue
        out[k] = (
            None if gd is None or (k in out and out[k] is None) else (gd if k not in out else out[k] | gd)
        )
    return out


def _families(sched: Schedule) -> list[Schedule]:
    """The schedule cut into trees, one per key without a parent, each in schedule order."""
    root: dict[Key, Key] = {}
    trees: dict[Key, Schedule] = {}
    for key, parent in sched:
        root[key] = key if parent is None else root[parent]
        trees.setdefault(root[key], []).append((key, parent))
    return list(trees.values())


def reach_marked(space: StateSets, domain: StateSet, z: StateSet, marked: StateSet,
                 key_guard: Mapping[Key, StateSet | None], pre: Mapping[Key, StateSet], sched: Schedule,
                 posts: Mapping[Hashable, StateSet]) -> StateSet:
    """The least R ⊇ Z ∧ marked closed under "some enabled action may end in R", within Z.

    Per key, pre(Z) does not depend on the effect's variables, so its term pre ∧ ∃E.(outcomes ∧ R)
    is one relational product ∃F.(pre ∧ H) from the parent's term H = pre' ∧ ∃E'.(outcomes ∧ R),
    F = E minus E': a parent has the same outcome restriction and a smaller effect, so pre ⊆ pre'
    and H only drops what pre drops anyway (a root's H is outcomes ∧ R).  Conjoining pre inside
    each quantification keeps every H as small as its term (not the whole ∃E'.R).
    R grows after each family of keys sharing a root (chaotic iteration reaches the same least
    fixpoint in fewer sweeps), and the whole of R is the target, not the last frontier: the
    frontiers of a breadth-first search are ragged sets with far larger diagrams.  A family whose
    last look saw the R of now has nothing to add, so it is skipped; the fixpoint is reached when
    every family has seen the current R (no extra sweep to confirm it).

    R is carried as Q = R ∨ ¬Z.  Where pre(Z) holds every outcome lies in Z, and there Q and R
    agree, so every term pre ∧ ∃E.(outcomes ∧ Q) is the term computed on R, exactly; Q's
    diagram is what the quantifiers walk, and on dense specs it is the smaller one (dense-40
    seeds 11, 14, 33: 35-45 % less CPU).  Q also absorbs each term without intersecting it with Z
    (a term's states outside Z are in ¬Z already); R = Q ∧ Z at the end.
    """
    families = _families(sched)
    parents = {p for _, p in sched if p is not None}
    outcomes = _outcome_sets(domain, posts, (k[1] for k, _ in sched))
    reach = marked | ~z  # Q = R ∨ ¬Z (see above) for R = Z ∧ marked
    version = 0  # how often R has grown (a count, not the old sets: those would stay alive)
    seen = [-1] * len(families)
    while families:
        for i, family in enumerate(families):
            if seen[i] == version:
                if all(v == version for v in seen):
                    return reach & z
                continue
            seen[i] = version
            h: dict[Key, StateSet] = {}
            terms = []
            for key, parent in family:
                src = outcomes[key[1]] & reach if parent is None else h[parent]
                free = key[0] if parent is None else key[0] & ~parent[0]
                term = space.and_exists(pre[key], src, free)
                if key in parents:
                    h[key] = term
                gd = key_guard[key]
                terms.append(term if gd is None else term & gd)
            grown = reach | disjunction(space, terms)
            if not space.equal(grown, reach):
                reach, version = grown, version + 1  # this family too looks again: at what it added
    return reach & z


def unchanged_within(space: StateSets, z: StateSet, pre: Mapping[Key, StateSet], last: Mapping[Key, StateSet],
                     key_guard: Mapping[Key, StateSet | None]) -> bool:
    """Whether every key's actions are enabled in the same states of ``z`` as with ``last``.

    Z is the last round's reachable set, so every step of that computation lay inside Z; if
    no action's enabledness changed inside Z either, recomputing it would give Z again.  The
    reachability asks pre(Z) only where some group of the key may start (its guard), so a
    predecessor that changed only where the guard is false changes nothing: comparing
    pre ∧ guard ∧ Z, not pre ∧ Z, is what spares the recomputation when the last round only
    removed states that guarded-off actions could reach.
    """
    for k, p in pre.items():
        gd = key_guard[k]
        care = z if gd is None else z & gd
        if not space.equal(p & care, last[k] & care):
            return False
    return True


def supervisor_fixpoint(space: StateSets, groups: Sequence[Group], guard_sets: Mapping[str, StateSet],
                        domain: StateSet, safe: StateSet, marked: StateSet | None,
                        posts: Mapping[Hashable, StateSet] | None = None) -> Fixpoint:
    """The greatest safe (and, with ``marked``, nonblocking) Z, round by round."""
    posts = dict(posts or {})
    guards = {g: guard_of(space, guard_sets, g) for g in groups}
    key_guard = _key_guards(space, groups, guards)
    minimal = minimal_groups(groups)
    full = schedule(map(key_of, groups))
    sched = full if marked is not None else schedule(map(key_of, minimal))
    z = domain & safe
    removed: list[Removal] = []
    rounds = 0
    last: dict[Key, StateSet] | None = None  # the predecessors the last reachability was computed with
    while True:
        rounds += 1
        pre = controllable_pre(space, domain, z, sched, posts)
        new = safe_step(space, z, minimal, guards, pre)
        if not space.equal(new, z):
            removed.append(Removal(rounds, "no-action", z & ~new))
        if (
            marked is not None
            and space.equal(new, z)
            and last is not None
            and unchanged_within(space, z, pre, last, key_guard)
        ):
            return Fixpoint(z, pre, removed, rounds)  # the reachability would repeat itself step for step
        if marked is not None:
            last = pre
            reach = reach_marked(space, domain, new, marked, key_guard, pre, full, posts)
            if not space.equal(reach, new):
                removed.append(Removal(rounds, "cannot-reach-marked", new & ~reach))
            new = reach
        if space.equal(new, z):
            return Fixpoint(z, pre, removed, rounds)
        z = new
