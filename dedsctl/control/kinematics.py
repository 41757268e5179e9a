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
