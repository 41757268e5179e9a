"""p_reach from constructed measured states (no physics): X before reach ran, − when the Cartesian stream
reports no target now, 1 with the hand at the target it reports now, else 0 -- nothing remembered enters
(issue 15: a hand resting where an earlier reach ended read 1 and aliased "hand at the ball")."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace as NS

import numpy as np
import pytest

from dedsctl.backends.pybullet.camera import Blob
from dedsctl.control.predicates import PredicateValue as P
from dedsctl.robots.dexter.body import DexterBody
from dedsctl.robots.dexter.laws import Reach
from dedsctl.robots.dexter.settings import load_settings

DEXTER = Path(__file__).resolve().parents[1] / "robots" / "dexter"
INPUTS = ("left_arm",)


@pytest.fixture(scope="module")
def body() -> DexterBody:
    return DexterBody(load_settings(DEXTER / "robot.yaml"))


def measured(body: DexterBody, hand, seen: dict[str, np.ndarray]) -> NS:
    """A snapshot as the laws read it: the head at home, each entity in ``seen`` a blob of `saturated`
    at its exact projection, the hand at ``hand``."""
    stereo = body.settings.head.stereo(body.settings.head_home)
    blobs = tuple(Blob(e, np.asarray(x, float), stereo.project(x), 500.0) for e, x in seen.items())
    return NS(stereo=stereo, blobs={"saturated": blobs}, hand_pos=np.asarray(hand, float))


def activate(body: DexterBody) -> None:
    body.memory.activated.add(("reach", INPUTS))


BALL = np.array([0.45, 0.08, 0.731])


def test_x_before_reach_ran_whatever_the_hand(body):
    body.memory.activated.clear()
    assert Reach.observe(body, INPUTS, measured(body, BALL, {"ball": BALL})) is P.UNKNOWN


def test_no_stimulus_now_is_no_reference(body):
    activate(body)
    body.memory.reach_target = BALL.copy()  # an earlier reach's target: not a reference now
    assert Reach.observe(body, INPUTS, measured(body, BALL, {})) is P.NO_REFERENCE


def test_one_only_with_the_hand_at_the_target_reported_now(body):
    activate(body)
    tol = body.law_settings.reach_tol
    near, far = BALL + [0, 0, 0.5 * tol], BALL + [0, 0, 2 * tol]
    assert Reach.observe(body, INPUTS, measured(body, near, {"ball": BALL})) is P.CONVERGED
    assert Reach.observe(body, INPUTS, measured(body, far, {"ball": BALL})) is P.DESCENDING


def test_a_stale_rest_point_reads_zero(body):
    """The hand rests where a reach to the ball ended; the ball has since been knocked 10 cm away: the
    remembered target is where the hand is, the measured reference is not -> 0, not 1."""
    activate(body)
    body.memory.reach_target = BALL.copy()
    moved = BALL + np.array([-0.08, 0.06, 0.0])
    assert Reach.observe(body, INPUTS, measured(body, BALL, {"ball": moved})) is P.DESCENDING


def test_the_reference_is_the_stimulus_nearest_the_image_centres(body):
    """Two saturated entities in view: the one the tracker keeps (nearest the image centres) is the
    reference; the hand at the other one reads 0."""
    activate(body)
    stereo = body.settings.head.stereo(body.settings.head_home)
    centred = stereo.gaze_point(0.7)
    aside = BALL if np.linalg.norm(stereo.project(BALL) - stereo.u0) > 50 else BALL + [0.0, 0.2, 0.0]
    seen = {"ball": centred, "window": aside}
    assert Reach.observe(body, INPUTS, measured(body, aside, seen)) is P.DESCENDING
    target = body.clip_to_workspace(centred)
    assert Reach.observe(body, INPUTS, measured(body, target, seen)) is P.CONVERGED


def test_an_unreachable_reference_is_measured_clipped_and_a_hand_short_of_it_reads_zero(body):
    """The window (out of reach): the reference is its location clipped to the arm's workspace sphere; a
    hand stuck 30 cm short of it (on the table) reads 0 -- it converged, but not to this reference."""
    activate(body)
    window = np.array([2.2, -0.8, 1.45])
    clipped = body.clip_to_workspace(window)
    *shoulder, radius = body.law_settings.workspace
    assert np.isclose(np.linalg.norm(clipped - np.asarray(shoulder)), radius)
    assert Reach.observe(body, INPUTS, measured(body, clipped, {"window": window})) is P.CONVERGED
    short = clipped + np.array([-0.1, 0.3, -0.28])
    assert Reach.observe(body, INPUTS, measured(body, short, {"window": window})) is P.DESCENDING
