"""PyBullet backend for the quadruped: ``make_backend`` is the entry point.

Importing this package imports pybullet; :mod:`dedsctl.control` never does.
"""

from __future__ import annotations

from typing import Any

from dedsctl.backends.pybullet.backend import ExecutionSettings, PhysicsSettings, PyBulletBackend
from dedsctl.backends.pybullet.model import PredicateDef, predicate_defs
from dedsctl.backends.robots import load_robot


def make_backend(
    robot: str = "quadruped", spec: Any = None, seed: int = 0, gui: bool = False
) -> PyBulletBackend:
    """Build a PyBullet backend for ``robot`` (name or path) and the predicates of ``spec``.

    ``spec`` may be a loaded spec (anything with ``.predicates``: an ordered mapping
    name -> (law, inputs)), a path to a spec YAML, a sequence of :class:`PredicateDef`,
    or ``None`` for the repository's ``specs/quadruped.yaml``.  Raises
    :class:`~dedsctl.errors.UserError` for an unknown robot, a description naming
    joints the URDF lacks, or a spec law the robot does not implement.
    """
    return PyBulletBackend(load_robot(robot), predicate_defs(spec), seed=seed, gui=gui)


__all__ = [
    "ExecutionSettings",
    "PhysicsSettings",
    "PredicateDef",
    "PyBulletBackend",
    "make_backend",
    "predicate_defs",
]
