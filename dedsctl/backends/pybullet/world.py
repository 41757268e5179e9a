"""The PyBullet world: a ground plane and one robot from its URDF, as a :class:`~dedsctl.control.world.World`.

Physics settings (the robot description's ``physics:``), and why the defaults:

* time step 1/240 s (PyBullet's default, for which its contact model is tuned) with
  100-150 solver iterations (the quadruped: 100, docs/robot.md): several loaded point
  contacts need more than the default 50 for the normal forces to settle, and
  predicates read those forces every tick;
* ground and tracked-link lateral friction 1.0 (rubber on a floor), small rolling and
  spinning friction on the tracked links so that a sphere foot neither rolls nor
  pivots freely -- a planted foot must stay put while the body turns over it;
* joints are position servos (POSITION_CONTROL) with a torque limit and gains for a
  stiff but not explosive response; the runtime only sets references, physics decides.

It knows the robot's joints and tracked links by name and nothing else about it.
"""

from __future__ import annotations

import contextlib
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from dedsctl.backends.pybullet._pb import pb
from dedsctl.backends.robots import PhysicsSettings
from dedsctl.control.world import Configuration, WorldState

Array = NDArray[np.float64]


class PyBulletWorld:
    """One robot on a plane in a PyBullet client (DIRECT unless ``gui``)."""

    def __init__(
        self,
        urdf: str,
        joints: Sequence[str],
        links: Sequence[str],
        physics: PhysicsSettings,
        gui: bool = False,
    ) -> None:
        self.physics = physics
        self.time_step = physics.time_step
        self.control_every = physics.control_every
        self.client = pb.connect(pb.GUI if gui else pb.DIRECT)
        self.steps = 0
        c = self.client
        pb.resetSimulation(physicsClientId=c)
        pb.setGravity(0, 0, -physics.gravity, physicsClientId=c)
        pb.setPhysicsEngineParameter(
            fixedTimeStep=physics.time_step, numSolverIterations=physics.solver_iterations, physicsClientId=c
        )
        col = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=c)
        vis = pb.createVisualShape(
            pb.GEOM_BOX, halfExtents=[2, 2, 0.0005], rgbaColor=[0.82, 0.84, 0.86, 1], physicsClientId=c
        )
        self.plane = pb.createMultiBody(0, col, vis, basePosition=[0, 0, 0], physicsClientId=c)
        pb.changeDynamics(self.plane, -1, lateralFriction=physics.friction, physicsClientId=c)
        self.body = pb.loadURDF(
            urdf, [0, 0, 1], useFixedBase=False, flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c
        )
        joint_ids: dict[str, int] = {}
        link_ids: dict[str, int] = {}
        masses = [pb.getDynamicsInfo(self.body, -1, physicsClientId=c)[0]]
        for j in range(pb.getNumJoints(self.body, physicsClientId=c)):
            info = pb.getJointInfo(self.body, j, physicsClientId=c)
            joint_ids[info[1].decode()] = j
            link_ids[info[12].decode()] = j
            masses.append(pb.getDynamicsInfo(self.body, j, physicsClientId=c)[0])
        self.masses = np.asarray(masses)
        self._mass_list = masses
        self._total_mass = self.masses.sum()
        self.joint_ids = [joint_ids[n] for n in joints]
        self.link_ids = [link_ids[n] for n in links]
        self._link_pos = {lid: k for k, lid in enumerate(self.link_ids)}
        self._all_links = list(range(len(masses) - 1))
        info = pb.getDynamicsInfo(self.body, -1, physicsClientId=c)
        self._inv_inertial = pb.invertTransform(info[3], info[4])  # link frame from the inertial frame
        self._inertial = (info[3], info[4])
        for lid in self.link_ids:
            pb.changeDynamics(
                self.body,
                lid,
                lateralFriction=physics.friction,
                rollingFriction=physics.rolling_friction,
                spinningFriction=physics.spinning_friction,
                physicsClientId=c,
            )
        n = len(self.joint_ids)
        self._forces = [physics.motor_force] * n
        self._kp = [physics.position_gain] * n
        self._kd = [physics.velocity_gain] * n

    # -- World -----------------------------------------------------------------------------
    def snapshot(self) -> WorldState:
        c, body = self.client, self.body
        pos, orn = pb.getBasePositionAndOrientation(body, physicsClientId=c)
        p, o = pb.multiplyTransforms(pos, orn, *self._inv_inertial)
        rot = np.array(pb.getMatrixFromQuaternion(o)).reshape(3, 3)
        states = pb.getLinkStates(body, self._all_links, computeForwardKinematics=1, physicsClientId=c)
        # the mass-weighted mean of the links' COMs, summed link by link on floats (one snapshot
        # per control tick: numpy's per-call cost on 13 points was the cost)
        (m0, *ms), (x, y, z) = self._mass_list, pos
        cx, cy, cz = m0 * x, m0 * y, m0 * z
        for m, s in zip(ms, states, strict=True):
            x, y, z = s[0]
            cx, cy, cz = cx + m * x, cy + m * y, cz + m * z
        com = np.array([cx, cy, cz]) / self._total_mass
        links = np.array([states[lid][4] for lid in self.link_ids]).reshape(len(self.link_ids), 3)
        forces = np.zeros(len(self.link_ids))
        other = False
        for cp in pb.getContactPoints(body, self.plane, physicsClientId=c):
            k = self._link_pos.get(cp[3])
            if k is not None:
                forces[k] += cp[9]
            elif cp[9] > 1e-6:
                other = True
        q = np.array([s[0] for s in pb.getJointStates(body, self.joint_ids, physicsClientId=c)])
        return WorldState(
            time=self.steps * self.time_step,
            q=q,
            base_pos=np.asarray(p),
            base_rot=rot,
            com=com,
            links=links,
            link_forces=forces,
            other_contact=other,
        )

    def apply_joint_references(self, q_ref: Array) -> None:
        pb.setJointMotorControlArray(
            self.body,
            self.joint_ids,
            pb.POSITION_CONTROL,
            targetPositions=q_ref.tolist(),
            forces=self._forces,
            positionGains=self._kp,
            velocityGains=self._kd,
            physicsClientId=self.client,
        )

    def step(self, n: int) -> None:
        for _ in range(n):
            pb.stepSimulation(physicsClientId=self.client)
        self.steps += n

    def at_rest(self) -> bool:
        """Never claimed: the quadruped's actions end at their convergence event or timeout, as the gait
        figures of docs/robot.md were measured (its settle window already follows touch-down)."""
        return False

    def reset(self, configuration: Configuration) -> None:
        c = self.client
        cy, sy = np.cos(configuration.base_yaw / 2), np.sin(configuration.base_yaw / 2)
        orn = [0.0, 0.0, float(sy), float(cy)]
        inertial_w = pb.multiplyTransforms(np.asarray(configuration.base_pos).tolist(), orn, *self._inertial)
        pb.resetBasePositionAndOrientation(self.body, inertial_w[0], inertial_w[1], physicsClientId=c)
        pb.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0], physicsClientId=c)
        for k, j in enumerate(self.joint_ids):
            pb.resetJointState(self.body, j, float(configuration.q[k]), 0.0, physicsClientId=c)
        self.steps = 0

    def close(self) -> None:
        if self.client is not None and self.client >= 0:
            with contextlib.suppress(pb.error):
                pb.disconnect(physicsClientId=self.client)
            self.client = -1
