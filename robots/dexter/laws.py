"""Dexter's laws c(φ, σ, τ): saccade, track, reach, grab and cond, with their four-valued predicates.

Joint space (every Jacobian's columns): the resources of ``robot.yaml`` in order -- head (pan,
tilt), left arm (7), left hand (2 fingers).  Each law contributes one task term per control tick
from the measured snapshot (:class:`~dedsctl.robots.dexter.world.DexterState`), feeds
its convergence monitor with a *normalised* potential (so one relative ε fits all of them), and
observes its predicate from a snapshot:

* saccade -- φ = ‖θ_ref − θ_head‖² (rad²); Jacobian I₂ on the head; 1 within ``saccade_tol``.
* track -- φ = ‖u₀ − u_f‖² / f² (tan² of the gaze error); Jacobian du/dθ_head (4×2); − when the
  feature is not in both images, 1 when the cyclopean image point is within ``track_tol`` px.
* reach -- φ = (remaining path length)² (m²); Jacobian J_m (3 position + 3 orientation rows of the
  arm); − when the Cartesian stream reports no target now, 1 with the hand within ``reach_tol`` of the
  target it reports now, else 0.
* grab -- φ = ‖f_ref − f_tips‖² / f_ref²; Jacobian −K I₂ on the fingers; − unless both tips press
  on the same body, 1 within ``grab_tol`` N of the reference.
* cond -- φ = max(φ_cond, floor) / floor (≥ 1); Jacobian J_m as reach; − without a held, visible
  object, 1 on the floor (within ``cond_tol``).

Before a law is activated in an episode its predicate reads X (each stage starts all-unknown),
except that track reads 1 when its feature is already centred in both images *before the robot has
activated any law* (the experimenter can present it so: the exogenous case of stage 3; a feature
centred later by another law, e.g. cond, is not track's doing); once activated it reads −, 0 or 1 (the
own-predicate rule).  A law that its composite leaves no freedom (``engaged`` False: an inferior head law
under a superior one, eq. 2 projects its whole task away) is not activated by that action: it moves
nothing, so it learns nothing of its φ -- its predicate keeps what it read, X if it never ran, and a
saccade draws no new reference.  So ``saccade ◁ track`` is track and ``track ◁ saccade`` is saccade, in
the predicates as in the motion.  The observed 1 is a tolerance on the measured error at the end of the
settling period; the runtime stops a law at its convergence *event* (φ̇ ≥ ε on the normalised φ).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from dedsctl.control.controller import TaskTerm
from dedsctl.control.law import Law, register_law
from dedsctl.control.potentials import QuadraticPotential
from dedsctl.control.predicates import PredicateValue as P
from dedsctl.control.vision import floored_conditioning

if TYPE_CHECKING:
    from .body import DexterBody, DexterCommand
    from .world import Blob, DexterState

Array = NDArray[np.float64]
QUADRATIC = QuadraticPotential()


class DexterLaw(Law):
    """Shared plumbing: the body's columns and memory, X before activation (a law without freedom in its
    composite is not activated: see the module's docstring)."""

    body: DexterBody

    @property
    def key(self) -> tuple[str, tuple[str, ...]]:
        return (self.kind, self.binding.inputs)

    def activate(self, state: DexterState, command: DexterCommand) -> None:  # type: ignore[override]
        if self.engaged:
            self.body.memory.activated.add(self.key)

    def rows(self, resource: str, block: Array) -> Array:
        """``block`` (m × resource joints) placed in the robot's joint space."""
        jac = np.zeros((block.shape[0], self.body.n_joints))
        jac[:, self.body.cols[resource]] = block
        return jac

    @classmethod
    def _activated(cls, body: DexterBody, inputs: tuple[str, ...]) -> bool:
        return (cls.kind, tuple(inputs)) in body.memory.activated


# -- the head ---------------------------------------------------------------------------------
@register_law("saccade")
class Saccade(DexterLaw):
    """Drive the head to a posture drawn from Pr(θ_head | u = u₀) (the body's saccade distribution)."""

    potential = QUADRATIC

    def activate(self, state: DexterState, command: DexterCommand) -> None:  # type: ignore[override]
        super().activate(state, command)
        if self.engaged:  # a saccade that cannot move draws nothing: the last reference stands
            self.body.memory.saccade_ref = self.body.sample_saccade()

    def jacobian(self, state: DexterState, command: DexterCommand) -> Array:  # type: ignore[override]
        return self.rows("head", np.eye(2))

    def term(self, state: DexterState, command: DexterCommand, dt: float) -> TaskTerm:  # type: ignore[override]
        s = self.body.law_settings
        if not self.engaged or self.body.memory.saccade_ref is None:
            return TaskTerm(self.jacobian(state, command), np.zeros(2))  # projected away in any case
        err = self.body.memory.saccade_ref - command.q_ref[self.body.cols["head"]]
        step = np.clip(s.saccade_gain * err * dt, -s.head_rate * dt, s.head_rate * dt)
        return TaskTerm(self.jacobian(state, command), step)

    def measured_potential(self, state: DexterState, command: DexterCommand) -> float | None:  # type: ignore[override]
        if self.body.memory.saccade_ref is None:
            return None
        return QUADRATIC.value(self.body.memory.saccade_ref - state.q[self.body.cols["head"]])

    @classmethod
    def observe(cls, body: DexterBody, inputs: tuple[str, ...], state: DexterState) -> P:  # type: ignore[override]
        ref = body.memory.saccade_ref
        if not cls._activated(body, inputs) or ref is None:
            return P.UNKNOWN
        err = float(np.max(np.abs(ref - state.q[body.cols["head"]])))
        return P.CONVERGED if err <= body.law_settings.saccade_tol else P.DESCENDING


@register_law("track")
class Track(DexterLaw):
    """Servo the feature's image coordinates to both image centres through du/dθ_head."""

    potential = QUADRATIC

    def blob(self, state: DexterState) -> Blob | None:
        return self.body.select_blob(state, self.binding.inputs[0])

    def _no_cue(self) -> TaskTerm:
        """No stimulus (p_track = −): with ``track_holds_head`` track keeps the head, its resource, where it
        is (an inferior head law has no freedom, as when a cue is tracked); else it has no task at all."""
        if self.body.law_settings.track_holds_head:
            return TaskTerm(self.rows("head", np.eye(2)), np.zeros(2))
        return TaskTerm(np.zeros((0, self.body.n_joints)), np.zeros(0))

    def jacobian(self, state: DexterState, command: DexterCommand) -> Array:  # type: ignore[override]
        blob = self.blob(state)
        if blob is None:
            return self._no_cue().jacobian
        x = state.stereo.triangulate(blob.u)
        return self.rows("head", state.stereo.joint_jacobian(x))

    def term(self, state: DexterState, command: DexterCommand, dt: float) -> TaskTerm:  # type: ignore[override]
        blob = self.blob(state)
        if blob is None:
            return self._no_cue()
        s = self.body.law_settings
        err = state.stereo.u0 - blob.u
        step = s.track_gain * err * dt
        cap = s.track_rate * dt
        norm = float(np.max(np.abs(step)))
        if norm > cap:
            step *= cap / norm
        return TaskTerm(self.jacobian(state, command), step)

    def measured_potential(self, state: DexterState, command: DexterCommand) -> float | None:  # type: ignore[override]
        blob = self.blob(state)
        if blob is None:
            return None
        return QUADRATIC.value((state.stereo.u0 - blob.u) / state.stereo.intrinsics.f)

    @classmethod
    def observe(cls, body: DexterBody, inputs: tuple[str, ...], state: DexterState) -> P:  # type: ignore[override]
        blob = body.select_blob(state, inputs[0])
        # parallel gazes cannot centre both images at once (disparity f b / Z): the least-squares pursuit
        # centres the cyclopean point, the mean of the two images' coordinates
        centred = (
            blob is not None
            and float(np.linalg.norm((state.stereo.u0 - blob.u).reshape(2, 2).mean(axis=0)))
            <= body.law_settings.track_tol
        )
        if not cls._activated(body, inputs):
            # before the robot has acted, a centred feature is the experimenter's presentation (the exogenous
            # XX1); after, it is a side effect of the robot's own laws (cond centres what it holds), and
            # the unengaged track reads X like every other law (the own-predicate rule)
            return P.CONVERGED if centred and not body.memory.activated else P.UNKNOWN
        if blob is None:
            return P.NO_REFERENCE
        return P.CONVERGED if centred else P.DESCENDING


# -- the arm ----------------------------------------------------------------------------------
class ArmLaw(DexterLaw):
    """A Cartesian task on the left hand: 3 position rows and 3 rows holding the grasp orientation."""

    def jacobian(self, state: DexterState, command: DexterCommand) -> Array:  # type: ignore[override]
        return self.rows("left_arm", state.arm_jacobian)

    def deactivate(self, state: DexterState, command: DexterCommand) -> None:  # type: ignore[override]
        """A blocked arm stops pushing: the law's references are integrated increments, so a hand held
        back by contact (a closed finger on the ball, the table) leaves them running ahead of the
        measured joints, and the position servos would go on pressing the hand into what stopped it
        after the action ended.  Past ``arm_windup`` rad the arm's reference is set to where it is."""
        cols = self.body.cols["left_arm"]
        q = state.q[cols]
        if float(np.abs(command.q_ref[cols] - q).max()) > self.body.law_settings.arm_windup:
            command.q_ref[cols] = q

    def hand_term(self, state: DexterState, dx: Array, dt: float) -> TaskTerm:
        s = self.body.law_settings
        rot, want = state.hand_rot, self.body.grasp_rotation
        e_rot = 0.5 * sum(np.cross(rot[:, k], want[:, k]) for k in range(3))
        return TaskTerm(
            self.rows("left_arm", state.arm_jacobian), np.concatenate([dx, s.orient_gain * dt * e_rot])
        )


@register_law("reach")
class Reach(ArmLaw):
    """Hand to the triangulated target: over it at ``approach`` m first, then down onto it."""

    potential = QUADRATIC

    def activate(self, state: DexterState, command: DexterCommand) -> None:  # type: ignore[override]
        super().activate(state, command)
        self.target = self.body.reach_target(state)
        self.body.memory.reach_target = self.target
        self.samples: list[Array] = []
        blob = self.body.select_blob(state, self._feature)
        # the entity whose blob the target is triangulated from, as the sensor saw it now (the MMI's and
        # the distractor count's "what reach acted on"; after the action the object may have moved)
        self.body.memory.reach_entity = blob.entity if blob is not None else None
        if self.target is not None and blob is not None:
            self.samples.append(state.stereo.triangulate(blob.u))
            self._aim(self.target)
            if np.linalg.norm(self.target - state.hand_pos) <= self.body.law_settings.reach_tol:
                # already at the target (p_reach = 1): φ is at its minimum and its gradient ~0, so the
                # controller holds the hand there instead of lifting it over the object and back down
                self.waypoints = [self.target]

    @property
    def _feature(self) -> str:
        return self.body.law_settings.reach_feature

    def _aim(self, target: Array) -> None:
        self.target = target
        self.body.memory.reach_target = target
        self.waypoints = [target + np.array([0.0, 0.0, self.body.law_settings.approach]), target]

    def _refine(self, state: DexterState) -> None:
        """While approaching, average the Cartesian stream: the target is the mean of every triangulation
        of the same stimulus so far (0.5 px of noise is ≈ 7 mm of depth at 0.75 m in one frame)."""
        blob = self.body.select_blob(state, self._feature)
        if blob is None:
            return
        x = state.stereo.triangulate(blob.u)
        if np.linalg.norm(x - np.mean(self.samples, axis=0)) > self.body.law_settings.waypoint_tol * 2:
            return  # another stimulus
        self.samples.append(x)
        self._aim(self.body.clip_to_workspace(np.mean(self.samples, axis=0)))

    def term(self, state: DexterState, command: DexterCommand, dt: float) -> TaskTerm:  # type: ignore[override]
        if self.target is None:
            return TaskTerm(np.zeros((0, self.body.n_joints)), np.zeros(0))
        s = self.body.law_settings
        if len(self.waypoints) > 1:
            self._refine(state)
        if len(self.waypoints) > 1 and np.linalg.norm(self.waypoints[0] - state.hand_pos) < s.waypoint_tol:
            self.waypoints.pop(0)
        err = self.waypoints[0] - state.hand_pos
        dist = float(np.linalg.norm(err))
        dx = err * min(1.0, s.hand_speed * dt / dist) if dist > 0 else err
        return self.hand_term(state, dx, dt)

    def measured_potential(self, state: DexterState, command: DexterCommand) -> float | None:  # type: ignore[override]
        if self.target is None:
            return None
        path = sum(
            float(np.linalg.norm(b - a)) for a, b in zip(self.waypoints[:-1], self.waypoints[1:], strict=True)
        )
        return (float(np.linalg.norm(self.waypoints[0] - state.hand_pos)) + path) ** 2

    @classmethod
    def observe(cls, body: DexterBody, inputs: tuple[str, ...], state: DexterState) -> P:  # type: ignore[override]
        """From the measured state alone: the current Cartesian reference is the location the stream
        reports *now* (the reach feature's stimulus nearest the image centres, triangulated, clipped to
        the workspace: what SaccadeTrack's track keeps centred); − without one, 1 with the hand within
        ``reach_tol`` of it, else 0.  Nothing remembered enters: a hand resting where an earlier reach
        ended (at the window, at a ball since knocked away) reads 0, not 1."""
        if not cls._activated(body, inputs):
            return P.UNKNOWN
        target = body.reach_target(state)
        if target is None:
            return P.NO_REFERENCE
        at = float(np.linalg.norm(target - state.hand_pos)) <= body.law_settings.reach_tol
        return P.CONVERGED if at else P.DESCENDING


@register_law("cond")
class Cond(ArmLaw):
    """Descend the floored localizability φ_cond of the held object with the arm (hand held in posture)."""

    def held(self, state: DexterState) -> Array | None:
        return self.body.held_point(state, self.binding.inputs[0])

    def term(self, state: DexterState, command: DexterCommand, dt: float) -> TaskTerm:  # type: ignore[override]
        x = self.held(state)
        s = self.body.law_settings
        dx = np.zeros(3)
        if x is not None:
            _, grad = floored_conditioning(state.stereo, x, s.near_floor)
            norm = float(np.linalg.norm(grad))
            if norm > 0:
                dx = -s.cond_speed * dt * grad / norm
        return self.hand_term(state, dx, dt)

    def measured_potential(self, state: DexterState, command: DexterCommand) -> float | None:  # type: ignore[override]
        x = self.held(state)
        if x is None:
            return None
        phi, _ = floored_conditioning(state.stereo, x, self.body.law_settings.near_floor)
        return phi / state.stereo.near_floor(self.body.law_settings.near_floor)

    @classmethod
    def observe(cls, body: DexterBody, inputs: tuple[str, ...], state: DexterState) -> P:  # type: ignore[override]
        if not cls._activated(body, inputs):
            return P.UNKNOWN
        x = body.held_point(state, inputs[0])
        if x is None:
            return P.NO_REFERENCE
        s = body.law_settings
        floor = state.stereo.near_floor(s.near_floor)
        return P.CONVERGED if state.stereo.conditioning(x) <= floor * (1.0 + s.cond_tol) else P.DESCENDING


# -- the hand ---------------------------------------------------------------------------------
@register_law("grab")
class Grab(DexterLaw):
    """Fingertip force loop: close the fingers until each tip reads ``f_ref`` (fingers extended at rest)."""

    potential = QUADRATIC

    def jacobian(self, state: DexterState, command: DexterCommand) -> Array:  # type: ignore[override]
        return self.rows("left_hand", -self.body.law_settings.finger_stiffness * np.eye(2))

    def term(self, state: DexterState, command: DexterCommand, dt: float) -> TaskTerm:  # type: ignore[override]
        s = self.body.law_settings
        err = s.f_ref - state.fingertip_forces
        step = np.clip(s.grab_gain * err * dt, -s.force_rate * dt, s.force_rate * dt)
        return TaskTerm(self.jacobian(state, command), step)

    def measured_potential(self, state: DexterState, command: DexterCommand) -> float | None:  # type: ignore[override]
        if self.body.grasped_body(state) is None:
            return None
        f_ref = self.body.law_settings.f_ref
        return QUADRATIC.value((f_ref - state.fingertip_forces) / f_ref)

    def deactivate(self, state: DexterState, command: DexterCommand) -> None:  # type: ignore[override]
        """A grab that ends without a grasp at its reference forces opens the hand again.

        The paper's hand rests "in a fixed posture with fingers extended"; only a grasp that holds
        (p_grab = 1) is kept for what follows (cond carries it).  Anything else -- an empty grab, or
        fingers that closed during a reach and ended pressing one fingertip on the object or the table
        -- would otherwise stay flexed, and the next reach would push the object with a closed finger."""
        if self.observe(self.body, self.binding.inputs, state) is not P.CONVERGED:
            command.q_ref[self.body.cols["left_hand"]] = self.body.finger_open

    @classmethod
    def observe(cls, body: DexterBody, inputs: tuple[str, ...], state: DexterState) -> P:  # type: ignore[override]
        if not cls._activated(body, inputs):
            return P.UNKNOWN
        if body.grasped_body(state) is None:
            return P.NO_REFERENCE
        err = float(np.max(np.abs(body.law_settings.f_ref - state.fingertip_forces)))
        return P.CONVERGED if err <= body.law_settings.grab_tol else P.DESCENDING
