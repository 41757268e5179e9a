"""Controllers c(phi, sigma, tau): reference increments ``dtau = J# dsigma``.

A controller binds a potential over a feedback signal sigma to motor variables tau.
At every control tick it contributes a :class:`TaskTerm`: the Jacobian from tau to
sigma and the task-space increment that descends phi.  Keeping the term explicit
(rather than only the resulting ``dtau``) is what lets :mod:`composition` project
inferior controllers into the nullspace of superior ones.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dedsctl.control.pinv import damped_pinv

Array = NDArray[np.float64]


@dataclass(frozen=True)
class TaskTerm:
    """One controller's request at one tick: ``jacobian @ dtau`` should equal ``dsigma``."""

    jacobian: Array  # (m, n): d sigma / d tau
    dsigma: Array  # (m,): desired change of sigma (descent direction of phi, scaled)

    def increment(self, lam: float = 1e-3) -> Array:
        """The stand-alone reference increment ``dtau = J# dsigma``."""
        return damped_pinv(self.jacobian, lam) @ self.dsigma


@dataclass
class Controller:
    """c(phi, sigma, tau) for a potential with gradient over sigma.

    ``sigma_of(tau)`` returns the feedback signal, ``jacobian_of(tau)`` its Jacobian
    and ``grad_phi(sigma)`` the potential's gradient; ``step`` returns the gradient
    descent increment ``dtau = -gain * J# grad_phi``.
    """

    sigma_of: Callable[[Array], Array]
    jacobian_of: Callable[[Array], Array]
    phi: Callable[[Array], float]
    grad_phi: Callable[[Array], Array]
    gain: float = 0.5

    def term(self, tau: Array) -> TaskTerm:
        sigma = self.sigma_of(tau)
        return TaskTerm(np.atleast_2d(self.jacobian_of(tau)), -self.gain * self.grad_phi(sigma))

    def step(self, tau: Array, lam: float = 1e-3) -> Array:
        return self.term(tau).increment(lam)

    def potential(self, tau: Array) -> float:
        return float(self.phi(self.sigma_of(tau)))
