"""An analytic stereo sensor in PyBullet: blobs of entities (ray-test occlusion, acuity) and rendered images.

What a robot sees is computed from the simulated geometry through the analytic camera pair of
:mod:`dedsctl.control.vision`: an entity is seen by a camera when it is in front of it, on its image,
not occluded (a ray from the camera centre must hit the entity first: ``rayTestBatch``) and large
enough (its projected area at the analytic resolution; a disc's area shrinks with the cosine of its
facing); a feature may also ask the entity to have moved, or a disc to face the cameras.  The rendered
segmentation images are the check that this camera is the simulated one.  The robot says which
entities there are (:class:`Entity`) and which features respond to which.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dedsctl.backends.pybullet._pb import pb
from dedsctl.control.vision import StereoCamera

Array = NDArray[np.float64]

# TinyRenderer's pixel (column i, row j) is centred at (i - 0.5, j + 0.5) of the analytic image's continuous
# coordinates (its principal point is (W/2, H/2 - 1) in indices); measured at 64x48, 160x120 and 640x480 alike
RENDER_PIXEL_OFFSET = np.array([-0.5, 0.5])


@dataclass(frozen=True)
class Blob:
    """One entity seen in both images: where it is (true, world), where it appears (noisy px), how big."""

    entity: str
    point: Array  # (3,) world, true
    u: Array  # (4,) (u_l, v_l, u_r, v_r), with pixel noise
    area: float  # px at the analytic resolution, the smaller of the two images


@dataclass(frozen=True)
class Entity:
    """What the sensor can see: a sphere (``normal`` None) or a disc facing ``normal``, on a body's link."""

    point: Array  # (3,) world
    radius: float  # m
    normal: Array | None
    body: int  # PyBullet unique id
    link: int  # -1: the base
    motion: float = 0.0  # m it moved within the motion window


def blobs(
    client: int,
    stereo: StereoCamera,
    entities: Mapping[str, Entity],
    features: Mapping[str, Any],
    near: float,
    pixel_noise: float,
    rng: np.random.Generator,
) -> dict[str, tuple[Blob, ...]]:
    """Per feature (``entities``, ``min_area``, ``min_motion``, ``min_facing``): the blobs of its entities."""
    intr = stereo.intrinsics
    f, centre = intr.f, intr.center
    seen: dict[str, tuple[Array, float] | None] = {}
    images: dict[str, Array] = {}  # each seen entity's (u_l, v_l, u_r, v_r), noise-free
    rays_from, rays_to, owners = [], [], []
    for name, e in entities.items():
        # each camera frame once: depth, projection and the on-image test from the same p_cam
        # (the operations of StereoCamera.depths / project / in_view, in the same order)
        cams = [pose.rotation.T @ (e.point - pose.position) for pose in stereo.poses]
        depths = np.array([p[2] for p in cams])
        if np.any(depths <= near) or np.any(depths <= 1e-6):
            seen[name] = None
            continue
        u = np.concatenate([f * p[:2] / p[2] + centre for p in cams])
        if not (intr.contains(u[:2]) and intr.contains(u[2:])):
            seen[name] = None
            continue
        areas = []
        for pose, d in zip(stereo.poses, depths, strict=True):
            facing = 1.0
            if e.normal is not None:
                ray = pose.position - e.point
                facing = float(e.normal @ ray / np.linalg.norm(ray))
            areas.append(math.pi * (f * e.radius / d) ** 2 * max(facing, 0.0))
            rays_from.append(pose.position)
            ray = e.point - pose.position  # end 5 mm beyond the point: a ray ending on a face may miss it
            rays_to.append(e.point + 0.005 * ray / np.linalg.norm(ray))
            owners.append(name)
        seen[name] = (e.point, min(areas))
        images[name] = u
    if rays_from:
        hits = pb.rayTestBatch(
            [list(p) for p in rays_from], [list(p) for p in rays_to], physicsClientId=client
        )
        for name, hit in zip(owners, hits, strict=True):
            e = entities[name]
            if seen[name] is not None and (hit[0] != e.body or (e.link >= 0 and hit[1] != e.link)):
                seen[name] = None  # occluded in this camera
    out: dict[str, tuple[Blob, ...]] = {}
    for fname, feat in features.items():
        found = []
        for ent in feat.entities:
            got = seen.get(ent)
            if got is None or got[1] < feat.min_area or entities[ent].motion < feat.min_motion:
                continue
            normal = entities[ent].normal
            if feat.min_facing > -1.0 and normal is not None:
                ray = 0.5 * (stereo.left.position + stereo.right.position) - got[0]
                if float(normal @ ray / np.linalg.norm(ray)) < feat.min_facing:
                    continue
            u = images[ent] + rng.normal(0.0, pixel_noise, 4)
            found.append(Blob(ent, got[0], u, got[1]))
        out[fname] = tuple(found)
    return out


def camera_image(
    client: int, stereo: StereoCamera, side: int, size: tuple[int, int], near: float, far: float
) -> tuple[NDArray[np.uint8], NDArray[np.int64]]:
    """(rgb, segmentation) rendered by TinyRenderer from camera ``side`` (0 left, 1 right)."""
    w, h = size
    pose = stereo.poses[side]
    eye = pose.position
    view = pb.computeViewMatrix(
        list(eye), list(eye + pose.rotation[:, 2]), list(-pose.rotation[:, 1]), physicsClientId=client
    )
    proj = pb.computeProjectionMatrixFOV(
        math.degrees(stereo.intrinsics.fov_y), w / h, near, far, physicsClientId=client
    )
    _, _, rgba, _, seg = pb.getCameraImage(
        w,
        h,
        view,
        proj,
        renderer=pb.ER_TINY_RENDERER,
        flags=pb.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX,
        physicsClientId=client,
    )
    rgb = np.reshape(np.asarray(rgba, dtype=np.uint8), (h, w, 4))[:, :, :3]
    return rgb, np.reshape(np.asarray(seg, dtype=np.int64), (h, w))


def segment_mask(seg: NDArray[np.int64], body: int, link: int | None = None) -> NDArray[np.bool_]:
    """Pixels of ``body`` (of its ``link`` if given; -1 is the base) in a segmentation image."""
    obj = seg & ((1 << 24) - 1)
    if link is None:
        return obj == body
    return (obj == body) & ((seg >> 24) - 1 == link)


def mask_centroid(mask: NDArray[np.bool_]) -> Array | None:
    """A mask's centroid in the analytic camera's pixel coordinates (None: empty mask)."""
    ys, xs = np.nonzero(mask)
    if xs.size == 0:
        return None
    return np.array([xs.mean(), ys.mean()]) + RENDER_PIXEL_OFFSET
