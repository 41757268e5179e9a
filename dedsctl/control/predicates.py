"""Convergence predicates p(phi, phidot) in {X, -, 0, 1} (Hart et al. section III-B).

``X`` -- not yet evaluated (no samples); ``-`` -- the controller has no reference
(no target in the feedback signal, e.g. a degenerate support triangle); ``0`` -- phi
is still descending, ``phidot < eps``; ``1`` -- converged, ``phidot >= eps`` with
``eps`` a small negative constant.  Binary specs read ``1`` as true.

phidot is not differenced step to step: contact forces and hence any potential
computed from the simulated state chatter at the physics rate.  The monitor fits a
least-squares slope to phi over a sliding time window, which is the derivative of the
best linear model of the window and rejects zero-mean chatter.
"""

from __future__ import annotations

import math
from collections import deque
from enum import StrEnum


class PredicateValue(StrEnum):
    UNKNOWN = "X"
    NO_REFERENCE = "-"
    DESCENDING = "0"
    CONVERGED = "1"

    def as_bool(self) -> bool:
        """Binary reading used by specs such as the quadruped's: only ``1`` is true."""
        return self is PredicateValue.CONVERGED


def convergence_predicate(phidot: float | None, eps: float, has_reference: bool = True) -> PredicateValue:
    """The four-valued predicate from a (filtered) phidot; ``None`` means not evaluated."""
    if not has_reference:
        return PredicateValue.NO_REFERENCE
    if phidot is None or not math.isfinite(phidot):
        return PredicateValue.UNKNOWN
    return PredicateValue.DESCENDING if phidot < eps else PredicateValue.CONVERGED


class ConvergenceMonitor:
    """Windowed estimate of phidot and the resulting predicate for one controller.

    ``window`` is the time span (s) of the slope fit; the predicate is ``X`` until the
    window holds at least ``min_samples`` samples spanning ``0.8 * window`` and until
    ``min_time`` has passed since the first sample's clock origin (a controller that has
    just been activated has not converged, whatever its phi does in the first ticks).
    With ``relative`` the threshold is ``eps * max(1, |phi|)``: potentials of very
    different scales (a squared swing length in m^2, a log-manipulability sum) converge
    at the same relative rate.
    """

    def __init__(
        self, eps: float, window: float, min_samples: int = 4, min_time: float = 0.0, relative: bool = False
    ) -> None:
        if eps > 0:
            raise ValueError("eps must be a small negative (or zero) constant")
        self.eps = eps
        self.window = window
        self.min_samples = min_samples
        self.min_time = min_time
        self.relative = relative
        self._t: deque[float] = deque()
        self._phi: deque[float] = deque()
        self.has_reference = True

    def reset(self) -> None:
        self._t.clear()
        self._phi.clear()
        self.has_reference = True

    def add(self, t: float, phi: float | None) -> None:
        """Record phi at time t; ``None`` marks a tick without reference."""
        if phi is None or not math.isfinite(phi):
            self.has_reference = False
            return
        self.has_reference = True
        self._t.append(t)
        self._phi.append(float(phi))
        while self._t and self._t[0] < t - self.window:
            self._t.popleft()
            self._phi.popleft()

    @property
    def phi(self) -> float | None:
        return self._phi[-1] if self._phi else None

    def phidot(self) -> float | None:
        """Least-squares slope of phi over the window, or None if the window is not full."""
        if len(self._t) < self.min_samples or self._t[-1] - self._t[0] < 0.8 * self.window:
            return None
        # on Python floats: a dozen samples, fitted every control tick (numpy's per-call cost
        # was the whole cost); the same least-squares formula, round-off apart
        n = len(self._t)
        t_mean = sum(self._t) / n
        p_mean = sum(self._phi) / n
        denom = num = 0.0
        for t, p in zip(self._t, self._phi, strict=True):
            tc = t - t_mean
            denom += tc * tc
            num += tc * (p - p_mean)
        if denom <= 0.0:
            return None
        return num / denom

    def threshold(self) -> float:
        """The eps the current phidot is compared with."""
        if not self.relative:
            return self.eps
        return self.eps * max(1.0, abs(self.phi or 0.0))

    def predicate(self) -> PredicateValue:
        if self.has_reference and self._t and self._t[-1] < self.min_time:
            return PredicateValue.UNKNOWN
        return convergence_predicate(self.phidot(), self.threshold(), self.has_reference)
