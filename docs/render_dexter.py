"""Render docs/dexter.png: Dexter holding the ball after cond ◁ track(blue), and its left camera's view.

Headless (TinyRenderer): ``python docs/render_dexter.py`` from the repository root.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from dedsctl.backends.programs import load_programs
from dedsctl.backends.pybullet._pb import pb
from dedsctl.robots.dexter.session import DexterSession
from dedsctl.robots.dexter.settings import load_settings

ROOT = Path(__file__).resolve().parents[1]
DEXTER = ROOT / "robots" / "dexter"


def main() -> None:
    session = DexterSession(load_settings(DEXTER / "robot.yaml"), 3, load_programs(DEXTER / "programs.yaml"))
    episode = 0
    while session.reset(episode).mode != "table":  # the first episode with the ball on the table
        episode += 1
    session.run_program("ReachGrab")
    session.execute("cond(saturated)->left_arm ◁ track(blue)->head")
    world = session.world
    c = world.client
    view = pb.computeViewMatrixFromYawPitchRoll([0.2, 0.0, 0.9], 1.9, 130, -25, 0, 2, physicsClientId=c)
    proj = pb.computeProjectionMatrixFOV(45, 480 / 360, 0.05, 8, physicsClientId=c)
    _, _, rgba, _, _ = pb.getCameraImage(
        480,
        360,
        view,
        proj,
        renderer=pb.ER_TINY_RENDERER,
        lightDirection=[0.4, 0.3, 1],
        shadow=1,
        physicsClientId=c,
    )
    side = Image.fromarray(np.reshape(np.asarray(rgba, dtype=np.uint8), (360, 480, 4))[:, :, :3])
    rgb, _ = world.camera_image(world.snapshot().stereo, 0, (480, 360))
    both = Image.new("RGB", (960, 360))
    both.paste(side, (0, 0))
    both.paste(Image.fromarray(rgb), (480, 0))
    both.save(ROOT / "docs" / "dexter.png")
    session.close()


if __name__ == "__main__":
    main()
