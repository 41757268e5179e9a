"""The quadruped's two control laws (Huber & Grupen's "Thing") on its body (:mod:`.body`):

``tripod_contact`` -- phi1 on tripod t moving leg x.  At activation the foothold of leg x
is the reachable point minimising the support-moment potential
``|centroid(f_a, f_b, f_x) - com|^2`` (a dense local search over hip yaw and reach; the
paper allows a local approximation of the contact controller).  The foot follows the
harmonic path phi0 (lift, carry, lower), pressed ``press`` m into the ground; the descent
is a guarded move that stops at the first measured contact.  Task: the foot position in
the body frame (3 rows), as the quadratic potential of the position error.  Convergence
potential: the squared remaining path length of the *measured* foot.  Predicate: the
three feet planted, nothing else on the ground, the COM inside their triangle by
``stability_margin``.

``yaw_conditioning`` -- phi2.  Gradient ascent of the legs' conditioning over the body
reference yaw with the planted feet held at their world anchors; task: every foot in the
rotated body frame.  Convergence potential: minus phi2 of the measured joint angles.
Predicate: all its legs planted and no rotation of the body by ``+-tol`` improves phi2.
"""
from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Sequence
from typing import Any

import numpy as np

from dedsctl.control.controller import Controller, TaskTerm
from dedsctl.control.harmonic import HarmonicPath
from dedsctl.control.law import Binding, Body, Command, Law, register_law
from dedsctl.control.potentials import QuadraticPotential, SupportMomentPotential
from dedsctl.control.predicates import PredicateValue
from dedsctl.control.world import WorldState

from .body import TRIPOD_CONTACT, Array, QuadrupedBody, QuadrupedCommand

_PATH = HarmonicPath()
_QUADRATIC = QuadraticPotential()
_ONE, _ZERO = PredicateValue.CONVERGED, PredicateValue.DESCENDING


@register_law(TRIPOD_CONTACT)
class TripodContact(Law):
    potential = SupportMomentPotential()

    def __init__(self, body: QuadrupedBody, binding: Binding, execution: Any) -> None:
        super().__init__(body, binding, execution)
        self.b = body
        self.tripod = tuple(body.leg_of[r] for r in binding.inputs)
        self.leg = body.leg_of[binding.outputs[0]]
        self.sl = body.slices[self.leg]
        self.columns = tuple(range(self.sl.start, self.sl.stop))
        self._other_legs = [j for j in range(len(body.legs)) if j != self.leg]
        self._press = np.array([0.0, 0.0, body.s.press])
        self._goal = np.zeros(3)
        self.controller = Controller(
            sigma_of=lambda q: self.b.at_references(q)[0][self.leg] - self._goal,
            jacobian_of=lambda q: self._jac,
            phi=_QUADRATIC.value,
            grad_phi=_QUADRATIC.gradient,
            gain=0.5,  # descends sigma^T sigma to its minimum in one step: dsigma = -sigma
        )

    @classmethod
    def check_binding(cls, body: Body, binding: Binding) -> str | None:
        legs = body.legs_of(binding.inputs)  # type: ignore[attr-defined]
        if (
            len(legs) != 3
            or len(binding.inputs) != 3
            or len(binding.outputs) != 1
            or binding.outputs[0] not in binding.inputs
        ):
            return "contact needs 3 input legs and one output leg among them"
        return None

    def jacobian(self, state: WorldState, command: Command) -> Array:
        return self.b.leg_jacobian(self.leg, command)

    # -- activation: foothold search and the harmonic swing path ---------------------------
    def foothold(self, state: WorldState, cmd: QuadrupedCommand) -> Array:
        """The reachable foothold (body frame) minimising phi1; a dense local search."""
        b, s = self.b, self.b.s
        feet_b = b.feet_ref(cmd)
        others = [feet_b[i] for i in self.tripod if i != self.leg]
        px, py = b.foothold_candidates(self.leg)
        phi = self.potential.over_candidates(state.to_base(state.com), others, px, py)
        # keep clear of the other feet (legs do not self-collide): all of them in one pass
        rest = feet_b[self._other_legs]
        near = (np.hypot(px - rest[:, 0:1], py - rest[:, 1:2]) < s.foot_spacing).any(axis=0)
        k = int(np.argmin(np.where(near, np.inf, phi)))
        return np.array([px[k], py[k], b.ground_z])

    def activate(self, state: WorldState, command: Command) -> None:
        cmd: QuadrupedCommand = command  # type: ignore[assignment]
        if self.engaged:
            cmd.swinging.add(self.leg)
        self.target_b = self.foothold(state, cmd)
        pos, rot = cmd.body_ref()
        self.start_w = pos + rot @ self.b.foot_ref(self.leg, cmd)
        self.s_ref = 0.0
        self.touched = False
        cmd.dz[self.leg] = 0.0
        # the final descent: from the last waypoint at full clearance on, a contact ends the swing
        high = np.nonzero(_PATH.waypoints[:, 1] >= _PATH.waypoints[:, 1].max() - 1e-9)[0]
        self._k_descent = int(high[-1])
        self._plan(cmd)

    def deactivate(self, state: WorldState, command: Command) -> None:
        command.swinging.discard(self.leg)  # type: ignore[attr-defined]

    def _plan(self, cmd: QuadrupedCommand) -> None:
        """The harmonic swing path from the lift-off point to the current foothold (world frame)."""
        pos, rot = cmd.body_ref()
        self._planned_yaw = cmd.yaw_ref
        goal_w = pos + rot @ (self.target_b - self._press)
        self.path_w, self.arclen = _PATH.scaled_with_length(self.start_w, goal_w, self.b.s.swing_clearance)
        self._arclen = self.arclen.tolist()  # the per-tick path point looks its segment up on floats
        self.s_descent = self._arclen[self._k_descent]

    def _retarget(self, state: WorldState, cmd: QuadrupedCommand) -> None:
        """Closed-loop phi1: the foothold re-evaluated in the body frame as it is *now*.

        While the foot is carried (before the final descent) the body may turn under it,
        which moves the reachable set; the progress along the re-planned path is kept as a
        fraction of its length.
        """
        target_b = self.foothold(state, cmd)
        if cmd.yaw_ref == self._planned_yaw and np.array_equal(target_b, self.target_b):
            return  # the same foothold seen from the same body reference: the same path
        frac = self.s_ref / self.arclen[-1] if self.arclen[-1] > 0 else 0.0
        self.target_b = target_b
        self._plan(cmd)
        self.s_ref = frac * self.arclen[-1]

    def _path_point(self, s: float) -> Array:
        """The path at arc length ``s``: linear between waypoints (``np.interp`` per coordinate)."""
        arclen = self._arclen
        s = min(max(s, 0.0), arclen[-1])
        k = bisect_right(arclen, s) - 1
        if k >= len(arclen) - 1:
            return self.path_w[-1].copy()
        a, b = self.path_w[k], self.path_w[k + 1]
        return a + (b - a) * ((s - arclen[k]) / (arclen[k + 1] - arclen[k]))

    def term(self, state: WorldState, command: Command, dt: float) -> TaskTerm:
        cmd: QuadrupedCommand = command  # type: ignore[assignment]
        b = self.b
        if not self.touched:
            if self.s_ref > self.s_descent and b.in_contact(state)[self.leg]:
                # guarded move: stop at the first contact, at the *measured* foot position
                # (the reference leads the lagging foot) plus a small preload
                self.touched = True
                self.touch_b = state.link_in_base(b.feet[self.leg]) - np.array([0.0, 0.0, b.s.preload])
                cmd.dz[self.leg] = 0.0
                cmd.swinging.discard(self.leg)
            else:
                if b.s.retarget_footholds and self.s_ref < self.s_descent:
                    self._retarget(state, cmd)
                self.s_ref = min(self.s_ref + b.s.swing_speed * dt, self._arclen[-1])
        if self.touched:
            self._goal = self.touch_b + np.array([0.0, 0.0, cmd.dz[self.leg]])
        else:
            pos, rot = cmd.body_ref()
            self._goal = rot.T @ (self._path_point(self.s_ref) - pos)
        self._jac = self.jacobian(state, cmd)
        return self.controller.term(cmd.q_ref)

    def measured_potential(self, state: WorldState, command: Command) -> float:
        """The quadratic potential of the *measured* foot's remaining swing length."""
        if self.touched:  # the guarded move has ended the swing: no path left
            return _QUADRATIC.value([0.0])
        pos, rot = command.body_ref()  # type: ignore[attr-defined]
        foot_w = pos + rot @ state.link_in_base(self.b.feet[self.leg])
        off = self.path_w - foot_w
        d2 = (off * off).sum(axis=1)  # squared distance to each waypoint (the norm's own terms)
        k = int(np.argmin(d2))
        remaining = self._arclen[-1] - self._arclen[k] + math.sqrt(d2[k])
        return remaining * remaining  # the quadratic potential of [remaining]

    @classmethod
    def observe(cls, body: Body, inputs: tuple[str, ...], state: WorldState) -> PredicateValue:
        b: QuadrupedBody = body  # type: ignore[assignment]
        legs = b.legs_of(inputs)
        if not b.planted(legs, state):
            return _ZERO
        return _ONE if b.support_margin(legs, state) >= b.s.stability_margin else _ZERO


@register_law("yaw_conditioning")
class YawConditioning(Law):
    def __init__(self, body: QuadrupedBody, binding: Binding, execution: Any) -> None:
        super().__init__(body, binding, execution)
        self.b = body
        self.potential = body.phi2
        self.columns = tuple(range(len(body.joints)))
        self.c = body.s.conditioning
        self.controller = Controller(
            sigma_of=lambda q: self._feet(q) - self._goal,
            jacobian_of=lambda q: self._jac,
            phi=_QUADRATIC.value,
            grad_phi=_QUADRATIC.gradient,
            gain=0.5,
        )

    def _feet(self, q: Array) -> Array:
        return self.b.at_references(q)[0].ravel()

    def jacobian(self, state: WorldState, command: Command) -> Array:
        return self.b.feet_jacobian(command)

    def activate(self, state: WorldState, command: Command) -> None:
        cmd: QuadrupedCommand = command  # type: ignore[assignment]
        pos, rot = cmd.body_ref()
        self.anchors_w = [pos + rot @ self.b.foot_ref(i, cmd) for i in range(len(self.b.legs))]
        self._anchors = np.array(self.anchors_w)  # (N, 3)
        # the planted feet's world offsets from the body reference, as floats (phi2 per tick)
        self._offsets = (self._anchors - cmd.body_pos).tolist()
        self.dz0 = cmd.dz.copy()  # compliance offsets already contained in the anchors
        self._lift = np.zeros((len(self.b.legs), 3))  # the compliance change of each anchor (z)
        # the support guard: every tripod of the planted legs that is stable now must stay so
        # (conditioning changes no contact predicate in the DEDS model); a contact superior
        # has activated first, so its swinging leg is already excluded
        self.protected = self.b.stable_tripods(self.planted(cmd), state)
        self._protected_legs = sorted({i for t in self.protected for i in t})
        self.blocked = 0.0  # the yaw direction the guard has stopped (0: none yet)
        self._margins: list[float] = []  # the protected margin over the last guard_lookahead s
        self._last_step = 0.0

    def guard(self, state: WorldState, dt: float) -> None:
        """Stop turning in the direction that is taking a protected tripod away.

        A higher-priority constraint on the yaw step (conditioning is subject to the
        stance).  A protected tripod is lost in two ways, and each is caught before it
        happens: (1) its support margin -- the smallest margin m of the protected tripods,
        extrapolated ``guard_lookahead`` s ahead at its mean rate over the last
        ``guard_lookahead`` s, must stay ``guard_band`` above ``stability_margin`` while it
        falls; (2) its contacts -- an unloaded foot of a protected tripod (below
        ``contact_force``) must stay within half of ``contact_gap`` of the floor (the
        rotation redistributes the load of four stiff legs, and an unloaded foot can be
        lifted off).  Once either would not hold, the yaw reference moves no further in the
        direction of its last step for the rest of the activation.  The references then
        stand still (stance compliance re-seats an unloaded foot), phi2 measured goes flat
        and the law converges -- with p5 still 0 if phi2 was not at its maximum, an outcome
        the DEDS model has.  A margin that is low but not falling does not stop the turn.
        """
        if not self.protected or self.blocked != 0.0 or self._last_step == 0.0:
            return
        b, s = self.b, self.b.s
        m = min(b.support_margin(t, state) for t in self.protected)
        self._margins.append(m)
        del self._margins[: -max(1, int(round(self.c.guard_lookahead / dt))) - 1]
        fall = self._margins[0] - m  # over the last len(self._margins) - 1 ticks
        rate = fall / ((len(self._margins) - 1) * dt) if fall > 0.0 else 0.0
        limit = s.stability_margin + self.c.guard_band
        margin_going = fall > 0.0 and m - rate * self.c.guard_lookahead < limit
        feet = [b.feet[i] for i in self._protected_legs]
        lifting = any(
            state.link_forces[f] < s.contact_force and state.links[f][2] - s.foot_radius > 0.5 * s.contact_gap
            for f in feet
        )
        if margin_going or lifting:
            self.blocked = math.copysign(1.0, self._last_step)

    def planted(self, cmd: QuadrupedCommand) -> list[int]:
        return [i for i in range(len(self.b.legs)) if i not in cmd.swinging]

    def value_at(self, psi: float, cmd: QuadrupedCommand) -> float:
        """phi2 with the body reference rotated to ``psi`` and the planted feet at their anchors."""
        return self.values_at([psi], cmd)[0]

    def values_at(self, psis: Sequence[float], cmd: QuadrupedCommand) -> list[float]:
        """:meth:`value_at` for several yaws in one pass."""
        legs = self.planted(cmd)
        return self.b.phi2_sums(legs, [self._offsets[i] for i in legs], psis)

    def term(self, state: WorldState, command: Command, dt: float) -> TaskTerm:
        cmd: QuadrupedCommand = command  # type: ignore[assignment]
        d = self.c.delta
        up, down = self.values_at([cmd.yaw_ref + d, cmd.yaw_ref - d], cmd)
        g = (up - down) / (2 * d)
        self.guard(state, dt)
        step = min(max(self.c.gain * g * dt, -self.c.rate * dt), self.c.rate * dt)  # clipped to the rate
        if step * self.blocked > 0.0:
            step = 0.0
        cmd.yaw_ref += step
        self._last_step = step
        pos, rot = cmd.body_ref()
        # every anchor seen from the body reference (rot.T @ (a - pos), row by row), compliance added
        self._lift[:, 2] = cmd.dz - self.dz0
        self._goal = ((self._anchors - pos) @ rot + self._lift).ravel()
        self._jac = self.jacobian(state, cmd)
        return self.controller.term(cmd.q_ref)

    def measured_potential(self, state: WorldState, command: Command) -> float:
        cmd: QuadrupedCommand = command  # type: ignore[assignment]
        q = state.q.tolist()
        total = 0.0
        for i in self.planted(cmd):
            sl = self.b.slices[i]
            total += self.b.phi2_at(i, q[sl.start : sl.stop])
        return -total

    @classmethod
    def observe(cls, body: Body, inputs: tuple[str, ...], state: WorldState) -> PredicateValue:
        """A discrete local-maximum test of phi2 over the body yaw (the controller would have phidot ~ 0)."""
        b: QuadrupedBody = body  # type: ignore[assignment]
        legs = b.legs_of(inputs)
        if not b.planted(legs, state):
            return _ZERO
        yaw, tol = state.yaw, b.s.conditioning.tol
        feet, _ = b.feet_measured(state)
        bx, by, bz = state.base_pos.tolist()
        rel = [(feet[i][0] - bx, feet[i][1] - by, feet[i][2] - bz) for i in legs]
        # the body held level at the nominal height, turned by 0 and +-tol
        here, up, down = b.phi2_sums(legs, rel, [yaw + 0.0, yaw + tol, yaw + -tol], z=b.ground_z)
        return _ONE if here >= max(up, down) else _ZERO
