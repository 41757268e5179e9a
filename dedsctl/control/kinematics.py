"""Kinematic model of one yaw-pitch-pitch leg (hip yaw, hip pitch, knee), in numpy.

The controllers need foot positions, Jacobians and inverse kinematics at postures
that are not (yet) the simulated one -- a foothold search, the conditioning of a body
rotation that has not happened -- so the model is analytic rather than a simulator
query.  Conventions (body frame, z up): the hip-yaw axis sits at ``hip`` and points
up; at zero yaw the leg points along the body-frame angle ``angle``; positive pitch
raises the thigh; positive knee bends the shank down.  ``q = (yaw, pitch, knee)``.
"""

from __future__ import annotations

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
    c_thigh2: Array  # thigh**2, shank**2 and 2 thigh shank as the scalar IK computes them
    c_shank2: Array
    c_den: Array


class LegSet:
    """Several :class:`LegModel` legs evaluated at once: row k of every argument is leg ``legs[k]``.

    The per-tick controllers and predicates need a dozen foot positions, inverse
    kinematics and Jacobians per control tick (every planted leg at several body yaws);
    one numpy pass over all of them replaces a dozen calls on 3-vectors, whose cost is
    numpy's per-call overhead, not arithmetic.  Every element goes through the same
    operations in the same order as the single-leg methods, so the results are the same
    numbers (the tests check equality, not closeness).  ``legs`` is a tuple of leg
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
                c_thigh2=np.array([m.thigh**2 for m in ms], dtype=float),
                c_shank2=np.array([m.shank**2 for m in ms], dtype=float),
                c_den=np.array([2 * m.thigh * m.shank for m in ms], dtype=float),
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

    def ik(self, legs: tuple[int, ...], p: Array) -> tuple[Array, NDArray[np.bool_]]:
        """Knee-up IK of legs ``legs`` for foot points ``p`` (N, 3): (q clipped to limits, reachable)."""
        g = self.rows(legs)
        d = p - g.hip
        dx, dy, z = d[:, 0], d[:, 1], d[:, 2]
        q = np.empty((len(legs), 3))
        q[:, 0] = (np.arctan2(dy, dx) - g.angle + np.pi) % (2 * np.pi) - np.pi
        r = np.hypot(dx, dy) - g.coxa
        c = (r * r + z * z - g.c_thigh2 - g.c_shank2) / g.c_den
        ok = (c >= -1.0) & (c <= 1.0)
        gamma = -np.arccos(np.clip(c, -1.0, 1.0))
        q[:, 1] = np.arctan2(z, r) - np.arctan2(g.shank * np.sin(gamma), g.thigh + g.shank * np.cos(gamma))
        q[:, 2] = -gamma
        ok &= ((q >= g.lower - 1e-9) & (q <= g.upper + 1e-9)).all(axis=1)
        return np.clip(q, g.lower, g.upper), ok
