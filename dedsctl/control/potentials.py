"""Potential functions phi(sigma) with gradients -- the elements of Omega_phi.

Every potential is a scalar navigation function whose descent is the control
objective:

* :class:`QuadraticPotential` -- ``phi = sigma^T sigma`` (Hart et al. eq. 1), used for
  any error signal (foot position, reference posture).
* :class:`SupportMomentPotential` -- contact configuration (phi1 of Huber & Grupen):
  with equal loads on the three feet of a tripod, the residual moment of gravity about
  the COM is proportional to ``sigma = centroid(feet) - com``; phi1 = sigma^T sigma.
  Minimising it over the free foot's position places that foot so the COM is centred
  in the support triangle.
* :class:`ConditioningPotential` -- kinematic conditioning (phi2): manipulability
  ``sqrt(det(J J^T))`` of each leg, weighted by a joint-range factor.  The factor is
  needed because the manipulability of a yaw-pitch-pitch leg does not depend on its
  hip-yaw angle at all (det J = l1 l2 r sin(knee)); the range factor (Tsai 1986 style
  joint-limit penalisation) makes the mid-range of the hip yaw the best-conditioned
  posture, and that is what turns the body.
* the harmonic path potential phi0 lives in :mod:`dedsctl.control.harmonic`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


class QuadraticPotential:
    """``phi(sigma) = sigma^T sigma`` with gradient ``2 sigma``."""

    def value(self, sigma: ArrayLike) -> float:
        s = np.asarray(sigma, dtype=float)
        return float(s @ s)

    def gradient(self, sigma: ArrayLike) -> Array:
        return 2.0 * np.asarray(sigma, dtype=float)


class SupportMomentPotential:
    """phi1 for a tripod: squared offset between the COM projection and the feet's centroid.

    ``sigma = (f_a + f_b + f_x)/3 - com`` is, up to the factor ``m g``, the residual
    moment about the COM if each foot carried a third of the weight; the contact
    controller drives it to zero by moving the free foot ``f_x``.
    """

    def sigma(self, com: ArrayLike, feet: Sequence[ArrayLike]) -> Array:
        f = np.asarray(feet, dtype=float)[:, :2]
        return f.mean(axis=0) - np.asarray(com, dtype=float)[:2]

    def value(self, com: ArrayLike, feet: Sequence[ArrayLike]) -> float:
        s = self.sigma(com, feet)
        return float(s @ s)

    def over_candidates(self, com: ArrayLike, fixed: Sequence[ArrayLike], xs: Array, ys: Array) -> Array:
        """phi for every candidate position (xs, ys) of the free foot, the other feet ``fixed``.

        Vectorised over any array shape: the contact controller's foothold search
        evaluates it on a grid of reachable points, every control tick while a foot is
        carried, and takes the minimiser.  Computed as ``|f_x - a|^2 / k^2`` with ``a = k com -
        sum(fixed)``, the point where the free foot would put the centroid on the COM: the
        same function in five array operations.
        """
        k = len(fixed) + 1
        ax, ay = k * float(com[0]), k * float(com[1])  # type: ignore[index]
        for f in fixed:
            ax, ay = ax - float(f[0]), ay - float(f[1])  # type: ignore[index]
        dx, dy = np.asarray(xs, dtype=float) - ax, np.asarray(ys, dtype=float) - ay
        return (dx * dx + dy * dy) / (k * k)


def manipulability(jac: ArrayLike) -> float:
    """Yoshikawa's manipulability ``sqrt(det(J J^T))`` (0 at a singularity)."""
    j = np.atleast_2d(np.asarray(jac, dtype=float))
    return float(np.sqrt(max(np.linalg.det(j @ j.T), 0.0)))


def joint_range_factor(q: ArrayLike, lower: ArrayLike, upper: ArrayLike) -> float:
    """Product over joints of ``4 (q - lo)(hi - q) / (hi - lo)^2`` in [0, 1]; 1 at mid-range."""
    q, lo, hi = (np.asarray(v, dtype=float) for v in (q, lower, upper))
    s = 4.0 * (q - lo) * (hi - q) / (hi - lo) ** 2
    return float(np.prod(np.clip(s, 0.0, 1.0)))


SINGULAR = -1e6
"""phi2 of a leg at a singularity or a joint limit: far below any reachable posture's log value."""


def conditioning_value(
    manip: float, q: Sequence[float], lower: Sequence[float], upper: Sequence[float], beta: float = 1.0
) -> float:
    """:meth:`ConditioningPotential.leg_value` from a leg's manipulability and joint angles, on floats.

    The per-tick controllers evaluate a dozen legs per control tick (every planted leg at
    two body yaws), and on 3-vectors numpy's per-call overhead, not arithmetic, was the
    cost; the same formula, round-off apart.
    """
    r = 1.0
    for x, lo, hi in zip(q, lower, upper, strict=True):
        f = 4.0 * (x - lo) * (hi - x) / (hi - lo) ** 2
        r *= 0.0 if f < 0.0 else 1.0 if f > 1.0 else f  # clipped to [0, 1]
    if manip <= 0.0 or r <= 0.0:
        return SINGULAR
    return math.log(manip) + beta * math.log(r)


class ConditioningPotential:
    """phi2: kinematic conditioning of a set of legs, to be *maximised*.

    ``phi2 = sum_i leg_value(q_i)``, ``leg_value(q) = log(manipulability(J(q)) * range(q)^beta)``:
    the log makes the legs' contributions additive and punishes any single leg near a
    singularity or a joint limit.  ``beta`` weights the joint-range factor.
    """

    def __init__(
        self,
        jacobian: Callable[[Array], Array],
        lower: ArrayLike,
        upper: ArrayLike,
        beta: float = 1.0,
    ) -> None:
        self.jacobian = jacobian
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self.beta = beta

    def leg_value(self, q: ArrayLike) -> float:
        q = np.asarray(q, dtype=float)
        m = manipulability(self.jacobian(q))
        r = joint_range_factor(q, self.lower, self.upper)
        if m <= 0.0 or r <= 0.0:
            return SINGULAR
        return float(np.log(m) + self.beta * np.log(r))
