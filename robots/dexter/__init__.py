"""Dexter, the humanoid of Hart, Sen & Grupen §VI, as a robot of dedsctl (docs/dexter.md).

The package is the robot's module (``module: __init__.py`` in robot.yaml): its settings
(:mod:`.settings`), world (:mod:`.world`, on the generic PyBullet bindings), senses (:mod:`.sensors`),
body (:mod:`.body`), laws (:mod:`.laws`), experimenter (:mod:`.experimenter`) and the session that
puts them on the generic episode machinery (:mod:`.session`).  It ships as ``dedsctl.robots.dexter``.
"""

from __future__ import annotations

from pathlib import Path

from .body import DexterBody
from .session import DexterSession
from .settings import load_settings

BODY = DexterBody


def open_session(robot_yaml: Path, stage: int, programs, gui: bool = False) -> DexterSession:  # noqa: ANN001
    """The episodic session of one stage (what :func:`dedsctl.backends.episodes.run_episodes` asks for)."""
    return DexterSession(load_settings(robot_yaml), stage, programs, gui=gui)
