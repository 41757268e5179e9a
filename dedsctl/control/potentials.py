"""Potential functions phi(sigma) with gradients -- the elements of Omega_phi.

Every potential is a scalar navigation function whose descent is the control
objective:

* :class:`QuadraticPotential` -- ``phi = sigma^T sigma`` (Hart et al. eq. 1), used for
  any error signal (foot position, reference posture).
* :class:`SupportMomentPotential` -- contact configuration (phi1 of Huber & Grupen):
  with equal loads on the three feet of a tripod, the residual moment of gravity about
  the COM is proportional to ``sigma = centroid(feet) - com``; phi1 = sigma^T sigma.
  Minimising it over the free foot's position places that foot so the COM is centred
  in the support triangle.  :func:`support_margin_potential` is the smooth soft-min of
  the edge distances, the stability measure the predicates threshold.
* :class:`ConditioningPotential` -- kinematic conditioning (phi2): manipulability
  ``sqrt(det(J J^T))`` of each leg, weighted by a joint-range factor.  The factor is
  needed because the manipulability of a yaw-pitch-pitch leg does not depend on its
  hip-yaw angle at all (det J = l1 l2 r sin(knee)); the range factor (Tsai 1986 style
  joint-limit penalisation) makes the mid-range of the hip yaw the best-conditioned
  posture, and that is what turns the body.
* the harmonic path potential phi0 lives in :mod:`dedsctl.control.harmonic`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dedsctl.control.geometry import edge_distances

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

    def gradient_foot(self, com: ArrayLike, feet: Sequence[ArrayLike], index: int) -> Array:
        """d phi / d f_index (xy): ``2 sigma / 3`` -- every foot shifts the centroid by a third."""
        del index  # symmetric in the feet
        return 2.0 * self.sigma(com, feet) / 3.0

    def gradient_com(self, com: ArrayLike, feet: Sequence[ArrayLike]) -> Array:
        return -2.0 * self.sigma(com, feet)


def support_margin_potential(com: ArrayLike, feet: Sequence[ArrayLike], scale: float = 0.01) -> float:
    """Smooth stability potential: ``scale * log(sum exp(-d_k/scale))`` = minus the soft-min margin.

    Decreases as the COM moves inside the triangle, away from the closest edge; tends
    to ``-margin`` as ``scale -> 0``.  Degenerate triangles give ``+inf``.
    """
    d = edge_distances(com, feet)
    if not np.all(np.isfinite(d)):
        return float("inf")
    z = -d / scale
    zmax = z.max()
    return float(scale * (zmax + np.log(np.exp(z - zmax).sum())))


def manipulability(jac: ArrayLike) -> float:
    """Yoshikawa's manipulability ``sqrt(det(J J^T))`` (0 at a singularity)."""
    j = np.atleast_2d(np.asarray(jac, dtype=float))
    return float(np.sqrt(max(np.linalg.det(j @ j.T), 0.0)))


def joint_range_factor(q: ArrayLike, lower: ArrayLike, upper: ArrayLike) -> float:
    """Product over joints of ``4 (q - lo)(hi - q) / (hi - lo)^2`` in [0, 1]; 1 at mid-range."""
    q, lo, hi = (np.asarray(v, dtype=float) for v in (q, lower, upper))
    s = 4.0 * (q - lo) * (hi - q) / (hi - lo) ** 2
    return float(np.prod(np.clip(s, 0.0, 1.0)))


class ConditioningPotential:
    """phi2: kinematic conditioning of a set of legs, to be *maximised*.

    ``value(qs) = sum_i log( manipulability(J_i(q_i)) * range(q_i)^beta )``: the log
    makes the legs' contributions additive and punishes any single leg near a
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
            return -1e6
        return float(np.log(m) + self.beta * np.log(r))

    def value(self, qs: Sequence[ArrayLike]) -> float:
        return float(sum(self.leg_value(q) for q in qs))

    def gradient(self, q: ArrayLike, eps: float = 1e-5) -> Array:
        """Central-difference gradient of one leg's term (analytic forms add nothing here)."""
        q = np.asarray(q, dtype=float)
        g = np.zeros_like(q)
        for k in range(q.size):
            dq = np.zeros_like(q)
            dq[k] = eps
            g[k] = (self.leg_value(q + dq) - self.leg_value(q - dq)) / (2 * eps)
        return g
