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


class LegSet:
    """Several :class:`LegModel` legs evaluated at once: ``leg[k]`` is the model row k works on.

    The per-tick controllers and predicates need a dozen foot positions, inverse
    kinematics and Jacobians per control tick (every planted leg at several body yaws);
    one numpy pass over all of them replaces a dozen calls on 3-vectors, whose cost is
    numpy's per-call overhead, not arithmetic.  Every element goes through the same
    operations in the same order as the single-leg methods, so the results are the same
    numbers (the tests check equality, not closeness).
    """

    def __init__(self, legs: list[LegModel]) -> None:
        self.legs = legs
        self.hip = np.array([m.hip for m in legs], dtype=float)
        self.angle = np.array([m.angle for m in legs])
        self.coxa = np.array([m.coxa for m in legs])
        self.thigh = np.array([m.thigh for m in legs])
        self.shank = np.array([m.shank for m in legs])
        self.lower = np.array([m.lower for m in legs], dtype=float)
        self.upper = np.array([m.upper for m in legs], dtype=float)
        # the scalar IK's constants, computed with the same Python float operations
        self._c_num = np.array([m.thigh**2 for m in legs]), np.array([m.shank**2 for m in legs])
        self._c_den = np.array([2 * m.thigh * m.shank for m in legs])

    def fk(self, leg: NDArray[np.intp], q: Array) -> Array:
        """Foot centres (N, 3) of legs ``leg`` (N,) at postures ``q`` (N, 3)."""
        q1, q2, q3 = q[:, 0], q[:, 1], q[:, 2]
        a = self.angle[leg] + q1
        thigh, shank, hip = self.thigh[leg], self.shank[leg], self.hip[leg]
        r = self.coxa[leg] + thigh * np.cos(q2) + shank * np.cos(q2 - q3)
        z = thigh * np.sin(q2) + shank * np.sin(q2 - q3)
        return np.stack([hip[:, 0] + r * np.cos(a), hip[:, 1] + r * np.sin(a), hip[:, 2] + z], axis=1)

    def jacobian(self, leg: NDArray[np.intp], q: Array) -> Array:
        """d fk / d q (N, 3, 3) of legs ``leg`` at postures ``q``."""
        q1, q2, q3 = q[:, 0], q[:, 1], q[:, 2]
        a = self.angle[leg] + q1
        ux, uy = np.cos(a), np.sin(a)
        thigh, shank = self.thigh[leg], self.shank[leg]
        c2, s2, c23, s23 = np.cos(q2), np.sin(q2), np.cos(q2 - q3), np.sin(q2 - q3)
        r = self.coxa[leg] + thigh * c2 + shank * c23
        dr2 = -thigh * s2 - shank * s23
        dr3 = shank * s23
        dz2 = thigh * c2 + shank * c23
        dz3 = -shank * c23
        jac = np.empty((len(leg), 3, 3))
        jac[:, 0, 0], jac[:, 0, 1], jac[:, 0, 2] = -r * uy, dr2 * ux, dr3 * ux
        jac[:, 1, 0], jac[:, 1, 1], jac[:, 1, 2] = r * ux, dr2 * uy, dr3 * uy
        jac[:, 2, 0], jac[:, 2, 1], jac[:, 2, 2] = 0.0, dz2, dz3
        return jac

    def ik(self, leg: NDArray[np.intp], p: Array) -> tuple[Array, NDArray[np.bool_]]:
        """Knee-up IK of legs ``leg`` for foot points ``p`` (N, 3): (q clipped to limits, reachable)."""
        d = p - self.hip[leg]
        yaw = np.arctan2(d[:, 1], d[:, 0]) - self.angle[leg]
        yaw = (yaw + np.pi) % (2 * np.pi) - np.pi
        r = np.hypot(d[:, 0], d[:, 1]) - self.coxa[leg]
        z = d[:, 2]
        thigh, shank = self.thigh[leg], self.shank[leg]
        c = (r * r + z * z - self._c_num[0][leg] - self._c_num[1][leg]) / self._c_den[leg]
        ok = (c >= -1.0) & (c <= 1.0)
        gamma = -np.arccos(np.clip(c, -1.0, 1.0))
        pitch = np.arctan2(z, r) - np.arctan2(shank * np.sin(gamma), thigh + shank * np.cos(gamma))
        q = np.stack([yaw, pitch, -gamma], axis=1)
        lo, hi = self.lower[leg], self.upper[leg]
        ok &= np.all(q >= lo - 1e-9, axis=1) & np.all(q <= hi + 1e-9, axis=1)
        return np.clip(q, lo, hi), ok
