"""Headless pictures of the simulation with PyBullet's TinyRenderer (no display, no GPU)."""

from __future__ import annotations

from typing import Any

import numpy as np

from dedsctl.backends.pybullet._pb import pb


def render_frame(
    be: Any,
    width: int = 480,
    height: int = 360,
    distance: float = 0.75,
    yaw_deg: float = 35.0,
    pitch_deg: float = -30.0,
) -> Any:
    """An RGB ``PIL.Image`` of the robot, the camera following the body."""
    from PIL import Image

    pos, _ = be.body_pose()
    target = [float(pos[0]), float(pos[1]), 0.08]
    view = pb.computeViewMatrixFromYawPitchRoll(
        target, distance, yaw_deg, pitch_deg, 0.0, 2, physicsClientId=be.client
    )
    proj = pb.computeProjectionMatrixFOV(45.0, width / height, 0.02, 5.0, physicsClientId=be.client)
    _, _, rgba, _, _ = pb.getCameraImage(
        width,
        height,
        view,
        proj,
        renderer=pb.ER_TINY_RENDERER,
        lightDirection=[0.4, 0.3, 1.0],
        shadow=1,
        physicsClientId=be.client,
    )
    arr = np.reshape(np.asarray(rgba, dtype=np.uint8), (height, width, 4))[:, :, :3]
    return Image.fromarray(arr, "RGB")


class GifRecorder:
    """Collects a frame every ``every`` control ticks; ``save`` writes an animated GIF."""

    def __init__(self, every: int = 8, width: int = 320, height: int = 240, max_frames: int = 600) -> None:
        self.every = every
        self.width = width
        self.height = height
        self.max_frames = max_frames
        self.frames: list[Any] = []
        self._tick = 0

    def __call__(self, be: Any) -> None:
        self._tick += 1
        if self._tick % self.every == 0 and len(self.frames) < self.max_frames:
            self.frames.append(render_frame(be, self.width, self.height))

    def save(self, path: str, fps: float = 15.0) -> None:
        if not self.frames:
            raise ValueError("no frames recorded")
        self.frames[0].save(
            path,
            save_all=True,
            append_images=self.frames[1:],
            duration=int(1000 / fps),
            loop=0,
            optimize=False,
        )
