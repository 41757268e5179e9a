"""The multi-modal imperative (eq. 3) on synthetic events: 1/2/3 along the curriculum, 0 for repeats and
for indirect-feedback laws, per-entity catalogs and their scope; programs' inner events fill the catalog."""

from __future__ import annotations

from types import SimpleNamespace as NS

import pytest
from hypothesis import given
from hypothesis import strategies as st

from dedsctl.learning.mmi import (
    Catalogs,
    ControlEvent,
    control_events,
    level_discovery,
    level_reward,
    pay_events,
)

ALL_X = "X" * 3  # the all-unknown start state of a three-predicate stage


def law(name, law_, *inputs):
    return NS(name=name, law=law_, inputs=tuple(inputs), program=None)


def prog(name, program):
    return NS(name=name, law=None, inputs=(), program=program)


STAGE1 = (law("p_saccade", "saccade", "head"), law("p_track", "track", "motion"))
STAGE2 = (
    prog("p_SaccadeTrack", "SaccadeTrack"),
    law("p_reach", "reach", "left_arm"),
    law("p_grab", "grab", "left_hand"),
)
STAGE3 = (
    prog("p_ReachGrab", "ReachGrab"),
    law("p_cond", "cond", "saturated"),
    law("p_track_blue", "track", "blue"),
)
PROGRAMS = {
    "SaccadeTrack": NS(state=STAGE1, goal="p_track"),
    "ReachGrab": NS(state=STAGE2, goal="p_grab"),
}
FEEDBACK = {
    "saccade": "indirect",
    "track": "direct",
    "reach": "indirect",
    "grab": "direct",
    "cond": "indirect",
    "SaccadeTrack": "direct",
    "ReachGrab": "direct",
}


def composite(*members):
    """A session result: members (law, input, bound, entity), primary first (as parse_action orders them)."""
    return {
        "converged": True,
        "controllers": [
            {"controller": f"{lw}({i})->x", "law": lw, "input": [i], "bound": b, "entity": e}
            for lw, i, b, e in members
        ],
    }


def s(bindings, code):
    return {b.name: v for b, v in zip(bindings, code, strict=True)}


def saccade_track(entity, found=True):
    """SaccadeTrack run inside a later stage (its track rebound to `saturated`): saccade, then track."""
    steps = [
        {
            "action": "saccade",
            "state": s(STAGE1, "XX"),
            "next": s(STAGE1, "1-"),
            "result": composite(("saccade", "head", "saccade(head)->head", None)),
        },
        {
            "action": "track",
            "state": s(STAGE1, "1-"),
            "next": s(STAGE1, "11" if found else "1-"),
            "result": composite(("track", "motion", "track(saturated)->head", entity)),
        },
    ]
    return {"program": "SaccadeTrack", "actions": 2, "outcome": "1" if found else "-", "steps": steps}


def reach_grab(entity):
    """ReachGrab inside stage 3: SaccadeTrack, reach, grab."""
    steps = [
        {
            "action": "SaccadeTrack",
            "state": s(STAGE2, ALL_X),
            "next": s(STAGE2, "1XX"),
            "result": saccade_track(entity),
        },
        {
            "action": "reach",
            "state": s(STAGE2, "1XX"),
            "next": s(STAGE2, "11X"),
            "result": composite(("reach", "left_arm", "reach(left_arm)->left_arm", entity)),
        },
        {
            "action": "grab",
            "state": s(STAGE2, "11X"),
            "next": s(STAGE2, "111"),
            "result": composite(("grab", "left_hand", "grab(left_hand)->left_hand", entity)),
        },
    ]
    return {"program": "ReachGrab", "actions": 3, "outcome": "1", "steps": steps}


def events(bindings, before, after, result):
    return control_events(s(bindings, before), s(bindings, after), result, bindings, PROGRAMS, FEEDBACK)


def test_stage1_seeing_pays_one_and_a_repeat_nothing():
    cat = Catalogs()
    track = composite(("track", "motion", "track(motion)->head", "ball"))
    first = pay_events(cat, events(STAGE1, "1-", "11", track))
    assert [(p.event.configuration, p.event.entity, p.reward) for p in first] == [
        ("track(motion)->head", "ball", 1.0)
    ]
    assert level_reward(first) == 1.0 and level_discovery(first)
    # the same configuration on the same entity again (after losing it): no new entry, no reward
    again = pay_events(cat, events(STAGE1, "10", "11", track))
    assert [p.reward for p in again] == [0.0] and not level_discovery(again)
    # no transition (1 -> 1) is no event at all
    assert events(STAGE1, "11", "11", track) == []


def test_indirect_laws_are_never_paid():
    sac = composite(("saccade", "head", "saccade(head)->head", "ball"))
    assert events(STAGE1, "XX", "1X", sac) == []  # saccade converged: indirect
    reach = composite(("reach", "left_arm", "reach(left_arm)->left_arm", "ball"))
    assert events(STAGE2, "1XX", "11X", reach) == []
    cond = composite(("cond", "saturated", "cond(saturated)->left_arm", "ball"))
    assert events(STAGE3, "1XX", "11X", cond) == []


def test_a_member_without_freedom_asserts_no_event():
    """track ◁ saccade: the superior saccade takes the head, track (inferior) has no freedom; if the
    saccade happens to centre the cue, track's 0 -> 1 is the saccade's doing and pays nothing.  The same
    track engaged, or a record without the flag (older runs), is an event."""
    def both(track_engaged):
        res = composite(("saccade", "head", "saccade(head)->head", None),
                        ("track", "motion", "track(motion)->head", "ball"))
        res["controllers"][0]["engaged"] = True
        if track_engaged is not None:
            res["controllers"][1]["engaged"] = track_engaged
        return res

    assert events(STAGE1, "10", "11", both(False)) == []
    assert [e.configuration for e in events(STAGE1, "10", "11", both(True))] == ["track(motion)->head"]
    assert [e.configuration for e in events(STAGE1, "10", "11", both(None))] == ["track(motion)->head"]


def test_stage2_see_then_grasp_pays_1_then_2_on_the_same_entity():
    cat = Catalogs()
    got = pay_events(cat, events(STAGE2, ALL_X, "1XX", saccade_track("ball")))
    assert [(p.event.configuration, p.event.depth, p.event.primitive, p.reward) for p in got] == [
        ("track(saturated)->head", 1, True, 1.0),  # the inner track: level 1's reward (seeing: 1)
        ("SaccadeTrack", 0, False, 0.0),  # its outcome: the same transition seen from above, no entry
    ]
    assert got[1].event.entity == "ball"  # the entity its goal's event acted on
    assert level_reward(got) == 0.0 and not level_discovery(got)  # not this level's new reward
    assert (
        pay_events(
            cat,
            events(
                STAGE2, "1XX", "11X", composite(("reach", "left_arm", "reach(left_arm)->left_arm", "ball"))
            ),
        )
        == []
    )
    grab = composite(("grab", "left_hand", "grab(left_hand)->left_hand", "ball"))
    paid = pay_events(cat, events(STAGE2, "11X", "111", grab))
    assert [p.reward for p in paid] == [2.0] and level_discovery(paid) and level_reward(paid) == 2.0
    assert cat.catalog("ball") == ("track(saturated)->head", "grab(left_hand)->left_hand")


def test_pay_programs_is_the_former_reading_outcome_pays_but_does_not_end():
    cat = Catalogs()
    got = pay_events(cat, events(STAGE2, ALL_X, "1XX", saccade_track("ball")), pay_programs=True)
    assert [p.reward for p in got] == [1.0, 2.0] and level_reward(got) == 2.0
    assert not level_discovery(got)
    grab = composite(("grab", "left_hand", "grab(left_hand)->left_hand", "ball"))
    assert [p.reward for p in pay_events(cat, events(STAGE2, "11X", "111", grab), pay_programs=True)] == [3.0]


def test_catalogs_are_per_entity():
    cat = Catalogs()
    window = pay_events(cat, events(STAGE2, ALL_X, "1XX", saccade_track("window")))
    assert [p.reward for p in window] == [1.0, 0.0]
    # the ball is a new entity: its catalog starts empty, so the same configuration pays again
    ball = pay_events(cat, events(STAGE2, "-XX", "1XX", saccade_track("ball")))
    assert [p.reward for p in ball] == [1.0, 0.0]
    assert cat.catalog("window") == cat.catalog("ball") == ("track(saturated)->head",)
    # a grab on the ball (the window cannot be grasped) pays the ball's |C| = 2
    grab = composite(("grab", "left_hand", "grab(left_hand)->left_hand", "ball"))
    assert [p.reward for p in pay_events(cat, events(STAGE2, "11X", "111", grab))] == [2.0]


def test_a_failed_program_is_no_event_but_its_inner_events_count():
    cat = Catalogs()
    res = saccade_track("ball", found=False)
    assert pay_events(cat, events(STAGE2, ALL_X, "-XX", res)) == []


def test_along_the_curriculum_the_ball_pays_1_2_3():
    """Stage 1 track 1 (test above); stage 2 grasp 2; stage 3: ReachGrab's inner events see (1) and grasp
    (2) the ball, its outcome adds nothing, and track(blue) on the held ball is the level's new reward, 3."""
    cat = Catalogs()
    got = pay_events(cat, events(STAGE3, ALL_X, "1XX", reach_grab("ball")))
    assert [(p.event.configuration, p.event.depth, p.reward) for p in got] == [
        ("track(saturated)->head", 2, 1.0),
        ("SaccadeTrack", 1, 0.0),
        ("grab(left_hand)->left_hand", 1, 2.0),
        ("ReachGrab", 0, 0.0),
    ]
    assert level_reward(got) == 0.0 and not level_discovery(got)
    both = composite(
        ("track", "blue", "track(blue)->head", "ball"),
        ("cond", "saturated", "cond(saturated)->left_arm", "ball"),
    )
    paid = pay_events(cat, events(STAGE3, "1XX", "101", both))  # cond ◁ track(blue): track converged
    assert [(p.event.configuration, p.reward) for p in paid] == [("track(blue)->head", 3.0)]
    assert level_discovery(paid) and level_reward(paid) == 3.0
    # the same again in this episode: a repeat, 0
    assert [p.reward for p in pay_events(cat, events(STAGE3, "100", "101", both))] == [0.0]


def test_catalog_scope_episode_forgets_lifetime_remembers():
    track = composite(("track", "motion", "track(motion)->head", "ball"))
    rewards = {}
    for scope in ("episode", "lifetime"):
        cat = Catalogs(scope)
        out = []
        for _ in range(3):
            cat.begin_episode()
            out.append(sum(p.reward for p in pay_events(cat, events(STAGE1, "1-", "11", track))))
        rewards[scope] = out
    assert rewards == {"episode": [1.0, 1.0, 1.0], "lifetime": [1.0, 0.0, 0.0]}
    with pytest.raises(ValueError, match="catalog_scope"):
        Catalogs("forever")


def test_an_event_without_entity_is_paid_nothing():
    cat = Catalogs()
    track = composite(("track", "motion", "track(motion)->head", None))
    paid = pay_events(cat, events(STAGE1, "1-", "11", track))
    assert [p.reward for p in paid] == [0.0] and cat.entries == {}


@given(
    st.lists(
        st.tuples(
            st.sampled_from(["ball", "window", None]),
            st.sampled_from(["track", "grab", "SaccadeTrack", "cond"]),
        ),
        max_size=30,
    )
)
def test_eq3_invariants(seq):
    """Each paid reward is the catalog's new size; a configuration pays at most once per entity;
    the sum per entity is 1 + 2 + … + |C|."""
    cat = Catalogs()
    paid: dict[str, list[float]] = {}
    for entity, config in seq:
        r = cat.pay(ControlEvent(config, entity, 0, True, "p"))
        if r:
            assert entity is not None and r == len(cat.catalog(entity))
            paid.setdefault(entity, []).append(r)
    for entity, rs in paid.items():
        n = len(cat.catalog(entity))
        assert rs == [float(k) for k in range(1, n + 1)]
        assert len(set(cat.catalog(entity))) == n


def test_physics_track_on_the_waved_ball_pays_one():
    """In PyBullet (stage 1, seed 0: the experimenter waves the ball): a saccade (indirect: no event) brings
    the cue into view, track converges on it; the session measures the ball as the entity and eq. 3 pays
    1, then 0 for the same event again."""
    pytest.importorskip("pybullet", reason="the physics check runs Dexter in PyBullet")
    from pathlib import Path

    from dedsctl.backends.programs import load_programs
    from dedsctl.learning.episodic import load_stage
    from dedsctl.robots.dexter.session import DexterSession
    from dedsctl.robots.dexter.settings import load_settings

    dexter = Path(__file__).resolve().parents[1] / "robots" / "dexter"
    progs = load_programs(dexter / "programs.yaml")
    stage = load_stage(dexter.parents[1] / "specs" / "dexter-stage1.yaml", progs, dexter / "programs.yaml")
    session = DexterSession(load_settings(dexter / "robot.yaml"), 1, progs)
    cat = Catalogs()
    got = []
    try:
        assert session.reset(0).achievable
        state = session.observe(stage.predicates)
        for action in ("saccade(head)->head", "track(motion)->head"):
            result = session.execute(action)
            after = session.observe(stage.predicates)
            got.append(
                (
                    stage.code(state),
                    stage.code(after),
                    result["controllers"][0]["entity"],
                    pay_events(
                        cat, control_events(state, after, result, stage.predicates, {}, stage.feedback)
                    ),
                )
            )
            before, state = state, after
    finally:
        session.close()
    (s0, s1, e0, p0), (_, s2, e1, p1) = got
    assert (s0, s1, e0, p0) == ("XX", "1X", None, [])  # saccade converged: indirect, never paid
    assert s2[1] == "1" and e1 == "ball"
    assert [(p.event.configuration, p.event.entity, p.reward) for p in p1] == [
        ("track(motion)->head", "ball", 1.0)
    ]
    again = control_events(before, state, result, stage.predicates, {}, stage.feedback)
    assert [p.reward for p in pay_events(cat, again)] == [0.0]
