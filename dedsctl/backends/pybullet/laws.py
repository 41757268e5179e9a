"""Implementations of the spec's laws on the simulated quadruped.

Each law, bound to resources, is a controller that contributes one
:class:`~dedsctl.control.controller.TaskTerm` over the 12 joint references per control
tick, and reports its potential computed from the *measured* state for the
convergence monitor.  The backend composes the terms of a composite by nullspace
projection (primary first).

``tripod_contact`` -- phi1 on tripod t moving leg x.  At activation it chooses the
foothold that minimises the support-moment potential
``|centroid(f_a, f_b, f_x) - com|^2`` over the reachable footholds of leg x (a dense
local search over hip-yaw angle and reach: the paper allows a local approximation of
the contact controller, and the reachable set is small and non-convex).  The swing
follows the harmonic path potential phi0 (collision-free: lift, carry, lower) and the
foot is pressed 4 mm into the ground so that it carries load.  Task: foot x position
in the body frame (3 rows).  Potential: squared remaining path length of the
measured foot.

``yaw_conditioning`` -- phi2.  Gradient ascent of the legs' conditioning over the
body yaw with the planted feet held at their world anchors; each tick the body
reference rotates by ``dpsi = clip(k dphi2/dpsi)`` and the task is every planted
foot's position in the rotated body frame (3 rows per leg).  Potential: minus the
conditioning of the measured joint angles.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from dedsctl.control.controller import TaskTerm
from dedsctl.control.geometry import triangle_margin
from dedsctl.control.harmonic import HarmonicPath
from dedsctl.control.potentials import SupportMomentPotential

if TYPE_CHECKING:
    from dedsctl.backends.pybullet.backend import PyBulletBackend

Array = NDArray[np.float64]

_PATH = HarmonicPath()
_PHI1 = SupportMomentPotential()


def _rotz(psi: float) -> Array:
    c, s = np.cos(psi), np.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class Law(ABC):
    """Common interface of a bound law (a controller instance inside one execution)."""

    name = "law"
    moves: tuple[int, ...] = ()  # legs whose feet this law lifts
    covers: tuple[int, ...] = ()  # legs whose joints appear in this law's task

    def activate(self) -> None:  # noqa: B027 - optional hook, most laws need no set-up
        """Called once when the composite starts (e.g. to plan a swing)."""

    @abstractmethod
    def term(self, dt: float) -> TaskTerm:
        """This tick's task: Jacobian rows over the 12 joints and the desired task increment."""

    @abstractmethod
    def measured_potential(self) -> float | None:
        """φ computed from the measured state, for the convergence monitor (None: no reference)."""


class TripodContact(Law):
    name = "tripod_contact"

    def __init__(self, be: PyBulletBackend, tripod: tuple[int, int, int], leg: int) -> None:
        if leg not in tripod:
            raise ValueError("the moving leg must belong to the tripod")
        self.be = be
        self.tripod = tripod
        self.leg = leg
        self.moves = (leg,)
        self.covers = (leg,)
        self.speed = be.swing_speed  # m/s along the swing path
        self.press = 0.004  # m below the ground at the end of the swing
        self.retarget = be.retarget_footholds  # track the phi1 minimiser while the body turns

    # -- activation: foothold search and the harmonic swing path ---------------------------
    def foothold(self) -> Array:
        """The reachable foothold (body frame) minimising phi1; a dense local search."""
        be = self.be
        model = be.legs[self.leg]
        com_b = be.com_body()
        feet_b = be.feet_body_ref()
        others = [feet_b[i] for i in self.tripod if i != self.leg]
        z = be.ground_z_body
        lo, hi = model.lower[0] + be.foothold_yaw_margin, model.upper[0] - be.foothold_yaw_margin
        yaws = np.linspace(lo, hi, 49)
        reach = np.linspace(*be.foot_reach, 10)
        Y, R = np.meshgrid(yaws, reach, indexing="ij")
        ang = model.angle + Y
        px = model.hip[0] + R * np.cos(ang)
        py = model.hip[1] + R * np.sin(ang)
        cx = (px + others[0][0] + others[1][0]) / 3.0 - com_b[0]
        cy = (py + others[0][1] + others[1][1]) / 3.0 - com_b[1]
        phi = cx * cx + cy * cy
        # keep clear of the other feet (legs do not self-collide in the simulation)
        for j in range(4):
            if j != self.leg:
                d = np.hypot(px - feet_b[j][0], py - feet_b[j][1])
                phi = np.where(d < 0.07, np.inf, phi)
        k = np.unravel_index(np.argmin(phi), phi.shape)
        target = np.array([px[k], py[k], z])
        return target

    def activate(self) -> None:
        be = self.be
        self.target_b = self.foothold()
        start_b = be.legs[self.leg].fk(be.q_ref[be.leg_slice(self.leg)])
        t_ref = be.body_ref_transform()
        self.start_w = t_ref[0] + t_ref[1] @ start_b
        self.s_ref = 0.0
        self.touched = False
        be.dz[self.leg] = 0.0
        # the final descent: from the last waypoint at full clearance on, a contact ends the swing
        high = np.nonzero(_PATH.waypoints[:, 1] >= _PATH.waypoints[:, 1].max() - 1e-9)[0]
        self._k_descent = int(high[-1])
        self._plan(t_ref)
        self.planned_margin = triangle_margin(
            be.com_body(), [self.target_b if i == self.leg else be.feet_body_ref()[i] for i in self.tripod]
        )

    def _plan(self, t_ref: tuple[Array, Array]) -> None:
        """The harmonic swing path from the lift-off point to the current foothold (world frame)."""
        goal_b = self.target_b - np.array([0.0, 0.0, self.press])
        goal_w = t_ref[0] + t_ref[1] @ goal_b
        self.path_w = _PATH.scaled(self.start_w, goal_w, self.be.swing_clearance)
        seg = np.linalg.norm(np.diff(self.path_w, axis=0), axis=1)
        self.arclen = np.concatenate([[0.0], np.cumsum(seg)])
        self.s_descent = float(self.arclen[self._k_descent])

    def _retarget(self) -> None:
        """Closed-loop phi1: re-evaluate the foothold in the body frame as it is *now*.

        While the foot is carried (before the final descent) the body may turn under it
        (conditioning inferior to this contact rotates the body on the stance legs), which
        moves the reachable set; the minimiser of phi1 is tracked, the progress along the
        re-planned path is kept as a fraction of its length.
        """
        frac = self.s_ref / self.arclen[-1] if self.arclen[-1] > 0 else 0.0
        self.target_b = self.foothold()
        self._plan(self.be.body_ref_transform())
        self.s_ref = frac * self.arclen[-1]

    def _path_point(self, s: float) -> Array:
        s = min(max(s, 0.0), self.arclen[-1])
        return np.array([np.interp(s, self.arclen, self.path_w[:, k]) for k in range(3)])

    def term(self, dt: float) -> TaskTerm:
        be = self.be
        if not self.touched:
            if self.s_ref > self.s_descent and be.contacts()[0][self.leg]:
                # guarded move: stop at the first contact, at the *measured* foot position
                # (the reference leads the lagging foot) plus a 0.5 mm preload
                self.touched = True
                self.touch_b = be.foot_body_measured(self.leg) - np.array([0.0, 0.0, 0.0005])
                be.dz[self.leg] = 0.0
                be.moving_legs.discard(self.leg)
            else:
                if self.retarget and self.s_ref < self.s_descent:
                    self._retarget()
                self.s_ref = min(self.s_ref + self.speed * dt, self.arclen[-1])
        pos, rot = be.body_ref_transform()
        if self.touched:
            p_b = self.touch_b + np.array([0.0, 0.0, be.dz[self.leg]])
        else:
            p_b = rot.T @ (self._path_point(self.s_ref) - pos)
        sl = be.leg_slice(self.leg)
        model = be.legs[self.leg]
        jac = np.zeros((3, 12))
        jac[:, sl] = model.jacobian(be.q_ref[sl])
        return TaskTerm(jac, p_b - model.fk(be.q_ref[sl]))

    def measured_potential(self) -> float:
        """Squared remaining swing length of the *measured* foot (in the reference frame)."""
        be = self.be
        foot_b = be.foot_body_measured(self.leg)
        pos, rot = be.body_ref_transform()
        foot_w = pos + rot @ foot_b
        d = np.linalg.norm(self.path_w - foot_w, axis=1)
        k = int(np.argmin(d))
        remaining = 0.0 if self.touched else self.arclen[-1] - self.arclen[k] + d[k]
        return float(remaining * remaining)


class YawConditioning(Law):
    name = "yaw_conditioning"

    def __init__(self, be: PyBulletBackend, legs: tuple[int, ...]) -> None:
        self.be = be
        self.legs = legs
        self.covers = (0, 1, 2, 3)
        self.rate = 0.6  # rad/s maximum rotation rate of the body reference
        self.gain = 2.0  # rad/s per unit of d phi2 / d psi
        self.delta = 0.01  # rad, finite-difference step

    def activate(self) -> None:
        be = self.be
        pos, rot = be.body_ref_transform()
        self.anchors_w = {i: pos + rot @ be.legs[i].fk(be.q_ref[be.leg_slice(i)]) for i in range(4)}
        self.dz0 = be.dz.copy()  # compliance offsets already contained in the anchors

    def planted(self) -> list[int]:
        return [i for i in range(4) if i not in self.be.moving_legs]

    def value_at(self, psi: float) -> float:
        """phi2 with the body reference rotated to ``psi`` and the planted feet at their anchors."""
        be = self.be
        pos = be.body_pos_ref
        rot = _rotz(psi)
        total = 0.0
        for i in self.planted():
            q, ok = be.legs[i].ik(rot.T @ (self.anchors_w[i] - pos))
            total += be.conditioning.leg_value(q) if ok else -1e3
        return total

    def gradient(self, psi: float) -> float:
        return (self.value_at(psi + self.delta) - self.value_at(psi - self.delta)) / (2 * self.delta)

    def term(self, dt: float) -> TaskTerm:
        be = self.be
        g = self.gradient(be.yaw_ref)
        step = float(np.clip(self.gain * g * dt, -self.rate * dt, self.rate * dt))
        be.yaw_ref += step
        pos, rot = be.body_ref_transform()
        rows, errs = [], []
        for i in range(4):
            sl = be.leg_slice(i)
            j = np.zeros((3, 12))
            j[:, sl] = be.legs[i].jacobian(be.q_ref[sl])
            rows.append(j)
            target = rot.T @ (self.anchors_w[i] - pos) + np.array([0.0, 0.0, be.dz[i] - self.dz0[i]])
            errs.append(target - be.legs[i].fk(be.q_ref[sl]))
        return TaskTerm(np.vstack(rows), np.concatenate(errs))

    def measured_potential(self) -> float:
        be = self.be
        q = be.q_measured()
        return -float(sum(be.conditioning.leg_value(q[be.leg_slice(i)]) for i in self.planted()))


IMPLEMENTATIONS = {"tripod_contact": TripodContact, "yaw_conditioning": YawConditioning}
