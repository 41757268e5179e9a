"""Thing, the quadruped of Huber & Grupen, as a robot of dedsctl (docs/robot.md).

The package is the robot's module (``module: __init__.py`` in robot.yaml): its body (:mod:`.body`:
settings, legs, kinematics, stance rules) and its two laws (:mod:`.laws`: ``tripod_contact`` and
``yaw_conditioning``, registered on import).  It ships as ``dedsctl.robots.quadruped``.
"""

from __future__ import annotations

from . import laws  # noqa: F401 -- registers the law kinds
from .body import QuadrupedBody

BODY = QuadrupedBody
