"""The fixpoint's steps on every engine against a naive enumeration of states, on random sets.

``reach_marked`` carries Q = R ∨ ¬Z and chains each key's term from its parent's term; these
tests check that this is exactly the least fixpoint written the plain way (per state, per key,
per outcome), with outcome restrictions, domain constraints, guards and deep schedules that the
small specs of the other property tests rarely produce.
"""

import itertools

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dedsctl.synthesis.fixpoint import controllable_pre, reach_marked, schedule
from dedsctl.synthesis.stateset import cudd_available, make_state_sets

N = 5
STATES = range(1 << N)
ENGINES = ("bitset", "bdd") + (("cudd",) if cudd_available() else ())

state_sets = st.frozensets(st.sampled_from(list(STATES)))


def set_of(space, members):
    """The engine's set holding exactly ``members`` (a disjunction of minterms)."""
    out = space.const(False)
    for x in members:
        cube = space.const(True)
        for i, p in enumerate(space.predicates):
            lit = space.var(p)
            cube = cube & (lit if x >> (N - 1 - i) & 1 else ~lit)
        out = out | cube
    return out


def cube_of(x, mask):
    """The states agreeing with x outside ``mask``."""
    free = [b for b in range(N) if mask >> b & 1]
    base = x & ~mask
    return [base | sum(1 << b for b, on in zip(free, bits, strict=True) if on)
            for bits in itertools.product((0, 1), repeat=len(free))]


def naive_pre(domain, post, z, mask):
    return {x for x in STATES if all(y in z for y in cube_of(x, mask) if y in domain and y in post)}


def naive_reach(domain, z, marked, keys, posts, guards):
    reach = z & marked
    while True:
        grown = set(reach)
        for key in keys:
            mask, post = key
            outcomes = domain & (posts[post] if post is not None else set(STATES))
            pre = naive_pre(domain, outcomes, z, mask)
            grown |= {x for x in z if x in pre and x in guards[key]
                      and any(y in outcomes and y in reach for y in cube_of(x, mask))}
        if grown == reach:
            return reach
        reach = grown


@st.composite
def problems(draw):
    masks = draw(st.lists(st.integers(1, (1 << N) - 1), min_size=1, max_size=6, unique=True))
    # subsets of drawn masks make deep schedules (a key's parent, grandparent, ...)
    masks += [m & draw(st.integers(0, (1 << N) - 1)) for m in masks[:3]]
    masks = sorted({m for m in masks if m})
    post_names = draw(st.lists(st.sampled_from([None, "a", "b"]), min_size=len(masks), max_size=len(masks)))
    keys = list(dict.fromkeys(zip(masks, post_names, strict=True)))
    posts = {"a": draw(state_sets), "b": draw(state_sets)}
    guards = {k: draw(st.one_of(st.just(frozenset(STATES)), state_sets)) for k in keys}
    return draw(state_sets), draw(state_sets), draw(state_sets), keys, posts, guards


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(problem=problems(), engine=st.sampled_from(ENGINES))
def test_reach_marked_is_the_naive_least_fixpoint(problem, engine):
    domain, z, marked, keys, posts, guards = (set(p) if isinstance(p, frozenset) else p for p in problem)
    space = make_state_sets([f"p{i}" for i in range(N)], engine)
    sets = {name: set_of(space, members) for name, members in posts.items()}
    dom, zz = set_of(space, domain), set_of(space, z)
    sched = schedule(keys)
    pre = controllable_pre(space, dom, zz, sched, sets)
    for mask, post in keys:
        outcomes = domain & (posts[post] if post is not None else set(STATES))
        expected = naive_pre(domain, outcomes, z, mask)
        assert {x for x in STATES if space.contains(pre[(mask, post)], x)} == expected
    key_guard = {k: (None if guards[k] == set(STATES) else set_of(space, guards[k])) for k in keys}
    got = reach_marked(space, dom, zz, set_of(space, marked), key_guard, pre, sched, sets)
    want = naive_reach(domain, z, marked, keys, posts, {k: set(g) for k, g in guards.items()})
    assert {x for x in STATES if space.contains(got, x)} == want


@pytest.mark.parametrize("engine", ENGINES)
def test_reach_marked_with_no_keys_is_z_and_marked(engine):
    space = make_state_sets([f"p{i}" for i in range(N)], engine)
    z, marked = set_of(space, {1, 2, 3, 9}), set_of(space, {2, 9, 30})
    got = reach_marked(space, space.const(True), z, marked, {}, {}, [], {})
    assert {x for x in STATES if space.contains(got, x)} == {2, 9}
