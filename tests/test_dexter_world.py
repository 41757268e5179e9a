"""Dexter's PyBullet world: the analytic cameras are the simulated ones; occlusion, fingertip forces."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pybullet", reason="the Dexter world needs pybullet")
pytest.importorskip(
    "dedsctl.control.world", reason="the Dexter world implements the runtime contract (issue 8)"
)

from dedsctl.control.vision import StereoCamera  # noqa: E402
from dedsctl.robots.dexter.experimenter import Experimenter, facing_rpy  # noqa: E402
from dedsctl.robots.dexter.settings import load_settings  # noqa: E402
from dedsctl.robots.dexter.world import DexterWorld  # noqa: E402

DEXTER = Path(__file__).resolve().parents[1] / "robots" / "dexter"
SETTINGS = load_settings(DEXTER / "robot.yaml")


@pytest.fixture(scope="module")
def world():
    w = DexterWorld(SETTINGS)
    yield w
    w.close()


def at_posture(world: DexterWorld, head_q) -> np.ndarray:
    q = world.home_q()
    q[world.columns["head"]] = head_q
    world.reset_robot(q, seed=0)
    return q


@pytest.mark.parametrize("head_q", [(0.0, 0.75), (0.6, 0.2), (-0.9, -0.3)])
def test_simulated_cameras_are_the_analytic_pair(world, head_q):
    at_posture(world, head_q)
    stereo = world.stereo(np.asarray(head_q))
    for (pos, rot), pose in zip(world.camera_link_poses(), stereo.poses, strict=True):
        assert np.allclose(pos, pose.position, atol=1e-6)
        assert np.allclose(rot, pose.rotation, atol=1e-6)


CASES = [  # head posture, ball offset (right, down, depth) in the left camera frame
    ((0.0, 0.75), (0.03, 0.02, 0.75)),
    ((0.0, 0.75), (-0.12, 0.08, 0.55)),
    ((0.5, 0.3), (0.10, -0.07, 0.6)),
    ((-0.4, 0.5), (0.0, 0.0, 0.45)),
]


@pytest.mark.parametrize(("head_q", "offset"), CASES)
def test_rendered_ball_centroid_is_the_analytic_projection(world, head_q, offset):
    at_posture(world, head_q)
    stereo = world.stereo(np.asarray(head_q))
    ball = stereo.left.position + stereo.left.rotation @ np.asarray(offset)
    world.place_ball(ball)
    low = StereoCamera(stereo.intrinsics.scaled(*SETTINGS.render), stereo.left, stereo.right)
    expected = low.project(ball)
    for side in (0, 1):
        _, seg = world.camera_image(stereo, side)
        assert seg.shape == (SETTINGS.render[1], SETTINGS.render[0])
        mask = world.mask(seg, "ball")
        assert mask.sum() >= 4
        centroid = world.mask_centroid(mask)
        assert np.linalg.norm(centroid - expected[2 * side : 2 * side + 2]) <= 1.0


def test_the_renderer_pixel_convention_is_a_constant_half_pixel(world):
    # the offset mask_centroid applies is the renderer's, not a fit to 64x48: it is the same at 640x480
    at_posture(world, SETTINGS.head_home)
    stereo = world.stereo(np.asarray(SETTINGS.head_home))
    ball = stereo.gaze_point(0.6)
    world.place_ball(ball)
    _, seg = world.camera_image(stereo, 0, (640, 480))
    c = world.mask_centroid(world.mask(seg, "ball"))
    assert np.linalg.norm(c - stereo.project(ball)[:2]) < 0.1


def test_occlusion_and_acuity_by_ray_tests(world):
    at_posture(world, SETTINGS.head_home)
    stereo = world.stereo(np.asarray(SETTINGS.head_home))
    eyes = stereo.gaze_point(0.0)
    on_table = np.array([0.45, 0.05, 0.731])
    world.place_ball(on_table)
    assert [b.entity for b in world.blobs(stereo)["saturated"]] == ["ball"]
    under = np.array([0.45, 0.05, 0.45])  # below the table top: the table hides it
    world.place_ball(under)
    assert stereo.in_view(under)
    assert world.blobs(stereo)["saturated"] == ()
    _, seg = world.camera_image(stereo, 0)
    assert not world.mask(seg, "ball").any()
    # the blue patch: close and facing the cameras it is seen; turned away it is hidden by the ball
    close = stereo.gaze_point(0.40)
    world.place_ball(close, facing_rpy(close, eyes))
    assert [b.entity for b in world.blobs(stereo)["blue"]] == ["patch"]
    _, seg = world.camera_image(stereo, 0, (320, 240))
    assert world.mask(seg, "patch").sum() > 20
    world.place_ball(close, facing_rpy(close, 2 * close - eyes))
    assert world.blobs(stereo)["blue"] == ()
    _, seg = world.camera_image(stereo, 0, (320, 240))
    assert not world.mask(seg, "patch").any()
    # on the table, facing the robot, the patch is too small to be seen from the home posture
    world.place_ball(on_table, facing_rpy(on_table, eyes))
    assert world.blobs(stereo)["blue"] == ()


def test_fingertip_forces_come_from_contacts_and_a_grasp_holds_by_friction(world):
    q = at_posture(world, SETTINGS.head_home)
    world.step(4)
    hand = world.snapshot().hand_pos
    world.hold_ball(hand)
    world.place_ball(hand)
    world.hold_ball(hand)
    world.step(8)
    assert not world.snapshot().fingertip_forces.any()  # fingers open: no contact
    fingers = world.columns["left_hand"]
    for _ in range(60):  # a crude force loop: close until each fingertip reads 5 N
        f = world.snapshot().fingertip_forces
        q[fingers] = np.clip(q[fingers] - np.clip(3e-4 * (5.0 - f), -2e-3, 2e-3), 0.0, 0.04)
        world.apply_joint_references(q)
        world.step(4)
    st = world.snapshot()
    assert np.allclose(st.fingertip_forces, 5.0, atol=1.0)
    assert all(world.ids["ball"] in b for b in st.finger_contact_bodies)
    world.release_ball()
    for _ in range(30):  # half a second under gravity, held by friction alone
        world.step(4)
    after = world.snapshot()
    assert np.linalg.norm(after.ball_pos - st.ball_pos) < 0.005


def test_experimenter_presents_with_the_documented_probabilities(world):
    rng = np.random.default_rng(1)
    for stage, key, p in ((1, "present", 0.3), (2, "graspable", 0.25), (3, "close", 0.25)):
        ex = Experimenter(SETTINGS.raw["experimenter"], stage)
        assert SETTINGS.raw["experimenter"][f"stage{stage}"][key] == p
        draws = [ex.draw(rng, world) for _ in range(800)]
        share = np.mean([d.mode not in ("absent", "table") if stage == 3 else d.achievable for d in draws])
        assert abs(share - p) < 0.05
    # seeded: the same seed gives the same episodes
    a = [
        Experimenter(SETTINGS.raw["experimenter"], 2).draw(np.random.default_rng(5), world).point
        for _ in "ab"
    ]
    assert np.allclose(a[0], a[1])


def test_the_shared_description_reads_a_robot_of_several_models():
    """Dexter's robot.yaml through RobotFile: models with base poses, resources on their model's joints."""
    from dedsctl.backends.robots import load_robot

    desc = load_robot("dexter")
    assert set(desc.file.models) == {"left_arm", "right_arm", "table", "window", "ball"}
    assert desc.model_path("left_arm").parts[-2:] == ("franka_panda", "panda.urdf")  # from pybullet_data
    assert desc.file.resources["left_hand"].model == "left_arm" and desc.file.resources["head"].model is None
    assert all(j in desc.models["left_arm"].joints for j in desc.file.resources["left_arm"].joints)
    assert desc.programs_path == DEXTER / "programs.yaml"
    assert desc.module.BODY.__name__ == "DexterBody" and desc.fingerprint()["module_sha256"]
    quad = load_robot("quadruped")
    assert quad.file.models == {} and quad.file.programs is None  # one URDF, unchanged
