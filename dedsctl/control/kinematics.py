"""Kinematic model of one yaw-pitch-pitch leg (hip yaw, hip pitch, knee), in numpy.

The controllers need foot positions, Jacobians and inverse kinematics at postures
that are not (yet) the simulated one -- a foothold search, the conditioning of a body
rotation that has not happened -- so the model is analytic rather than a simulator
query.  Conventions (body frame, z up): the hip-yaw axis sits at ``hip`` and points
up; at zero yaw the leg points along the body-frame angle ``angle``; positive pitch
raises the thigh; positive knee bends the shank down.  ``q = (yaw, pitch, knee)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class LegModel:
    hip: tuple[float, float, float]  # hip-yaw axis position in the body frame (m)
    angle: float  # body-frame direction of the leg at zero yaw (rad)
    coxa: float  # yaw axis -> pitch axis, along the leg (m)
    thigh: float  # pitch axis -> knee (m)
    shank: float  # knee -> foot centre (m)
    lower: tuple[float, float, float]
    upper: tuple[float, float, float]

    def _u(self, yaw: float) -> tuple[float, float]:
        a = self.angle + yaw
        return np.cos(a), np.sin(a)

    def fk(self, q: ArrayLike) -> Array:
        """Foot-centre position in the body frame."""
        q1, q2, q3 = np.asarray(q, dtype=float)
        ux, uy = self._u(q1)
        r = self.coxa + self.thigh * np.cos(q2) + self.shank * np.cos(q2 - q3)
        z = self.thigh * np.sin(q2) + self.shank * np.sin(q2 - q3)
        h = self.hip
        return np.array([h[0] + r * ux, h[1] + r * uy, h[2] + z])

    def jacobian(self, q: ArrayLike) -> Array:
        """d fk / d q (3x3), analytic."""
        q1, q2, q3 = np.asarray(q, dtype=float)
        ux, uy = self._u(q1)
        r = self.coxa + self.thigh * np.cos(q2) + self.shank * np.cos(q2 - q3)
        dr2 = -self.thigh * np.sin(q2) - self.shank * np.sin(q2 - q3)
        dr3 = self.shank * np.sin(q2 - q3)
        dz2 = self.thigh * np.cos(q2) + self.shank * np.cos(q2 - q3)
        dz3 = -self.shank * np.cos(q2 - q3)
        return np.array(
            [
                [-r * uy, dr2 * ux, dr3 * ux],
                [r * ux, dr2 * uy, dr3 * uy],
                [0.0, dz2, dz3],
            ]
        )

    def ik(self, p: ArrayLike) -> tuple[Array, bool]:
        """Closed-form knee-up inverse kinematics; returns (q clipped to limits, reachable)."""
        p = np.asarray(p, dtype=float)
        d = p - np.asarray(self.hip)
        yaw = float(np.arctan2(d[1], d[0]) - self.angle)
        yaw = (yaw + np.pi) % (2 * np.pi) - np.pi
        r = float(np.hypot(d[0], d[1])) - self.coxa
        z = float(d[2])
        dist2 = r * r + z * z
        c = (dist2 - self.thigh**2 - self.shank**2) / (2 * self.thigh * self.shank)
        ok = -1.0 <= c <= 1.0
        gamma = -float(np.arccos(np.clip(c, -1.0, 1.0)))
        pitch = float(
            np.arctan2(z, r) - np.arctan2(self.shank * np.sin(gamma), self.thigh + self.shank * np.cos(gamma))
        )
        q = np.array([yaw, pitch, -gamma])
        lo, hi = np.asarray(self.lower), np.asarray(self.upper)
        ok = ok and bool(np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9))
        return np.clip(q, lo, hi), ok

    def ik_floats(self, x: float, y: float, z: float) -> tuple[float, float, float, bool]:
        """:meth:`ik` of the point (x, y, z) on Python floats: (yaw, pitch, knee) clipped, reachable.

        The per-tick controllers and predicates solve a dozen legs per control tick, and on
        3-vectors numpy's per-call overhead, not arithmetic, was the cost.  The same formulas
        in the same order; only the libm behind them may differ from numpy's in the last bit.
        """
        hx, hy, hz = self.hip
        dx, dy, dz = x - hx, y - hy, z - hz
        yaw = (math.atan2(dy, dx) - self.angle + math.pi) % (2 * math.pi) - math.pi
        r = math.hypot(dx, dy) - self.coxa
        t, s = self.thigh, self.shank
        c = (r * r + dz * dz - t**2 - s**2) / (2 * t * s)
        ok = -1.0 <= c <= 1.0
        gamma = -math.acos(-1.0 if c < -1.0 else 1.0 if c > 1.0 else c)
        pitch = math.atan2(dz, r) - math.atan2(s * math.sin(gamma), t + s * math.cos(gamma))
        knee = -gamma
        (l1, l2, l3), (u1, u2, u3) = self.lower, self.upper
        ok = (
            ok
            and l1 - 1e-9 <= yaw <= u1 + 1e-9
            and l2 - 1e-9 <= pitch <= u2 + 1e-9
            and l3 - 1e-9 <= knee <= u3 + 1e-9
        )
        yaw = l1 if yaw < l1 else u1 if yaw > u1 else yaw  # clipped to the limits
        pitch = l2 if pitch < l2 else u2 if pitch > u2 else pitch
        knee = l3 if knee < l3 else u3 if knee > u3 else knee
        return yaw, pitch, knee, ok

    def manipulability(self, pitch: float, knee: float) -> float:
        """Yoshikawa's ``sqrt(det(J J^T))`` = ``|det J|`` of this leg, in closed form.

        ``det J = -r l1 l2 sin(knee)`` with ``r`` the foot's horizontal distance from the yaw
        axis (expand the analytic :meth:`jacobian` along its first column): independent of
        the hip yaw, which is why phi2 needs its joint-range factor to orient the body.
        """
        r = self.coxa + self.thigh * math.cos(pitch) + self.shank * math.cos(pitch - knee)
        return abs(r * self.thigh * self.shank * math.sin(knee))



@dataclass(frozen=True)
class _Rows:
    """The leg parameters gathered for one sequence of leg indices (one row per evaluated point)."""

    hip: Array
    angle: Array
    coxa: Array
    thigh: Array
    shank: Array
    lower: Array
    upper: Array


class LegSet:
    """Several :class:`LegModel` legs evaluated at once: row k of every argument is leg ``legs[k]``.

    The per-tick controllers need every foot and its Jacobian at the references once per
    control tick; one numpy pass over all legs replaces a call per leg on 3-vectors, whose
    cost is numpy's per-call overhead, not arithmetic (the inverse kinematics of the
    conditioning potential run on Python floats: :meth:`LegModel.ik_floats`).  Every
    element goes through the same operations in the same order as the single-leg methods,
    so the results are the same numbers (the tests check equality, not closeness).  ``legs`` is a tuple of leg
    indices; the parameters gathered for it are cached (a controller asks for the same
    few patterns every tick).
    """

    def __init__(self, legs: list[LegModel]) -> None:
        self.legs = legs
        self._rows: dict[tuple[int, ...], _Rows] = {}

    def rows(self, legs: tuple[int, ...]) -> _Rows:
        r = self._rows.get(legs)
        if r is None:
            ms = [self.legs[i] for i in legs]
            r = _Rows(
                hip=np.array([m.hip for m in ms], dtype=float).reshape(len(ms), 3),
                angle=np.array([m.angle for m in ms], dtype=float),
                coxa=np.array([m.coxa for m in ms], dtype=float),
                thigh=np.array([m.thigh for m in ms], dtype=float),
                shank=np.array([m.shank for m in ms], dtype=float),
                lower=np.array([m.lower for m in ms], dtype=float).reshape(len(ms), 3),
                upper=np.array([m.upper for m in ms], dtype=float).reshape(len(ms), 3),
            )
            self._rows[legs] = r
        return r

    def fk(self, legs: tuple[int, ...], q: Array) -> Array:
        """Foot centres (N, 3) of legs ``legs`` at postures ``q`` (N, 3)."""
        g = self.rows(legs)
        q2 = q[:, 1]
        a = g.angle + q[:, 0]
        q23 = q2 - q[:, 2]
        r = g.coxa + g.thigh * np.cos(q2) + g.shank * np.cos(q23)
        out = np.empty((len(legs), 3))
        out[:, 0] = g.hip[:, 0] + r * np.cos(a)
        out[:, 1] = g.hip[:, 1] + r * np.sin(a)
        out[:, 2] = g.hip[:, 2] + (g.thigh * np.sin(q2) + g.shank * np.sin(q23))
        return out

    def jacobian(self, legs: tuple[int, ...], q: Array) -> Array:
        """d fk / d q (N, 3, 3) of legs ``legs`` at postures ``q``."""
        g = self.rows(legs)
        q2 = q[:, 1]
        a = g.angle + q[:, 0]
        ux, uy = np.cos(a), np.sin(a)
        q23 = q2 - q[:, 2]
        t_c2, t_s2 = g.thigh * np.cos(q2), g.thigh * np.sin(q2)
        s_c23, s_s23 = g.shank * np.cos(q23), g.shank * np.sin(q23)
        r = g.coxa + t_c2 + s_c23
        dr2 = -t_s2 - s_s23
        dz2 = t_c2 + s_c23
        jac = np.empty((len(legs), 3, 3))
        jac[:, 0, 0], jac[:, 0, 1], jac[:, 0, 2] = -r * uy, dr2 * ux, s_s23 * ux
        jac[:, 1, 0], jac[:, 1, 1], jac[:, 1, 2] = r * ux, dr2 * uy, s_s23 * uy
        jac[:, 2, 0], jac[:, 2, 1], jac[:, 2, 2] = 0.0, dz2, -s_c23
        return jac
