"""A stage of Dexter as an episodic session: its world, body and experimenter on the generic machinery.

:class:`~dedsctl.backends.session.EpisodicSession` runs the episodes (reset with the experimenter,
composites and programs as actions, programs' three outcomes); this module only builds the humanoid's
parts from its settings and names the execution settings its laws are tuned for.
"""

from __future__ import annotations

from collections.abc import Mapping

from dedsctl.backends.programs import Program
from dedsctl.backends.session import EpisodicSession
from dedsctl.control.runtime import ExecutionSettings

from . import laws as _laws  # noqa: F401 (registers the law kinds)
from .body import DexterBody
from .experimenter import Experimenter
from .settings import DexterSettings
from .world import DexterWorld

# the packaged robot.yaml's execution: (a test checks they agree); a session takes its robot.yaml's
DEXTER_EXECUTION = ExecutionSettings(
    timeout=2.5,
    settle=0.2,
    observe_window=0.1,
    conv_window=0.2,
    conv_eps=-1e-3,
    conv_relative=True,
    min_time=0.25,
    reset_settle=0.3,
)


class DexterSession(EpisodicSession):
    """One stage of Dexter: world, body, experimenter and runtime."""

    def __init__(
        self,
        settings: DexterSettings,
        stage: int,
        programs: Mapping[str, Program],
        gui: bool = False,
        execution: ExecutionSettings | None = None,
    ) -> None:
        self.settings = settings
        super().__init__(
            DexterWorld(settings, gui=gui),
            DexterBody(settings),
            Experimenter(settings.raw["experimenter"], stage),
            stage,
            programs,
            execution or settings.execution,
        )
