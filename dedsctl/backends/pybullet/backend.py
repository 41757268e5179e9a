"""The PyBullet backend: executes composites on the simulated quadruped, observes predicates.

Physics settings, and why:

* time step 1/240 s (PyBullet's default, for which its contact model is tuned) with
  150 solver iterations: four point contacts carrying a 1.6 kg body need more than
  the default 50 for the normal forces to settle, and the tripod predicates read
  those contacts every control tick;
* foot and ground lateral friction 1.0 (rubber on a floor), small rolling and
  spinning friction so that a sphere foot neither rolls nor pivots freely -- a
  planted foot must stay put while the body turns over it, otherwise "yaw" would be
  measured from slipping rather than from the gait;
* joints are position servos (PyBullet POSITION_CONTROL) with a 3 N m torque limit
  and gains chosen for a stiff but not explosive response; the controllers only set
  references, physics decides what happens.
* the control tick is every 2 physics steps (120 Hz); predicates are computed at
  every control tick from link states and contact points, and the observed state is
  the majority over the last ``observe_window`` s of a short settling period.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dedsctl.backends.base import Observation, StepResult
from dedsctl.backends.pybullet._pb import pb
from dedsctl.backends.pybullet.laws import IMPLEMENTATIONS, Law, TripodContact, YawConditioning
from dedsctl.backends.pybullet.model import PredicateDef, leg_models
from dedsctl.backends.robots import RobotDescription
from dedsctl.control.composition import prioritized_increment
from dedsctl.control.geometry import triangle_margin
from dedsctl.control.potentials import ConditioningPotential
from dedsctl.control.predicates import ConvergenceMonitor
from dedsctl.errors import Position, UserError

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PhysicsSettings:
    time_step: float = 1.0 / 240.0
    solver_iterations: int = 150
    control_every: int = 2  # physics steps per control tick
    friction: float = 1.0
    motor_force: float = 3.0  # N m
    position_gain: float = 0.3
    velocity_gain: float = 1.0
    contact_force: float = 0.3  # N of normal force for a foot to count as in contact
    contact_gap: float = 0.0015  # m: a foot this close to the ground counts as in contact
    seek_rate: float = 0.01  # m/s: stance compliance, lowering an unloaded planted foot
    max_seek: float = 0.008  # m: at most this far below its placement


@dataclass(frozen=True)
class ExecutionSettings:
    timeout: float = 2.5  # s of simulated time per action
    settle: float = 0.15  # s of holding after the convergence event before observing
    observe_window: float = 0.1  # s over which each predicate's majority is taken
    conv_window: float = 0.12  # s window of the phidot slope fit
    conv_eps: float = -1e-4  # phidot >= eps counts as converged (per unit of phi per s)
    min_time: float = 0.15  # s before a convergence event is accepted
    fall_tilt: float = 0.3  # rad of body tilt that counts as a fall (supervised swings stay below 0.1)
    cond_tol: float = 0.04  # rad: p5 holds if no rotation by +-cond_tol improves phi2


def _rotz(psi: float) -> Array:
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class PyBulletBackend:
    """A :class:`~dedsctl.backends.base.Backend` on PyBullet (DIRECT mode unless ``gui``)."""

    def __init__(
        self,
        robot: RobotDescription,
        predicates: Sequence[PredicateDef],
        seed: int = 0,
        gui: bool = False,
        physics: PhysicsSettings | None = None,
        execution: ExecutionSettings | None = None,
    ) -> None:
        self.robot = robot
        self.pred_defs = tuple(predicates)
        self.predicates = tuple(d.name for d in self.pred_defs)
        self.physics = physics or PhysicsSettings()
        self.exe = execution or ExecutionSettings()
        self.seed = seed
        self.leg_names = list(robot.legs)
        if len(self.leg_names) != 4:
            raise UserError(
                f"the PyBullet quadruped backend needs 4 leg resources, got {len(self.leg_names)}",
                Position(str(robot.path)),
            )
        self._check_laws()
        models = leg_models(robot)
        self.legs = [models[n] for n in self.leg_names]
        st = robot.stance
        self.body_height = float(st.get("body_height", 0.12))
        self.foot_radius = float(st.get("foot_radius", 0.012))
        self.foot_reach = tuple(float(v) for v in st.get("foot_reach", (0.07, 0.165)))
        self.swing_clearance = float(st.get("swing_clearance", 0.035))
        self.margin = float(st.get("stability_margin", 0.012))
        self.swing_speed = float(st.get("swing_speed", 0.30))
        self.retarget_footholds = bool(st.get("retarget_footholds", False))
        self.foothold_yaw_margin = float(st.get("foothold_yaw_margin", 0.12))
        self.ground_z_body = self.foot_radius - self.body_height
        lm = self.legs[0]
        self.conditioning = ConditioningPotential(lm.jacobian, lm.lower, lm.upper, beta=1.0)
        self.client = pb.connect(pb.GUI if gui else pb.DIRECT)
        self.sim_steps_total = 0
        self._build_world()
        self.moving_legs: set[int] = set()
        self.on_tick: Callable[[PyBulletBackend], None] | None = None  # e.g. a frame grabber
        self.reset(seed)

    # -- setup -----------------------------------------------------------------------------
    def _check_laws(self) -> None:
        pos = Position(str(self.robot.path))
        res = self.robot.resource_names()
        for d in self.pred_defs:
            impl = self.robot.laws.get(d.law)
            if impl is None:
                raise UserError(
                    f"spec law '{d.law}' (predicate {d.name}) has no implementation in robot "
                    f"'{self.robot.name}'",
                    pos,
                )
            if impl not in IMPLEMENTATIONS:
                raise UserError(
                    f"robot binds law '{d.law}' to unknown implementation '{impl}' "
                    f"(known: {', '.join(sorted(IMPLEMENTATIONS))})",
                    pos,
                )
            for r in d.inputs:
                if r not in res:
                    raise UserError(
                        f"predicate {d.name} uses resource '{r}' that robot '{self.robot.name}' "
                        "does not bind",
                        pos,
                    )

    def _build_world(self) -> None:
        c = self.client
        ph = self.physics
        pb.resetSimulation(physicsClientId=c)
        pb.setGravity(0, 0, -9.81, physicsClientId=c)
        pb.setPhysicsEngineParameter(
            fixedTimeStep=ph.time_step, numSolverIterations=ph.solver_iterations, physicsClientId=c
        )
        col = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=c)
        vis = pb.createVisualShape(
            pb.GEOM_BOX, halfExtents=[2, 2, 0.0005], rgbaColor=[0.82, 0.84, 0.86, 1], physicsClientId=c
        )
        self.plane = pb.createMultiBody(0, col, vis, basePosition=[0, 0, 0], physicsClientId=c)
        pb.changeDynamics(self.plane, -1, lateralFriction=ph.friction, physicsClientId=c)
        self.body = pb.loadURDF(
            str(self.robot.urdf),
            [0, 0, self.body_height],
            useFixedBase=False,
            flags=pb.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=c,
        )
        names: dict[str, int] = {}
        links: dict[str, int] = {}
        self.masses = [pb.getDynamicsInfo(self.body, -1, physicsClientId=c)[0]]
        for j in range(pb.getNumJoints(self.body, physicsClientId=c)):
            info = pb.getJointInfo(self.body, j, physicsClientId=c)
            names[info[1].decode()] = j
            links[info[12].decode()] = j
            self.masses.append(pb.getDynamicsInfo(self.body, j, physicsClientId=c)[0])
        self.masses_arr = np.asarray(self.masses)
        self.joint_ids = [names[n] for leg in self.robot.legs.values() for n in leg.joints]
        self.foot_ids = [links[leg.foot] for leg in self.robot.legs.values()]
        self.link_count = len(self.masses) - 1
        info = pb.getDynamicsInfo(self.body, -1, physicsClientId=c)
        self.base_inertial = (info[3], info[4])  # inertial frame in the link frame
        for f in self.foot_ids:
            pb.changeDynamics(
                self.body,
                f,
                lateralFriction=ph.friction,
                rollingFriction=0.0005,
                spinningFriction=0.001,
                physicsClientId=c,
            )

    # -- state -----------------------------------------------------------------------------
    @staticmethod
    def leg_slice(i: int) -> slice:
        return slice(3 * i, 3 * i + 3)

    def body_ref_transform(self) -> tuple[Array, Array]:
        return self.body_pos_ref, _rotz(self.yaw_ref)

    def body_pose(self) -> tuple[Array, Array]:
        """Measured pose of the body *link frame* (not its inertial frame)."""
        c = self.client
        pos, orn = pb.getBasePositionAndOrientation(self.body, physicsClientId=c)
        inv_pos, inv_orn = pb.invertTransform(*self.base_inertial)
        p, o = pb.multiplyTransforms(pos, orn, inv_pos, inv_orn)
        return np.asarray(p), np.asarray(pb.getMatrixFromQuaternion(o)).reshape(3, 3)

    def q_measured(self) -> Array:
        states = pb.getJointStates(self.body, self.joint_ids, physicsClientId=self.client)
        return np.array([s[0] for s in states])

    def _link_states(self) -> list[Any]:
        return pb.getLinkStates(
            self.body, list(range(self.link_count)), computeForwardKinematics=1, physicsClientId=self.client
        )

    def com_world(self) -> Array:
        pos, _ = pb.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        pts = [pos] + [s[0] for s in self._link_states()]
        return (self.masses_arr[:, None] * np.asarray(pts)).sum(axis=0) / self.masses_arr.sum()

    def feet_world(self) -> Array:
        states = pb.getLinkStates(
            self.body, self.foot_ids, computeForwardKinematics=1, physicsClientId=self.client
        )
        return np.array([s[4] for s in states])

    def com_body(self) -> Array:
        pos, rot = self.body_pose()
        return rot.T @ (self.com_world() - pos)

    def feet_body_ref(self) -> list[Array]:
        """Feet in the body frame according to the joint references (what the controllers command)."""
        return [self.legs[i].fk(self.q_ref[self.leg_slice(i)]) for i in range(4)]

    def foot_body_measured(self, i: int) -> Array:
        pos, rot = self.body_pose()
        return rot.T @ (self.feet_world()[i] - pos)

    def contacts(self) -> tuple[list[bool], bool]:
        """Per foot: in contact; and whether any other link touches the ground.

        A foot is in contact when it carries at least ``contact_force`` N *or* hovers at
        most ``contact_gap`` above the ground.  The second clause is needed because four
        stiff legs on a plane are statically indeterminate: the load rocks between the
        two diagonal pairs of feet on sub-millimetre deflections, so a planted foot of
        the unloaded pair reads zero force while resting 0.1 mm above the floor.  A
        lifted foot is tens of millimetres up (swing clearance 35 mm), far outside the gap.
        """
        forces, other = self.foot_forces()
        gaps = self.feet_world()[:, 2] - self.foot_radius
        thr, gap = self.physics.contact_force, self.physics.contact_gap
        return [bool(f >= thr or g <= gap) for f, g in zip(forces, gaps, strict=True)], other

    def foot_forces(self) -> tuple[list[float], bool]:
        """Normal force on each foot (N), and whether any non-foot link touches the ground."""
        pts = pb.getContactPoints(self.body, self.plane, physicsClientId=self.client)
        force = dict.fromkeys(self.foot_ids, 0.0)
        other = False
        for cp in pts:
            link = cp[3]
            if link in force:
                force[link] += cp[9]
            elif cp[9] > 1e-6:
                other = True
        return [force[f] for f in self.foot_ids], other

    def _seek_load(self, covered: set[int]) -> None:
        """Stance compliance for four planted feet: shift load along the twist mode.

        Four stiff position-servoed legs on a plane are statically indeterminate in one
        mode, the *twist* that loads one diagonal pair of feet and unloads the other; a
        millimetre of sag leaves a foot hanging.  When all four feet should be planted
        and the least loaded one carries less than twice ``contact_force``, its diagonal
        pair is lowered and the other pair raised by ``seek_rate`` per tick (mean height
        unchanged, offsets bounded by ``max_seek``).  With a foot in the air the stance
        is determinate and nothing is done.  The offsets ``dz`` are part of the legs'
        references and are cleared for a leg when it next swings.
        """
        if self.moving_legs:
            return
        forces, _ = self.foot_forces()
        i = int(np.argmin(forces))
        if forces[i] >= 2 * self.physics.contact_force:
            return
        step = self.physics.seek_rate * self.physics.time_step * self.physics.control_every
        sign = np.array([1.0 if (k - i) % 2 == 0 else -1.0 for k in range(4)])
        new = np.clip(self.dz - 0.5 * step * sign, -self.physics.max_seek, self.physics.max_seek)
        delta = new - self.dz
        self.dz = new
        for k in range(4):
            if k not in covered and delta[k] != 0.0:  # no task owns this leg: move its reference
                sl = self.leg_slice(k)
                q, ok = self.legs[k].ik(self.legs[k].fk(self.q_ref[sl]) + np.array([0.0, 0.0, delta[k]]))
                if ok:
                    self.q_ref[sl] = q

    def yaw_measured(self) -> float:
        _, rot = self.body_pose()
        raw = math.atan2(rot[1, 0], rot[0, 0])
        self._yaw_unwrapped += (raw - self._yaw_raw + math.pi) % (2 * math.pi) - math.pi
        self._yaw_raw = raw
        return self._yaw_unwrapped

    def tilt(self) -> float:
        _, rot = self.body_pose()
        return float(math.acos(max(-1.0, min(1.0, rot[2, 2]))))

    # -- predicates --------------------------------------------------------------------------
    def _leg_index(self, res: str) -> int:
        return self.leg_names.index(res)

    def conditioning_value(
        self, psi_offset: float, legs: Sequence[int], feet_w: Array, pos: Array, yaw: float
    ) -> float:
        rot = _rotz(yaw + psi_offset)
        total = 0.0
        for i in legs:
            p_b = rot.T @ (feet_w[i] - pos)
            p_b[2] = self.ground_z_body  # body held level at the nominal height
            q, ok = self.legs[i].ik(p_b)
            total += self.conditioning.leg_value(q) if ok else -1e3
        return total

    def instant_predicates(self) -> tuple[list[bool], dict[str, Any]]:
        """Every predicate from the simulated state now (no filtering)."""
        in_contact, other = self.contacts()
        feet_w = self.feet_world()
        com = self.com_world()
        pos, rot = self.body_pose()
        yaw = math.atan2(rot[1, 0], rot[0, 0])
        values: list[bool] = []
        margins: dict[str, float] = {}
        for d in self.pred_defs:
            legs = [self._leg_index(r) for r in d.inputs if r in self.leg_names]
            impl = self.robot.laws[d.law]
            planted = all(in_contact[i] for i in legs) and not other
            if impl == "tripod_contact":
                m = triangle_margin(com, [feet_w[i] for i in legs])
                margins[d.name] = m
                values.append(planted and m >= self.margin)
            else:  # yaw_conditioning: a discrete local-maximum test of phi2 over body yaw
                if not planted:
                    values.append(False)
                    continue
                v0 = self.conditioning_value(0.0, legs, feet_w, pos, yaw)
                tol = self.exe.cond_tol
                vp = self.conditioning_value(tol, legs, feet_w, pos, yaw)
                vm = self.conditioning_value(-tol, legs, feet_w, pos, yaw)
                values.append(v0 >= max(vp, vm))
        return values, {"margins": margins, "contacts": in_contact, "other_contact": other}

    def observe(self) -> Observation:
        values, _ = self.instant_predicates()
        return self._observation("".join("1" if v else "0" for v in values))

    def _observation(self, state: str) -> Observation:
        return Observation(
            state=state, yaw=self.yaw_measured(), body_height=float(self.com_world()[2]), tilt=self.tilt()
        )

    # -- reset -------------------------------------------------------------------------------
    def initial_feet(self, rng: np.random.Generator) -> list[Array]:
        """The initial stance: legs 0 and 1 turned towards each other so tripods 1 and 2 are stable."""
        offsets = np.array([0.55, -0.55, 0.0, 0.0]) + rng.uniform(-0.03, 0.03, 4)
        feet = []
        for i, leg in enumerate(self.legs):
            a = leg.angle + offsets[i]
            r = 0.11
            feet.append(
                np.array([leg.hip[0] + r * math.cos(a), leg.hip[1] + r * math.sin(a), self.ground_z_body])
            )
        return feet

    def reset(self, seed: int | None = None) -> Observation:
        c = self.client
        rng = np.random.default_rng(self.seed if seed is None else seed)
        feet = self.initial_feet(rng)
        q = np.concatenate([self.legs[i].ik(feet[i])[0] for i in range(4)])
        self.q_ref = q.copy()
        self.body_pos_ref = np.array([0.0, 0.0, self.body_height])
        self.yaw_ref = 0.0
        inertial_w = pb.multiplyTransforms(self.body_pos_ref.tolist(), [0, 0, 0, 1], *self.base_inertial)
        pb.resetBasePositionAndOrientation(self.body, inertial_w[0], inertial_w[1], physicsClientId=c)
        pb.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0], physicsClientId=c)
        for k, j in enumerate(self.joint_ids):
            pb.resetJointState(self.body, j, float(q[k]), 0.0, physicsClientId=c)
        self._yaw_raw = 0.0
        self._yaw_unwrapped = 0.0
        self.moving_legs = set()
        self.dz = np.zeros(4)
        self._command()
        for _ in range(int(0.4 / self.physics.time_step)):
            pb.stepSimulation(physicsClientId=c)
        self.sim_steps_total = 0
        return self.observe()

    # -- execution ---------------------------------------------------------------------------
    def _command(self) -> None:
        ph = self.physics
        n = len(self.joint_ids)
        pb.setJointMotorControlArray(
            self.body,
            self.joint_ids,
            pb.POSITION_CONTROL,
            targetPositions=self.q_ref.tolist(),
            forces=[ph.motor_force] * n,
            positionGains=[ph.position_gain] * n,
            velocityGains=[ph.velocity_gain] * n,
            physicsClientId=self.client,
        )

    def bind(self, controller: Any) -> Law:
        """Instantiate the implementation of one controller of a composite."""
        law = str(controller.law)
        impl = self.robot.laws.get(law)
        if impl is None or impl not in IMPLEMENTATIONS:
            raise UserError(
                f"law '{law}' has no implementation in robot '{self.robot.name}'",
                Position(str(self.robot.path)),
            )
        inputs = tuple(str(r) for r in controller.input)
        outputs = tuple(str(r) for r in controller.output)
        if impl == "tripod_contact":
            legs = tuple(self._leg_index(r) for r in inputs)
            if len(legs) != 3 or len(outputs) != 1 or outputs[0] not in inputs:
                raise UserError(
                    f"controller {getattr(controller, 'name', law)}: contact needs 3 input legs and "
                    "one output leg among them",
                    Position(str(self.robot.path)),
                )
            return TripodContact(self, legs, self._leg_index(outputs[0]))  # type: ignore[arg-type]
        return YawConditioning(self, tuple(self._leg_index(r) for r in inputs if r in self.leg_names))

    def execute(self, composite: Any) -> StepResult:
        t0 = time.perf_counter()
        c = self.client
        ph, ex = self.physics, self.exe
        before = self.observe()
        laws = [self.bind(ctrl) for ctrl in composite.controllers]
        # legs that actually lift: contacts not preceded by conditioning (full-rank task) or by a
        # contact law on the same leg (the superior uses all three joints of that leg)
        self.moving_legs = set()
        blocked: set[int] = set()
        for law in laws:
            if isinstance(law, YawConditioning):
                blocked = {0, 1, 2, 3}
            elif isinstance(law, TripodContact):
                if law.leg not in blocked:
                    self.moving_legs.add(law.leg)
                blocked.add(law.leg)
        for law in laws:
            law.activate()
        covered = set().union(*(law.covers for law in laws))
        dt = ph.time_step * ph.control_every
        monitor = ConvergenceMonitor(ex.conv_eps, ex.conv_window)
        steps = 0
        t = 0.0
        converged = False
        fell = False
        unsafe_ticks = 0
        min_height = float("inf")
        max_tilt = 0.0
        while t < ex.timeout:
            terms = [law.term(dt) for law in laws]
            dq = prioritized_increment(terms, lam=1e-3)
            q_new = self.q_ref + dq
            for i in range(4):
                sl = self.leg_slice(i)
                q_new[sl] = np.clip(q_new[sl], self.legs[i].lower, self.legs[i].upper)
            self.q_ref = q_new
            self._seek_load(covered)
            self._command()
            for _ in range(ph.control_every):
                pb.stepSimulation(physicsClientId=c)
            steps += ph.control_every
            t += dt
            if self.on_tick is not None:
                self.on_tick(self)
            values, _ = self.instant_predicates()
            if not any(
                values[k] for k, d in enumerate(self.pred_defs) if self.robot.laws[d.law] == "tripod_contact"
            ):
                unsafe_ticks += 1
            tilt = self.tilt()
            h = float(self.com_world()[2])
            min_height, max_tilt = min(min_height, h), max(max_tilt, tilt)
            if tilt > ex.fall_tilt or self.contacts()[1]:
                fell = True
            monitor.add(t, laws[0].measured_potential())
            pd = monitor.phidot()
            if t >= ex.min_time and pd is not None and pd >= ex.conv_eps * max(1.0, abs(monitor.phi or 0.0)):
                converged = True
                break
        # hold the references and observe: majority of each predicate over the last window
        self.moving_legs = set()
        history: list[list[bool]] = []
        n_settle = max(1, int(round(ex.settle / dt)))
        n_window = max(1, int(round(ex.observe_window / dt)))
        for _ in range(n_settle):
            self._seek_load(covered=set())
            self._command()
            for _ in range(ph.control_every):
                pb.stepSimulation(physicsClientId=c)
            steps += ph.control_every
            if self.on_tick is not None:
                self.on_tick(self)
            values, diag = self.instant_predicates()
            history.append(values)
            if self.tilt() > ex.fall_tilt or diag["other_contact"]:
                fell = True
        recent = np.asarray(history[-n_window:], dtype=bool)
        state = "".join("1" if v else "0" for v in recent.mean(axis=0) > 0.5)
        after = self._observation(state)
        _, diag = self.instant_predicates()
        self.sim_steps_total += steps
        return StepResult(
            state=before.state,
            action=str(getattr(composite, "name", "?")),
            next_state=after.state,
            yaw_change=after.yaw - before.yaw,
            body_height=after.body_height,
            tilt=after.tilt,
            converged=converged,
            sim_steps=steps,
            wall_time=time.perf_counter() - t0,
            diagnostics={
                "fell": fell,
                "unsafe_ticks": unsafe_ticks,
                "min_body_height": min_height,
                "max_tilt": max_tilt,
                "margins": {k: round(v, 4) for k, v in diag["margins"].items()},
                "contacts": diag["contacts"],
                "yaw": after.yaw,
            },
        )

    def close(self) -> None:
        if self.client is not None and self.client >= 0:
            with contextlib.suppress(pb.error):
                pb.disconnect(physicsClientId=self.client)
            self.client = -1

    def __enter__(self) -> PyBulletBackend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
