"""The scripted experimenter of Hart, Sen & Grupen §VI: what is presented to Dexter in each episode.

Every episode starts with :meth:`Experimenter.begin` drawing, from a seeded generator, what the
experimenter does (the probabilities and places are settings in ``robots/dexter/robot.yaml``):

* stage 1 (SACCADETRACK): with probability ``present`` (≈ 0.3) the experimenter holds the ball at a
  direction outside the robot's home field of view and waves it (the *motion* cue); otherwise
  nothing moves and the ball waits out of sight;
* stage 2 (REACHGRAB): with probability ``graspable`` (0.25) a graspable object -- the red ball --
  is handed to the robot (held still within reach until the robot's grasp holds) or placed on the
  table; the window, a saturated distractor out of reach, is always there;
* stage 3 (VISUALINSPECT): with probability ``close`` (0.25) the ball is held close to the cameras
  with its blue patch facing them (the patch is visible at once); otherwise it lies on the table
  with the patch towards the robot, too small to be seen from there until the ball is brought closer.

Each of these first decisions takes one uniform; in training it may come from a schedule over the
stage's episodes instead (``presentation``: dedsctl/learning/episodic.py ``presentation_strata``, so
that p is the share of the episodes that present), every other draw staying the seed's.

``achievable`` records whether what the stage's goal needs was presented (the simulate command
reports success over achievable episodes).  The experimenter acts only through the world's ball
handling (a bounded-force constraint, like a hand), every control tick (:meth:`tick`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dedsctl.backends.pybullet._pb import pb

from .sensors import BALL_RADIUS
from .world import DexterWorld

Array = NDArray[np.float64]


def facing_rpy(ball: Array, towards: Array) -> Array:
    """Roll, pitch, yaw of the ball that point its blue patch (its +x pole) at ``towards``."""
    n = np.asarray(towards, dtype=float) - np.asarray(ball, dtype=float)
    n /= np.linalg.norm(n)
    return np.array([0.0, -math.asin(float(np.clip(n[2], -1.0, 1.0))), math.atan2(n[1], n[0])])


@dataclass
class Presentation:
    """What one episode presents."""

    stage: int
    achievable: bool
    mode: str  # "absent", "waved", "handed", "table", "close"
    point: Array  # where the ball is put or held (its centre)
    rpy: Array


class Experimenter:
    """Presents and moves the ball; ``settings`` is the ``experimenter`` mapping of robot.yaml."""

    def __init__(self, settings: dict[str, Any], stage: int) -> None:
        if stage not in (1, 2, 3):
            raise ValueError(f"stage must be 1, 2 or 3, got {stage}")
        self.cfg = settings
        self.stage = stage
        self.presentation: Presentation | None = None
        self._t0 = 0.0
        self._grip_time = 0.0

    # -- an episode -------------------------------------------------------------------------
    def draw(self, rng: np.random.Generator, world: DexterWorld, presentation: float | None = None
             ) -> Presentation:
        """This episode's presentation from ``rng``.  Each stage decides first, with one uniform u,
        whether it presents (stage 1: the cue, u < ``present``; stage 2: a graspable object, u <
        ``graspable``; stage 3: close to the cameras, u < ``close``); ``presentation`` replaces that u
        (a training schedule), the draw itself is still taken so the rest of the episode's draws stay."""
        c = self.cfg
        park = np.asarray(c["park"], dtype=float)
        rand_rpy = rng.uniform(-math.pi, math.pi, 3)
        eyes = world.settings.head.stereo(world.settings.head_home).gaze_point(0.0)
        u = float(rng.random())
        if presentation is not None:
            u = float(presentation)
        if self.stage == 1:
            s = c["stage1"]
            if u >= s["present"]:
                return Presentation(1, False, "absent", park, rand_rpy)
            pan, tilt = np.asarray(s["direction"]) + rng.uniform(-s["spread"], s["spread"], 2)
            dist = rng.uniform(*s["distance"])
            point = world.settings.head.stereo([pan, tilt]).gaze_point(dist)
            return Presentation(1, True, "waved", point, rand_rpy)
        if self.stage == 2:
            s = c["stage2"]
            if u >= s["graspable"]:
                return Presentation(2, False, "absent", park, rand_rpy)
            if rng.random() < s["handed"]:
                point = np.array([rng.uniform(*r) for r in s["hand"]])
                return Presentation(2, True, "handed", point, rand_rpy)
            x, y = (rng.uniform(*r) for r in s["table"])
            return Presentation(2, True, "table", np.array([x, y, self._table_z(world)]), rand_rpy)
        s = c["stage3"]
        if u < s["close"]:
            point = world.settings.head.stereo(world.settings.head_home).gaze_point(s["close_distance"])
            return Presentation(3, True, "close", point, facing_rpy(point, eyes))
        x, y = (rng.uniform(*r) for r in s["table"])
        point = np.array([x, y, self._table_z(world)])
        return Presentation(3, True, "table", point, facing_rpy(point, eyes))

    @staticmethod
    def _table_z(world: DexterWorld) -> float:
        table = world.ids["table"]
        return float(pb.getAABB(table, -1, physicsClientId=world.client)[1][2]) + BALL_RADIUS + 0.001

    def begin(self, world: DexterWorld, rng: np.random.Generator, presentation: float | None = None
              ) -> Presentation:
        """Draw this episode's presentation (:meth:`draw`) and set the ball up; returns it."""
        p = self.draw(rng, world, presentation)
        self.presentation = p
        self._t0 = world.time
        self._grip_time = 0.0
        world.place_ball(p.point, p.rpy)
        if p.mode != "table":
            world.hold_ball(p.point, p.rpy)
        return p

    # -- every control tick -----------------------------------------------------------------
    def idle(self, world: DexterWorld) -> bool:
        """Whether :meth:`tick` leaves a world at rest as it is (the runtime's quiescence test): not while
        waving, nor while a handed object's release is being timed."""
        p = self.presentation
        if p is None or not world.holding:
            return True
        return p.mode != "waved" and self._grip_time == 0.0

    def tick(self, world: DexterWorld) -> None:
        p = self.presentation
        if p is None or not world.holding:
            return
        if p.mode == "waved":
            s = self.cfg["stage1"]
            t = world.time - self._t0
            offset = s["amplitude"] * math.sin(2 * math.pi * s["frequency"] * t)
            world.hold_ball(p.point + np.array([0.0, offset, 0.0]), p.rpy)
        elif p.mode in ("handed", "close"):
            forces, _ = world.fingertip_forces()
            dt = world.time_step * world.control_every
            self._grip_time = self._grip_time + dt if np.all(forces >= self.cfg["release_force"]) else 0.0
            if self._grip_time >= 0.2:
                world.release_ball()  # the robot holds it: let go
