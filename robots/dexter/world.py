"""Dexter's PyBullet world: the bodies, the motor units, and one snapshot of everything measured.

The world owns the simulator; laws and predicates read only :class:`DexterState`, one immutable
snapshot per control tick.  What the snapshot holds and how it is measured, and why:

* joint positions of every resource (head, left arm, left fingers), in the resources' order;
* the left hand (``panda_grasptarget``) pose and the manipulator Jacobian at the measured joints
  (PyBullet's, so the controllers use the kinematics that is simulated);
* fingertip forces: the summed normal force of every contact of each finger link with another body
  -- the Panda has no load cells, contact forces are what a load cell would read;
* visual blobs per feature: each entity that carries a feature is seen by a camera when it is in
  front of it, on its image, not occluded (a ray from the camera centre to the entity must hit the
  entity first: ``rayTestBatch``), large enough (its projected area at the analytic resolution) and,
  for ``motion``, moving.  Image coordinates come from the analytic stereo pair
  (:mod:`dedsctl.control.vision`) with seeded pixel noise; the rendered segmentation images
  (:meth:`DexterWorld.segmentation`) are the check that the analytic camera is the simulated one.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dedsctl.backends.pybullet._pb import pb
from dedsctl.backends.pybullet.camera import Blob, Entity
from dedsctl.backends.pybullet.scene import Scene
from dedsctl.control.vision import StereoCamera
from dedsctl.control.world import Configuration, WorldState

from . import sensors
from .settings import DexterSettings

Array = NDArray[np.float64]

ARM_FORCE = (87.0,) * 4 + (12.0,) * 3  # N m, the Panda's joint effort limits
FINGER_FORCE = 20.0  # N, the Panda's finger effort limit


@dataclass(frozen=True)
class DexterState(WorldState):
    """Everything measured at one instant: the runtime's fields (the base is the fixed torso at the neck,
    ``links`` the left hand) and the humanoid's own."""

    hand_pos: Array  # (3,) left grasp target
    hand_rot: Array  # (3, 3)
    arm_jacobian: Array  # (6, 7): linear rows then angular rows, left arm joints
    fingertip_forces: Array  # (2,) N
    finger_contact_bodies: tuple[frozenset[int], frozenset[int]]
    ball_pos: Array
    ball_rot: Array
    ball_vel: Array
    blobs: dict[str, tuple[Blob, ...]]
    stereo: StereoCamera
    ball_uid: int

    def fingerprint(self) -> tuple[float, ...]:
        """The joints and where the ball is: a replayed episode must end with both equal."""
        return (*super().fingerprint(), *(float(v) for v in self.ball_pos))


class DexterWorld(Scene):
    """The humanoid's world in PyBullet (DIRECT unless ``gui``): the generic scene of several models."""

    def __init__(self, settings: DexterSettings, gui: bool = False) -> None:
        super().__init__(
            settings.time_step, settings.control_every, gui=gui, solver_iterations=settings.solver_iterations
        )
        self.settings = settings
        self._trail: deque[tuple[float, tuple[float, float, float]]] = deque()  # the ball's recent positions
        self._motion: tuple[float, float] | None = None  # (time, ball_motion()) of the last evaluation
        self._stereo: tuple[tuple[float, float], StereoCamera] | None = None  # the last head posture's pair
        self.window_disc: Entity | None = None  # the fixed window, measured once (sensors.window_entity)
        self._motors: list[tuple[int, list[int], list[int], list[float], list[float]]] | None = None
        self._build()

    # -- construction -----------------------------------------------------------------------
    def _build(self) -> None:
        c, s = self.client, self.settings
        here = s.path.parent
        self.load("robot", str(s.head_urdf), s.head.neck, fixed=True)
        for name, b in s.bodies.items():
            self.load(name, b.resolve(here), b.base, b.yaw, fixed=not b.free)
        self.joints = [
            (res.body, self.joint_index[res.body][j]) for res in s.resources.values() for j in res.joints
        ]
        self.columns: dict[str, slice] = {}
        k = 0
        for name, res in s.resources.items():
            self.columns[name] = slice(k, k + len(res.joints))
            k += len(res.joints)
        arm = self.ids["left_arm"]
        self.arm_joints = [self.joint_index["left_arm"][f"panda_joint{i}"] for i in range(1, 8)]
        self.finger_joints = [self.joint_index["left_arm"][f"panda_finger_joint{i}"] for i in (1, 2)]
        self.movable = self.arm_joints + self.finger_joints  # calculateJacobian wants every movable joint
        self.hand_link = self.link_index["left_arm"]["panda_grasptarget"]
        self.finger_links = [
            self.link_index["left_arm"][n] for n in ("panda_leftfinger", "panda_rightfinger")
        ]
        self.patch_link = self.link_index["ball"]["blue_patch"]
        # one batched joint query per tick: the resources' joints, then the arm's movable joints
        # calculateJacobian needs (the same joints, read once)
        self._query = list(dict.fromkeys([*self.joints, *(("left_arm", j) for j in self.movable)]))
        where = {key: k for k, key in enumerate(self._query)}
        self._q_rows = np.array([where[key] for key in self.joints])
        self._movable_rows = np.array([where[("left_arm", j)] for j in self.movable])
        mu = s.friction
        for link in self.finger_links:
            pb.changeDynamics(arm, link, lateralFriction=mu, spinningFriction=0.01, physicsClientId=c)
        pb.changeDynamics(
            self.ids["ball"],
            -1,
            lateralFriction=mu,
            rollingFriction=s.ball_rolling_friction,
            spinningFriction=0.001,
            physicsClientId=c,
        )
        pb.changeDynamics(self.ids["table"], -1, lateralFriction=mu, physicsClientId=c)
        self.save_pristine()

    # -- motor units ------------------------------------------------------------------------
    def home_q(self) -> Array:
        """The resources' joints at the home posture (head home, left arm home, fingers open)."""
        s = self.settings
        parts = {"head": s.head_home, "left_arm": s.arm_home, "left_hand": (s.finger_open, s.finger_open)}
        return np.concatenate([np.asarray(parts[name], dtype=float) for name in s.resources])

    def apply_joint_references(self, q_ref: Array) -> None:
        """Position references to every resource joint: one motor call per model, its joint indices,
        effort limits and gains fixed once (``_motor_groups``)."""
        c = self.client
        refs = [float(v) for v in q_ref]
        for uid, rows, idx, forces, gains in self._motor_groups():
            pb.setJointMotorControlArray(
                uid,
                idx,
                pb.POSITION_CONTROL,
                targetPositions=[refs[k] for k in rows],
                forces=forces,
                positionGains=gains,
                physicsClientId=c,
            )

    def _motor_groups(self) -> list[tuple[int, list[int], list[int], list[float], list[float]]]:
        """Per model with resource joints: its id, the rows of q_ref, joint indices, forces and gains."""
        if self._motors is None:
            by_body: dict[str, tuple[list[int], list[int]]] = {}
            for k, (body, j) in enumerate(self.joints):
                rows, idx = by_body.setdefault(body, ([], []))
                rows.append(k)
                idx.append(j)
            gain = self.settings.finger_position_gain
            self._motors = [
                (self.ids[body], rows, idx, [self._force(body, j) for j in idx],
                 [gain if j in self.finger_joints and body == "left_arm" else 0.1 for j in idx])
                for body, (rows, idx) in by_body.items()
            ]
        return self._motors

    def _force(self, body: str, j: int) -> float:
        if body == "robot":
            return 20.0
        if j in self.finger_joints:
            return FINGER_FORCE
        return ARM_FORCE[self.arm_joints.index(j)] if j in self.arm_joints else 87.0

    def after_step(self) -> None:
        pos = pb.getBasePositionAndOrientation(self.ids["ball"], physicsClientId=self.client)[0]
        self._trail.append((self.time, tuple(pos)))  # tuples: math.dist over ~30 of them beats numpy
        while self._trail and self._trail[0][0] < self.time - self.settings.motion_window:
            self._trail.popleft()

    def ball_motion(self) -> float:
        """How far the ball has been from where it is now within the last ``motion_window`` s (m).

        A motion cue is a region that moves; a detector integrates over a window, so a waved object
        does not vanish at the turning points of its path.
        """
        if not self._trail:
            return 0.0
        if self._motion is not None and self._motion[0] == self.time:
            return self._motion[1]  # the trail changes only when the world steps (or is cleared)
        now = self._trail[-1][1]
        motion = max(math.dist(p, now) for _, p in self._trail)
        self._motion = (self.time, motion)
        return motion

    def reset_robot(self, q: Array, seed: int | None = None) -> None:
        """Teleport every resource (and the idle right arm, to home) to ``q`` at rest; time restarts."""
        c = self.client
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.restore_pristine()  # no history: contact caches and the ball start as after loading
        for (body, j), qj in zip(self.joints, q, strict=True):
            pb.resetJointState(self.ids[body], j, float(qj), 0.0, physicsClientId=c)
        right = self.ids["right_arm"]
        for i, qj in enumerate(self.settings.arm_home):
            j = self.joint_index["right_arm"][f"panda_joint{i + 1}"]
            pb.resetJointState(right, j, qj, 0.0, physicsClientId=c)
            pb.setJointMotorControl2(right, j, pb.POSITION_CONTROL, qj, force=ARM_FORCE[i], physicsClientId=c)
        self.apply_joint_references(q)
        self.time = 0.0
        self._trail.clear()
        self._motion = None

    def reset(self, configuration: Configuration) -> None:
        """The runtime's reset: every resource to ``configuration.q`` at rest (the torso never moves)."""
        self.reset_robot(np.asarray(configuration.q, dtype=float))

    # -- the ball, as the experimenter handles it -------------------------------------------
    def place_ball(self, pos: Array, rpy: Array = (0.0, 0.0, 0.0)) -> None:
        """Put the ball at ``pos`` at rest (released)."""
        self.place("ball", pos, rpy)
        self._trail.clear()
        self._motion = None

    def hold_ball(self, pos: Array, rpy: Array = (0.0, 0.0, 0.0), max_force: float = 30.0) -> None:
        """The experimenter's hand: a constraint pulling the ball to ``pos``/``rpy`` (with bounded force)."""
        self.hold("ball", pos, rpy, max_force)

    def release_ball(self) -> None:
        self.release("ball")

    @property
    def holding(self) -> bool:
        return self.held("ball")

    # -- measurement ------------------------------------------------------------------------
    def q_measured(self) -> Array:
        return self.joint_positions(self.joints)

    def stereo(self, q_head: Array) -> StereoCamera:
        """The analytic pair at head posture ``q_head`` (the last one is kept: a held head is common)."""
        key = (float(q_head[0]), float(q_head[1]))
        if self._stereo is None or self._stereo[0] != key:
            self._stereo = (key, self.settings.head.stereo(q_head))
        return self._stereo[1]

    def camera_link_poses(self) -> list[tuple[Array, Array]]:
        """The simulated optical frames (position, rotation) of the left and right camera links."""
        return [self.link_pose("robot", side) for side in ("left_camera", "right_camera")]

    def fingertip_forces(self) -> tuple[Array, tuple[frozenset[int], frozenset[int]]]:
        forces, touched = self.contact_forces("left_arm", self.finger_links)
        return forces, (touched[0], touched[1])

    def blobs(self, stereo: StereoCamera) -> dict[str, tuple[Blob, ...]]:
        return sensors.blobs(self, stereo)

    def snapshot(self) -> DexterState:
        c = self.client
        pos = self.joint_positions(self._query)
        q = pos[self._q_rows]
        arm = self.ids["left_arm"]
        hand = pb.getLinkState(arm, self.hand_link, computeForwardKinematics=1, physicsClientId=c)
        q9 = [float(v) for v in pos[self._movable_rows]]
        lin, ang = pb.calculateJacobian(
            arm, self.hand_link, [0.0, 0.0, 0.0], q9, [0.0] * 9, [0.0] * 9, physicsClientId=c
        )
        jac = np.vstack([np.asarray(lin)[:, :7], np.asarray(ang)[:, :7]])
        forces, touched = self.fingertip_forces()
        bpos, born = pb.getBasePositionAndOrientation(self.ids["ball"], physicsClientId=c)
        bvel = pb.getBaseVelocity(self.ids["ball"], physicsClientId=c)[0]
        stereo = self.stereo(q[self.columns["head"]])
        neck = np.asarray(self.settings.head.neck, dtype=float)
        return DexterState(
            time=self.time,
            q=q,
            base_pos=neck,
            base_rot=np.eye(3),
            com=neck,
            links=np.asarray(hand[4])[None, :],
            link_forces=np.zeros(1),
            other_contact=False,
            hand_pos=np.asarray(hand[4]),
            hand_rot=np.asarray(pb.getMatrixFromQuaternion(hand[5])).reshape(3, 3),
            arm_jacobian=jac,
            fingertip_forces=forces,
            finger_contact_bodies=touched,
            ball_pos=np.asarray(bpos),
            ball_rot=np.asarray(pb.getMatrixFromQuaternion(born)).reshape(3, 3),
            ball_vel=np.asarray(bvel),
            blobs=self.blobs(stereo),
            stereo=stereo,
            ball_uid=self.ids["ball"],
        )

    # -- pictures (the check of the analytic camera) ----------------------------------------------
    def camera_image(self, stereo: StereoCamera, side: int, size: tuple[int, int] | None = None):
        return sensors.camera_image(self, stereo, side, size)

    def mask(self, seg: Array, entity: str) -> NDArray[np.bool_]:
        return sensors.mask(self, seg, entity)

    mask_centroid = staticmethod(sensors.mask_centroid)
