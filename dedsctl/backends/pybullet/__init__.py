"""The PyBullet backend: ``make_backend`` is the entry point.

Importing this package imports pybullet; :mod:`dedsctl.control` never does.
"""

from __future__ import annotations

from typing import Any

from dedsctl.backends.pybullet.backend import PyBulletBackend
from dedsctl.backends.pybullet.world import PyBulletWorld
from dedsctl.backends.robots import load_robot


def make_backend(
    robot: str = "quadruped",
    spec: Any = None,
    seed: int = 0,
    gui: bool = False,
    settings: dict[str, Any] | None = None,
) -> PyBulletBackend:
    """A PyBullet backend for ``robot`` (a name or path) and a loaded ``spec``.

    ``spec`` None means the robot's own spec (its description's ``spec:``).  Raises
    :class:`~dedsctl.errors.UserError` for an unknown robot, a description naming joints
    the URDF lacks, or a spec law the robot does not implement.  ``settings`` overrides
    some of the description's robot settings (e.g. ``{"retarget_footholds": True}``).
    """
    desc = load_robot(robot)
    if desc.file.programs is not None or desc.file.models:
        from dedsctl.errors import UserError

        raise UserError(
            f"robot '{desc.name}' is episodic (programs, an experimenter): simulate --episodes N --spec STAGE"
        )
    if settings:
        desc = desc.with_settings(**settings)
    if spec is None:
        from dedsctl.backends.robots import resolve_spec
        from dedsctl.spec import load_spec

        spec = load_spec(resolve_spec(robot, None))
    return PyBulletBackend(desc, spec, seed=seed, gui=gui)


__all__ = ["PyBulletBackend", "PyBulletWorld", "make_backend"]
