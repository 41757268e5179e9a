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
from dedsctl.synthesis.controllers import Composite

from . import laws as _laws  # noqa: F401 (registers the law kinds)
from .body import DexterBody
from .experimenter import Experimenter
from .sensors import entity_geometry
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

    def acted_on(self, composite: Composite) -> list[str | None]:
        """Per controller, the entity it acted on, measured now (the MMI's catalogs are per entity):
        track/cond, the body whose blob of its feature it selects (the blue patch belongs to the ball; cond
        only while it holds it); grab, the body both fingertips press on; reach, the saturated entity its
        target was triangulated from (the blob's entity when reach was activated: by now the object may have
        moved); saccade, None."""
        state = self.world.snapshot()
        by_uid = {uid: name for name, uid in self.world.ids.items()}
        geometry = entity_geometry(self.world)
        owner = {ent: by_uid.get(g.body) for ent, g in geometry.items()}
        out: list[str | None] = []
        for c in composite.controllers:
            kind = self.body.law_kinds.get(c.law)
            entity = None
            if kind in ("track", "cond"):
                blob = self.body.select_blob(state, c.input[0])
                entity = owner.get(blob.entity) if blob is not None else None
                if kind == "cond" and self.body.held_point(state, c.input[0]) is None:
                    entity = None
            elif kind == "grab":
                uid = self.body.grasped_body(state)
                entity = by_uid.get(uid) if uid is not None else None
            elif kind == "reach":
                entity = owner.get(self.body.memory.reach_entity) if self.body.memory.reach_entity else None
            out.append(entity)
        return out
