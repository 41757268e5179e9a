"""The control basis: potentials, controllers, prioritized composition, convergence predicates.

This package is pure numpy and never imports a simulator, so that the same control
laws can drive PyBullet, another simulator or hardware.  A controller c(phi, sigma, tau)
(Hart, Sen & Grupen, eq. 1) descends a potential phi over a feedback signal sigma by
reference increments on motor variables tau, ``dtau = J# dsigma``; controllers are
combined by the "subject-to" nullspace projection (eq. 2); and the error dynamics
(phi, phidot) give each controller a discrete predicate in {X, -, 0, 1}.
"""

from dedsctl.control.composition import nullspace_projector, prioritized_increment
from dedsctl.control.controller import Controller, TaskTerm
from dedsctl.control.geometry import centroid, point_in_triangle, triangle_margin
from dedsctl.control.harmonic import HarmonicPath, relax_laplace
from dedsctl.control.kinematics import LegModel
from dedsctl.control.pinv import damped_pinv
from dedsctl.control.potentials import (
    ConditioningPotential,
    QuadraticPotential,
    SupportMomentPotential,
    manipulability,
    support_margin_potential,
)
from dedsctl.control.predicates import ConvergenceMonitor, PredicateValue, convergence_predicate

__all__ = [
    "ConditioningPotential",
    "Controller",
    "ConvergenceMonitor",
    "HarmonicPath",
    "LegModel",
    "PredicateValue",
    "QuadraticPotential",
    "SupportMomentPotential",
    "TaskTerm",
    "centroid",
    "convergence_predicate",
    "damped_pinv",
    "manipulability",
    "nullspace_projector",
    "point_in_triangle",
    "prioritized_increment",
    "relax_laplace",
    "support_margin_potential",
    "triangle_margin",
]
