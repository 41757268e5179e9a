"""Random small specs: every figure equals an independent brute-force enumeration; invariants hold."""

import pytest
from bruteforce import brute_force
from hypothesis import HealthCheck, given, settings
from strategies import small_specs

from dedsctl.errors import UserError
from dedsctl.spec import spec_from_data
from dedsctl.synthesis import synthesize
from dedsctl.synthesis.automaton import build_automaton

KEYS = ["controllers", "concurrent_controllers", "safe_controllers", "predicate_states", "admissible_states",
        "actions", "transitions"]


def _synth(data, engine="auto"):
    try:
        return synthesize(spec_from_data(data), engine=engine)
    except UserError as err:
        assert "empty" in str(err)
        return None


@pytest.mark.parametrize("engine", ["bitset", "bdd", "cudd"])
@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=small_specs())
def test_figures_match_brute_force(engine, data):
    sup = _synth(data, engine)
    brute = brute_force(data)
    if sup is None:
        assert brute.admissible == set()
        return
    assert {k: sup.figures[k] for k in KEYS} == brute.figures
    assert set(sup.states) == brute.admissible
    index = {c: i for i, c in enumerate(sup.basis.controllers)}
    for x in sup.states:
        ours = {tuple(index[c] for c in comp.controllers) for comp in sup.enabled(x)}
        theirs = {tuple(ch) for ch in brute.enabled[x]}
        # the brute force lists chains in written order over its own controller list: compare by names
        ours_named = {tuple(sup.basis.controllers[i].name for i in ch) for ch in ours}
        theirs_named = {tuple(brute.plant.name(i) for i in ch) for ch in theirs}
        assert ours_named == theirs_named


@settings(max_examples=100, deadline=None)
@given(small_specs())
def test_enabled_outcomes_stay_in_the_supervisor_and_it_is_maximal(data):
    sup = _synth(data)
    if sup is None:
        return
    adm = set(sup.states)
    a = build_automaton(sup)
    for acts in a.actions.values():
        assert acts, "every supervisor state has an enabled action"
        for act in acts:
            assert set(act.outcomes) <= adm
    goal = sup.spec.marked_expr
    sp = sup.space
    if goal is not None:  # nonblocking: from every state some path of enabled actions reaches a marked state
        reach = {x for x in adm if goal.holds(sp.valuation(x))}
        grew = True
        while grew:
            grew = False
            for x, acts in a.actions.items():
                if x not in reach and any(set(act.outcomes) & reach for act in acts):
                    reach.add(x)
                    grew = True
        assert reach == adm, sorted(adm - reach)
    # maximality: no excluded feasible safe state could be added back -- it would need an action whose
    # outcomes stay inside, and (nonblocking) that is marked itself or can lead into the supervisor
    for x in sp.members(sup.domain & sup.safe & ~sup.admissible):
        bigger = set(adm) | {x}
        val = sp.valuation(x)
        ok = False
        for comp in sup.composites():
            if any(sup.spec.guards.get(c.law) is not None and not sup.spec.guards[c.law].holds(val)
                   for c in comp.controllers):
                continue
            outs = set(sup.outcomes(x, comp))
            if outs <= bigger and (goal is None or goal.holds(val) or outs & adm):
                ok = True
                break
        assert not ok, f"{x} could be added back"


@pytest.mark.parametrize("depth", [1, 2, 3])
def test_group_counts_equal_listing(quadruped, quadruped_path, depth):

    from dedsctl.spec import load_spec
    from dedsctl.synthesis.controllers import build_control_basis, group_composites

    spec = load_spec(quadruped_path).model_copy(update={"concurrency": depth})
    basis = build_control_basis(spec)
    groups = group_composites(basis, [])
    listed: dict[int, int] = {}
    for comp in basis.composites():
        e = basis.effect_of(comp)
        listed[e] = listed.get(e, 0) + 1
    assert {g.effect: g.count for g in groups} == listed
    assert sum(listed.values()) == basis.concurrent_count()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=small_specs(max_predicates=5, four=True))
def test_ending_a_round_on_unchanged_enabledness_gives_the_recomputed_fixpoint(data):
    """The fixpoint stops when pre ∧ guard ∧ Z is unchanged; recomputing reachability anyway
    (the shortcut switched off) must give the same supervisor, state for state and action for action."""
    from dedsctl.synthesis import fixpoint

    fast = _synth(data, "bitset")
    with pytest.MonkeyPatch.context() as m:
        m.setattr(fixpoint, "unchanged_within", lambda *args: False)
        slow = _synth(data, "bitset")
    if fast is None or slow is None:
        assert fast is None and slow is None
        return
    assert set(fast.states) == set(slow.states)
    assert fast.rounds <= slow.rounds
    for x in fast.states:
        assert fast.enabled_groups(x) == slow.enabled_groups(x)


@pytest.mark.parametrize("n, seed", [(6, 8), (8, 1), (10, 12), (12, 6)])
@pytest.mark.parametrize("engine", ["bitset", "cudd"])
def test_dense_specs_where_only_guarded_off_predecessors_change_end_early_and_alike(n, seed, engine):
    """Dense specs (benchmarks/dense.py) on which the last round changed pre(Z) only where the guard
    is false: the round ends without recomputing reachability, and the supervisor is the recomputed one."""
    import sys

    from tests_paths import ROOT

    from dedsctl.synthesis import fixpoint

    if engine == "cudd":
        pytest.importorskip("dd.cudd", reason="the cudd engine needs dd's CUDD binding")
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from dense import dense_spec

    data = dense_spec(n, seed)
    seen: list[tuple[bool, bool]] = []
    check = fixpoint.unchanged_within

    def spy(space, z, pre, last, key_guard):
        unguarded = all(space.equal(pre[k] & z, last[k] & z) for k in pre)
        seen.append((check(space, z, pre, last, key_guard), unguarded))
        return seen[-1][0]

    with pytest.MonkeyPatch.context() as m:
        m.setattr(fixpoint, "unchanged_within", spy)
        fast = _synth(data, engine)
        m.setattr(fixpoint, "unchanged_within", lambda *args: False)
        slow = _synth(data, engine)
    assert (True, False) in seen  # the guard made the difference here
    assert set(fast.states) == set(slow.states)
    assert {k: fast.figures[k] for k in KEYS} == {k: slow.figures[k] for k in KEYS}
    assert fast.groups == slow.groups
    for g, h in zip(fast.groups, slow.groups, strict=True):
        assert fast.space.members(fast.enabled_set(g)) == slow.space.members(slow.enabled_set(h))
