"""Dexter's laws on the runtime: predicates X before activation, each law reaching its own 1, programs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pybullet", reason="the Dexter laws run in PyBullet")

from dedsctl.backends.programs import load_programs  # noqa: E402
from dedsctl.robots.dexter.session import DexterSession  # noqa: E402
from dedsctl.robots.dexter.settings import load_settings  # noqa: E402

DEXTER = Path(__file__).resolve().parents[1] / "robots" / "dexter"
SETTINGS = load_settings(DEXTER / "robot.yaml")
PROGRAMS = load_programs(DEXTER / "programs.yaml")


@pytest.fixture(scope="module")
def stage2():
    s = DexterSession(SETTINGS, 2, PROGRAMS)
    yield s
    s.close()


def first_seed(session: DexterSession, mode: str) -> int:
    for seed in range(200):
        if session.experimenter.draw(np.random.default_rng(seed), session.world).mode == mode:
            return seed
    raise AssertionError(mode)


def test_a_ball_on_the_table_is_tracked_reached_and_grabbed(stage2):
    session = stage2
    state = PROGRAMS["ReachGrab"].state
    session.reset(0)
    assert session.experimenter.presentation.mode in ("table", "handed", "absent")
    # place the ball on the table in view, whatever the draw was
    session.world.place_ball(np.array([0.45, 0.08, 0.731]))
    session.world.step(30)
    assert set(session.observe(state).values()) == {"X"}
    session.execute("SaccadeTrack")
    obs = session.observe(state)
    assert obs["p_SaccadeTrack"] == "1"
    session.execute("reach(left_arm)->left_arm")
    snap = session.world.snapshot()
    assert session.observe(state)["p_reach"] == "1"
    assert np.linalg.norm(snap.hand_pos - snap.ball_pos) < 0.03  # the triangulated target is the ball
    session.execute("grab(left_hand)->left_hand")
    snap = session.world.snapshot()
    assert session.observe(state)["p_grab"] == "1"
    assert np.allclose(snap.fingertip_forces, session.body.law_settings.f_ref, atol=1.5)
    assert all(snap.ball_uid in touched for touched in snap.finger_contact_bodies)


def test_a_hand_closed_on_the_way_down_stops_pushing_and_the_ball_can_still_be_grasped(stage2):
    """`grab ◁ reach` on a ball on the table: the fingers close while the hand descends, so a fingertip
    lands on top of the ball and the reach is held back.  Its references used to run on (0.3 rad ahead of
    the joints, ~100 N on the ball after the action), and the next reach pushed the ball away with the
    flexed finger: SaccadeTrack, reach, grab then failed in every such episode."""
    session = stage2
    state = PROGRAMS["ReachGrab"].state
    session.reset(0)
    session.world.place_ball(np.array([0.49, 0.04, 0.731]))
    session.world.step(30)
    arm, hand = session.world.columns["left_arm"], session.world.columns["left_hand"]
    session.execute("grab(left_hand)->left_hand ◁ reach(left_arm)->left_arm")
    assert session.observe(state)["p_reach"] == "0"  # held back above the ball, not at it
    snap = session.world.snapshot()
    windup = session.body.law_settings.arm_windup
    assert float(np.abs(session.runtime.command.q_ref[arm] - snap.q[arm]).max()) <= windup
    assert np.allclose(session.runtime.command.q_ref[hand], SETTINGS.finger_open)  # no grasp: hand opens
    ball = snap.ball_pos.copy()
    session.execute("SaccadeTrack")
    session.execute("reach(left_arm)->left_arm")
    assert session.observe(state)["p_reach"] == "1"
    assert np.linalg.norm(session.world.snapshot().ball_pos[:2] - ball[:2]) < 0.02  # not pushed away
    session.execute("grab(left_hand)->left_hand")
    assert session.observe(state)["p_grab"] == "1"


def test_an_empty_grab_has_no_reference_and_opens_the_hand(stage2):
    session = stage2
    session.reset(1)
    session.world.place_ball(np.asarray(SETTINGS.raw["experimenter"]["park"], dtype=float))
    session.execute("grab(left_hand)->left_hand")
    assert session.observe(PROGRAMS["ReachGrab"].state)["p_grab"] == "-"
    fingers = session.world.columns["left_hand"]
    assert np.allclose(session.runtime.command.q_ref[fingers], SETTINGS.finger_open)
    session.world.step(240)  # the soft finger servos take a second to open the hand
    assert np.allclose(session.world.snapshot().q[fingers], SETTINGS.finger_open, atol=0.005)


def test_reach_without_a_target_has_no_reference(stage2):
    session = stage2
    session.reset(1)
    session.world.place_ball(np.asarray(SETTINGS.raw["experimenter"]["park"], dtype=float))
    hand = session.world.snapshot().hand_pos
    result = session.execute("reach(left_arm)->left_arm")
    assert session.observe(PROGRAMS["ReachGrab"].state)["p_reach"] == "-"
    assert not result["converged"]
    assert np.linalg.norm(session.world.snapshot().hand_pos - hand) < 0.01


def test_stage1_saccade_converges_and_track_needs_a_motion_cue():
    session = DexterSession(SETTINGS, 1, PROGRAMS)
    try:
        state = PROGRAMS["SaccadeTrack"].state
        session.reset(0)
        assert session.observe(state) == {"p_saccade": "X", "p_track": "X"}
        session.execute("saccade(head)->head")
        obs = session.observe(state)
        assert obs["p_saccade"] == "1" and obs["p_track"] == "X"
        ref = session.body.memory.saccade_ref
        assert np.allclose(session.world.snapshot().q[:2], ref, atol=session.body.law_settings.saccade_tol)
        # a still ball in front of the head is no motion cue: track has no stimulus
        stereo = session.world.stereo(session.world.snapshot().q[:2])
        ball = stereo.left.position + stereo.left.rotation @ np.array([0.1, 0.05, 0.7])
        presentation = session.experimenter.presentation
        session.experimenter.presentation = None
        session.world.place_ball(ball)
        session.world.hold_ball(ball)
        session.execute("track(motion)->head")
        assert session.observe(state)["p_track"] == "-"
        # waved there by the experimenter it is one, and track centres it
        presentation.mode, presentation.point = "waved", ball
        session.experimenter.presentation = presentation
        session.execute("track(motion)->head")
        assert session.observe(state)["p_track"] == "1"
    finally:
        session.close()


def test_without_a_cue_track_keeps_the_head_so_saccade_subject_to_track_is_track():
    """Eq. 2 on the head: track's resource is θ_head, so an inferior saccade has no freedom, cue or none
    (``track_holds_head``), and a law without freedom is not activated: saccade ◁ track is track in the
    predicates too (p_saccade stays X).  With the setting off the cue-less track lets the saccade run (the
    old reading)."""
    from dataclasses import replace

    session = DexterSession(SETTINGS, 1, PROGRAMS)
    try:
        session.reset(first_seed(session, "absent"))
        home = np.asarray(SETTINGS.head_home)
        composite = "saccade(head)->head ◁ track(motion)->head"
        assert session.body.law_settings.track_holds_head
        result = session.execute(composite)
        assert np.allclose(session.world.snapshot().q[:2], home, atol=0.01)
        # the saccade had no freedom: not activated (p_saccade stays X, no reference drawn), as track alone
        assert session.observe(PROGRAMS["SaccadeTrack"].state) == {"p_saccade": "X", "p_track": "-"}
        assert session.body.memory.saccade_ref is None
        assert [c["engaged"] for c in result["controllers"]] == [True, False]  # primary (track) first
        # track subject to saccade is a saccade: it moves the head, and the track it carries is not activated
        result = session.execute("track(motion)->head ◁ saccade(head)->head")
        ref = session.body.memory.saccade_ref
        assert ref is not None and np.linalg.norm(ref - home) > 0.05
        assert session.observe(PROGRAMS["SaccadeTrack"].state)["p_saccade"] == "1"
        assert [c["engaged"] for c in result["controllers"]] == [True, False]
        session.reset(first_seed(session, "absent"))
        session.body.law_settings = replace(session.body.law_settings, track_holds_head=False)
        session.execute(composite)
        ref = session.body.memory.saccade_ref
        assert np.linalg.norm(ref - home) > 0.05
        assert np.allclose(session.world.snapshot().q[:2], ref, atol=session.body.law_settings.saccade_tol)
    finally:
        session.close()


def test_stage1_presentations_are_mostly_seen_at_once_and_the_rest_after_a_saccade():
    """The stage-1 experimenter waves the cue at the top edge of the home view (``stage1.direction``):
    most presentations are seen from the home posture at once -- Fig. 3's "a_saccade is chosen only
    when no stimuli is immediately present" -- none is hidden by an arm, and the rest are found by a
    saccade drawn from a posterior peaked at the presentation direction (what stage 1 learns)."""
    session = DexterSession(SETTINGS, 1, PROGRAMS)
    try:
        stage1 = SETTINGS.raw["experimenter"]["stage1"]
        direction = np.asarray(stage1["direction"], dtype=float)
        assert np.allclose(SETTINGS.head.clip(direction), direction)  # inside the head's range
        body = session.body
        peak = int(np.argmin(np.linalg.norm(body.saccade_postures - direction, axis=1)))
        seen_at_once, unseen, waved = 0, [], 0
        for seed in range(400):
            if waved == 20:
                break
            preview = session.preview(seed)
            if preview is not None and not preview.achievable:
                continue
            p = session.reset(seed)
            if p.mode != "waved":
                continue
            waved += 1
            session.world.step(int(0.3 / session.world.time_step))  # the detector integrates the waving
            snap = session.world.snapshot()
            seen = bool(snap.blobs.get("motion"))
            if snap.stereo.in_view(p.point, margin=20.0):  # wholly on both images: detected, not occluded
                assert seen
            seen_at_once += seen
            if not seen:
                unseen.append(seed)
        assert 0.5 <= seen_at_once / 20 <= 0.9
        body.saccade_weights = np.eye(len(body.saccade_postures))[peak]  # the learned peak
        for seed in unseen[:3]:
            session.reset(seed)
            session.execute("saccade(head)->head")
            assert session.world.snapshot().blobs.get("motion")
    finally:
        session.close()
