"""A PyBullet world of several models: loading, joint and link indices, stepping with hooks, contacts, grips.

The quadruped's :class:`~dedsctl.backends.pybullet.world.PyBulletWorld` is one URDF on a floor; a robot
of several models (two arms, a head, objects on a table) needs them loaded side by side, each joint and
link found by its model's name, a hook every control tick (an experimenter, a recorder), contact forces
on named links (what a load cell would read), and a bounded-force grip on a free object (an
experimenter's hand).  A robot's own world (``robots/dexter/world.py``) subclasses :class:`Scene`
and adds what it measures.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dedsctl.backends.pybullet._pb import pb

Array = NDArray[np.float64]

REST_SPEED = 1e-3  # rad/s and m/s: every joint and free body slower than this is at rest


class Scene:
    """Models in one PyBullet client (DIRECT unless ``gui``), a floor, a clock and tick hooks."""

    def __init__(
        self, time_step: float, control_every: int, gui: bool = False, solver_iterations: int = 100
    ) -> None:
        self.time_step = time_step
        self.control_every = control_every
        self.client = pb.connect(pb.GUI if gui else pb.DIRECT)
        self.time = 0.0
        self.rng = np.random.default_rng(0)
        self.tick_hooks: list[Callable[[Any], None]] = []  # called every control tick, before stepping
        # each agent acting through a tick hook says whether it would leave a world at rest as it is
        self.idle_checks: list[Callable[[], bool]] = []
        self._moving: dict[str, list[int]] = {}  # model -> its non-fixed joints
        self.ids: dict[str, int] = {}
        self.joint_index: dict[str, dict[str, int]] = {}
        self.link_index: dict[str, dict[str, int]] = {}
        self._grips: dict[str, int] = {}  # model -> the constraint holding it
        self._pristine: int | None = None  # the saved state every episode starts from (save_pristine)
        c = self.client
        pb.resetSimulation(physicsClientId=c)
        pb.setGravity(0, 0, -9.81, physicsClientId=c)
        pb.setPhysicsEngineParameter(
            fixedTimeStep=time_step, numSolverIterations=solver_iterations, physicsClientId=c
        )
        plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=c)
        self.floor = pb.createMultiBody(0, plane, physicsClientId=c)

    # -- models -----------------------------------------------------------------------------
    def load(self, name: str, urdf: str, base: Sequence[float], yaw: float = 0.0, fixed: bool = True) -> int:
        """Load model ``name`` from ``urdf`` at ``base`` turned by ``yaw``; index its joints and links."""
        c = self.client
        orn = pb.getQuaternionFromEuler([0.0, 0.0, yaw])
        uid = pb.loadURDF(urdf, list(base), orn, useFixedBase=fixed, physicsClientId=c)
        self.ids[name] = uid
        self.joint_index[name], self.link_index[name] = {}, {}
        self._moving[name] = []
        for j in range(pb.getNumJoints(uid, physicsClientId=c)):
            info = pb.getJointInfo(uid, j, physicsClientId=c)
            self.joint_index[name][info[1].decode()] = j
            self.link_index[name][info[12].decode()] = j
            if info[2] != pb.JOINT_FIXED:
                self._moving[name].append(j)
        return uid

    def joint_positions(self, joints: Sequence[tuple[str, int]]) -> Array:
        """Measured positions of (model, joint index) pairs (one batched query per model)."""
        return self.joint_states(joints)[0]

    def joint_states(self, joints: Sequence[tuple[str, int]]) -> tuple[Array, Array]:
        """Measured positions and velocities of (model, joint index) pairs, in their order.

        One ``getJointStates`` per model rather than one call per joint: the per-tick snapshot
        reads a dozen joints, and each binding call costs about as much as the numbers it returns.
        """
        c = self.client
        by_model: dict[str, list[int]] = {}
        for m, j in joints:
            by_model.setdefault(m, []).append(j)
        got: dict[tuple[str, int], tuple[float, float]] = {}
        for m, idx in by_model.items():
            for j, st in zip(idx, pb.getJointStates(self.ids[m], idx, physicsClientId=c), strict=True):
                got[(m, j)] = (st[0], st[1])
        pos = np.array([got[key][0] for key in joints])
        vel = np.array([got[key][1] for key in joints])
        return pos, vel

    def link_pose(self, model: str, link: str) -> tuple[Array, Array]:
        """World position and rotation matrix of a named link (its URDF frame)."""
        st = pb.getLinkState(
            self.ids[model],
            self.link_index[model][link],
            computeForwardKinematics=1,
            physicsClientId=self.client,
        )
        return np.asarray(st[4]), np.asarray(pb.getMatrixFromQuaternion(st[5])).reshape(3, 3)

    def base_pose(self, model: str) -> tuple[Array, Array]:
        pos, orn = pb.getBasePositionAndOrientation(self.ids[model], physicsClientId=self.client)
        return np.asarray(pos), np.asarray(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)

    # -- episodes start from one state --------------------------------------------------------
    def save_pristine(self) -> None:
        """Remember the simulator's state now (every model loaded, nothing stepped yet)."""
        self._pristine = pb.saveState(physicsClientId=self.client)

    def restore_pristine(self) -> None:
        """Back to the saved state: every grip released, positions, velocities and the contact caches
        restored and the contact pairs made since dropped.  Teleporting joints alone left ≈ 0.2 mm of
        history in a grasp; what remains (joint motors' last impulses, float32 link caches: ≈ 1e-5 rad
        after an action) is why evaluation plays each episode in a fork of an unstepped session
        (dedsctl/learning/episode_pool.py)."""
        c = self.client
        for model in list(self._grips):
            self.release(model)
        if self._pristine is not None:
            pb.restoreState(stateId=self._pristine, physicsClientId=c)
            pb.performCollisionDetection(physicsClientId=c)

    # -- time -------------------------------------------------------------------------------
    def step(self, n: int) -> None:
        """One control tick: the hooks act, then ``n`` physics steps."""
        for hook in self.tick_hooks:
            hook(self)
        for _ in range(n):
            pb.stepSimulation(physicsClientId=self.client)
        self.time += n * self.time_step
        self.after_step()

    def at_rest(self) -> bool:
        """Every joint and body slower than ``REST_SPEED`` and every agent idle: held references leave
        such a world where it is, so an action waiting for its timeout would wait for nothing (the
        runtime's quiescence test)."""
        if not all(check() for check in self.idle_checks):
            return False
        c = self.client
        for name, uid in self.ids.items():
            lin, ang = pb.getBaseVelocity(uid, physicsClientId=c)
            if max(map(abs, (*lin, *ang))) > REST_SPEED:
                return False
            joints = self._moving[name]
            states = pb.getJointStates(uid, joints, physicsClientId=c) if joints else ()
            if any(abs(st[1]) > REST_SPEED for st in states):
                return False
        return True

    def after_step(self) -> None:
        """What a subclass records after every control tick (nothing here)."""

    # -- contacts ---------------------------------------------------------------------------
    def contact_forces(self, model: str, links: Sequence[int]) -> tuple[Array, tuple[frozenset[int], ...]]:
        """Per link of ``model``: the summed normal force of its contacts with other models, and their ids."""
        uid, c = self.ids[model], self.client
        forces, touched = [], []
        for link in links:
            pts = [
                p for p in pb.getContactPoints(bodyA=uid, linkIndexA=link, physicsClientId=c) if p[2] != uid
            ]
            forces.append(sum(p[9] for p in pts))
            touched.append(frozenset(p[2] for p in pts if p[9] > 0.0))
        return np.asarray(forces), tuple(touched)

    # -- a hand that holds a free model -----------------------------------------------------
    def place(self, model: str, pos: Sequence[float], rpy: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        """Put a free model at ``pos``/``rpy`` at rest (released)."""
        self.release(model)
        c, uid = self.client, self.ids[model]
        pb.resetBasePositionAndOrientation(
            uid, list(pos), pb.getQuaternionFromEuler(list(rpy)), physicsClientId=c
        )
        pb.resetBaseVelocity(uid, [0, 0, 0], [0, 0, 0], physicsClientId=c)

    def hold(
        self,
        model: str,
        pos: Sequence[float],
        rpy: Sequence[float] = (0.0, 0.0, 0.0),
        max_force: float = 30.0,
    ) -> None:
        """A constraint pulling a free model to ``pos``/``rpy`` with bounded force (a hand)."""
        c = self.client
        orn = pb.getQuaternionFromEuler(list(rpy))
        if model not in self._grips:
            self._grips[model] = pb.createConstraint(
                self.ids[model],
                -1,
                -1,
                -1,
                pb.JOINT_FIXED,
                [0, 0, 0],
                [0, 0, 0],
                list(pos),
                [0, 0, 0, 1],
                orn,
                physicsClientId=c,
            )
        pb.changeConstraint(self._grips[model], list(pos), orn, maxForce=max_force, physicsClientId=c)

    def release(self, model: str) -> None:
        grip = self._grips.pop(model, None)
        if grip is not None:
            pb.removeConstraint(grip, physicsClientId=self.client)

    def held(self, model: str) -> bool:
        return model in self._grips

    def close(self) -> None:
        if pb.isConnected(self.client):
            pb.disconnect(self.client)
