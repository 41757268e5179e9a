"""Dexter's senses: which entities its analytic stereo sensor can see, and its rendered images.

The sensor itself -- blobs with ray-test occlusion and acuity, TinyRenderer images, segmentation
masks -- is the generic PyBullet binding :mod:`dedsctl.backends.pybullet.camera`; this module says
what Dexter's world holds that can be seen: the red ball (a sphere), its blue patch (a disc on the
ball's +x pole) and the window (a disc of the same area as its face, facing the robot).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from dedsctl.backends.pybullet import camera
from dedsctl.backends.pybullet._pb import pb
from dedsctl.backends.pybullet.camera import RENDER_PIXEL_OFFSET, Blob, Entity, mask_centroid
from dedsctl.control.vision import StereoCamera

if TYPE_CHECKING:
    from .world import DexterWorld

Array = NDArray[np.float64]

__all__ = ["BALL_RADIUS", "PATCH_RADIUS", "RENDER_PIXEL_OFFSET", "Blob", "blobs", "mask", "mask_centroid"]

BALL_RADIUS = 0.03  # generate_urdf.py BALL_R
PATCH_RADIUS = 0.009  # generate_urdf.py PATCH_R
PATCH_OUT = -0.0005  # the patch disc's centre, relative to the ball's surface (its face stands 0.5 mm proud)


def entity_geometry(world: DexterWorld) -> dict[str, Entity]:
    """Per entity: world point, radius, outward normal (None: a sphere), body, link, recent motion (m)."""
    ball = world.ids["ball"]
    pos, rot = world.base_pose("ball")
    motion = world.ball_motion()
    normal = rot[:, 0]
    patch_pt = pos + (BALL_RADIUS + PATCH_OUT) * normal
    return {
        "ball": Entity(pos, BALL_RADIUS, None, ball, -1, motion),
        "patch": Entity(patch_pt, PATCH_RADIUS, normal, ball, world.patch_link, motion),
        "window": window_entity(world),
    }


def window_entity(world: DexterWorld) -> Entity:
    """The window: a disc of the same area as its face, facing the robot.  Its model has a fixed base, so
    it is measured once per world (an AABB query per tick bought nothing)."""
    if world.window_disc is not None:
        return world.window_disc
    wid = world.ids["window"]
    lo, hi = pb.getAABB(wid, -1, physicsClientId=world.client)
    centre = 0.5 * (np.asarray(lo) + np.asarray(hi))
    ext = np.asarray(hi) - np.asarray(lo)
    w_radius = math.sqrt(ext[1] * ext[2] / math.pi)  # the disc of the same area
    entity = Entity(centre - np.array([ext[0] / 2, 0.0, 0.0]), w_radius, np.array([-1.0, 0, 0]), wid, -1)
    world.window_disc = entity
    return entity


def blobs(world: DexterWorld, stereo: StereoCamera) -> dict[str, tuple[Blob, ...]]:
    s = world.settings
    return camera.blobs(
        world.client, stereo, entity_geometry(world), s.features, s.near, s.pixel_noise, world.rng
    )


def camera_image(world: DexterWorld, stereo: StereoCamera, side: int, size: tuple[int, int] | None = None):
    """(rgb, segmentation) rendered by TinyRenderer from camera ``side`` (0 left, 1 right)."""
    s = world.settings
    return camera.camera_image(world.client, stereo, side, size or s.render, s.near, s.far)


def mask(world: DexterWorld, seg: Array, entity: str) -> NDArray[np.bool_]:
    """Pixels of ``entity`` in a segmentation image."""
    if entity == "patch":
        return camera.segment_mask(seg, world.ids["ball"], world.patch_link)
    if entity == "ball":
        return camera.segment_mask(seg, world.ids["ball"], -1)
    return camera.segment_mask(seg, world.ids[entity])
