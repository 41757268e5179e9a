"""The quadruped's figures, derived by hand in docs/semantics.md, and the supervisor's structure."""

from dedsctl.synthesis.automaton import build_automaton


def test_paper_figures(quadruped):
    f = quadruped.figures
    assert f["controllers"] == 13
    assert f["concurrent_controllers"] == 1885  # 13 + 13*12 + 13*12*11
    assert f["safe_controllers"] == 157
    assert f["predicate_states"] == 32
    assert f["admissible_states"] == 16
    assert f["actions"] == 952  # 16 conditioning + 39 per true tripod (24 in all)
    assert f["transitions"] == 5648  # 16*2 + 936*6


def test_supervisor_states_are_the_stable_feasible_ones(quadruped):
    expected = set()
    for i in range(32):
        s = format(i, "05b")
        p = [c == "1" for c in s]
        if (p[0] or p[1] or p[2] or p[3]) and not (p[0] and p[2]) and not (p[1] and p[3]):
            expected.add(s)
    assert set(quadruped.states) == expected


def test_moving_a_leg_keeps_only_the_tripod_without_it(quadruped):
    sup = quadruped
    c = sup.basis.find("contact(leg0,leg2,leg3)->leg0")  # the paper's example φ1^{0,2,3}_0
    assert sup.outcomes("10000", c) == ["10000", "10001", "10010", "10011", "11000", "11001"]
    # p1 (legs 1,2,3) is not affected; p3 is forced off by the domain constraint
    assert sup.is_enabled("10000", c)
    assert not sup.is_enabled("01000", c)  # p1 false: the outcome 00000 would be unsafe
    both = sup.basis.find("contact(leg0,leg2,leg3)->leg0 <| contact(leg0,leg1,leg2)->leg2")
    assert all(not sup.is_enabled(s, both) for s in sup.states)  # the paper's inherently unsafe example


def test_enabled_actions_per_state_match_group_counts(quadruped):
    sup = quadruped
    for s in sup.states:
        tripods = sum(s[i] == "1" for i in range(4))
        assert len(sup.enabled(s)) == 1 + 39 * tripods


def test_explicit_automaton_agrees_with_figures(quadruped):
    a = build_automaton(quadruped)
    assert a.transition_count == quadruped.figures["transitions"]
    assert sum(len(v) for v in a.actions.values()) == quadruped.figures["actions"]
    g = a.to_networkx()
    assert g.number_of_nodes() == 16 and g.number_of_edges() == 5648
    # every outcome of every enabled action stays in the supervisor
    assert all(y in set(a.states) for _, y in g.edges())


def test_state_filter_restricts_the_automaton(quadruped):
    p5 = quadruped.space.var("p5")
    a = build_automaton(quadruped, states=p5, filter_text="p5")
    assert set(a.states) == {s for s in quadruped.states if s[4] == "1"}
    assert quadruped.space.count(p5 & quadruped.admissible) == 8


def test_bdd_engine_gives_the_same_supervisor(quadruped_path, quadruped):
    from dedsctl.spec import load_spec
    from dedsctl.synthesis import synthesize

    bdd = synthesize(load_spec(quadruped_path), engine="bdd")
    strip = ("engine", "seconds")
    assert {k: v for k, v in bdd.figures.items() if k not in strip} == {
        k: v for k, v in quadruped.figures.items() if k not in strip}
    assert bdd.states == quadruped.states
    for s in quadruped.states:
        assert [c.name for c in bdd.enabled(s)] == [c.name for c in quadruped.enabled(s)]
