"""The multi-modal imperative (Hart, Sen & Grupen, §IV, eq. 3): r = |C| · [m_i ∧ c_i ∉ C], per entity.

* **Control transition event m_i**: a controller c_i of the action just run whose feedback is
  ``direct`` in its spec moved its own predicate from ≠ 1 to 1 (before/after the action, as the session
  observed them).  A member its composite left no freedom (``engaged`` false in the session's record:
  eq. 2 projected its whole task away) caused nothing and asserts no event, whatever its predicate did
  (track ◁ saccade: a saccade that happens to centre the cue is the saccade's doing).  ``indirect`` laws
  (saccade, reach, cond: a model or a kinematic transform) are never paid, whatever their predicates do.
  A *program* run as an action (spec ``programs:``, feedback ``direct`` by default) is itself a
  controller: its event is its predicate (its goal's outcome) reaching 1.
* **Entity**: what the controller acted on, measured by the session from the simulated state (the object
  whose blob track converged on, the body grab holds, ...).  A program's event acts on the entity of the
  inner event that brought its goal to 1.  An event without a measured entity is recorded and paid 0.
* **Catalog** C(entity): the control configurations c_i(φ, σ, τ) -- the *bound* controller name, e.g.
  ``track(saturated)->head`` when SaccadeTrack runs on ``saturated``, or a program's name -- that
  asserted an event on it.  A new entry is appended and paid the catalog's new size: seeing the ball pays 1,
  the next new affordance on the same ball 2, a grasp after those 3.  A repeat pays 0.
* **Scope** (``catalog_scope``): ``episode`` (default) -- each episode presents its entities anew, so
  catalogs are emptied at every reset; ``lifetime`` -- catalogs live for the whole training run, so each
  affordance pays once per run (then later episodes are unrewarded and run to the cap).
* **Programs and levels**: a program's *outcome* event (its predicate reaching 1) is the transition
  its inner goal event already made, seen from the level above (Fig. 1): the affordance is the one the
  lower level discovered -- "already in the catalog" -- so by default (``pay_programs`` false) it adds
  no entry and pays 0.  The events of a program's *inner* steps (depth ≥ 1) fill the same per-entity
  catalogs and are the lower level's rewards, so the catalog of an entity deepens along the curriculum:
  SaccadeTrack seeing the ball (its inner track) 1, then a grasp of that ball 2 (stage 2), then the
  blue patch tracked on it 3 (stage 3).  The current level is paid its own laws' new entries at depth
  0, and exactly those end its episode ("when the current level of the hierarchy receives a new reward
  not in the catalog", §VI).  ``pay_programs`` true is the former reading, kept for comparison: the
  outcome is a new entry named after the program and pays the level (without ending its episode).

Pure bookkeeping on what the session returned: no simulator is imported here.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

CATALOG_SCOPES = ("episode", "lifetime")


class Binding(Protocol):
    """A predicate of a level's state (the session's PredicateBinding)."""

    name: str
    law: str | None
    inputs: tuple[str, ...]
    program: str | None


@dataclass(frozen=True)
class ControlEvent:
    """m_i: ``configuration`` brought its predicate from ≠ 1 to 1, acting on ``entity``."""

    configuration: str  # the bound controller's name, or a program's name
    entity: str | None
    depth: int  # 0: in an action the current level chose; k: inside k nested programs
    primitive: bool  # a law's controller (False: a program's outcome)
    predicate: str  # the predicate that reached 1, at its level


@dataclass(frozen=True)
class Payment:
    event: ControlEvent
    reward: float  # |C| after the new entry, or 0 (a repeat, no entity)


@dataclass
class Catalogs:
    """Per-entity catalogs of control configurations (eq. 3's C), with their scope."""

    scope: str = "episode"
    entries: dict[str, list[str]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.scope not in CATALOG_SCOPES:
            raise ValueError(f"catalog_scope is one of {', '.join(CATALOG_SCOPES)}, not {self.scope!r}")

    def begin_episode(self) -> None:
        """A reset: the experimenter presents anew; an episode-scoped catalog forgets."""
        if self.scope == "episode":
            self.entries = {}

    def pay(self, event: ControlEvent) -> float:
        """Eq. 3 for one event: append a new configuration and return |C|, else 0."""
        if event.entity is None:
            return 0.0
        catalog = self.entries.setdefault(event.entity, [])
        if event.configuration in catalog:
            return 0.0
        catalog.append(event.configuration)
        return float(len(catalog))

    def catalog(self, entity: str) -> tuple[str, ...]:
        return tuple(self.entries.get(entity, ()))


def is_direct(feedback: Mapping[str, str], name: str) -> bool:
    """Direct unless the spec says ``indirect`` (the spec language's default is ``direct``)."""
    return feedback.get(name, "direct") == "direct"


def _law_predicate(bindings: Sequence[Binding], law: str, inputs: Sequence[str]) -> str | None:
    for b in bindings:
        if b.program is None and b.law == law and tuple(b.inputs) == tuple(inputs):
            return b.name
    return None


def _program_predicate(bindings: Sequence[Binding], program: str) -> str | None:
    for b in bindings:
        if b.program == program:
            return b.name
    return None


def _rose(before: Mapping[str, str], after: Mapping[str, str], predicate: str | None) -> bool:
    return predicate is not None and before.get(predicate) != "1" and after.get(predicate) == "1"


def control_events(
    before: Mapping[str, str],
    after: Mapping[str, str],
    result: Mapping[str, Any],
    bindings: Sequence[Binding],
    programs: Mapping[str, Any],
    feedback: Mapping[str, str],
    depth: int = 0,
) -> list[ControlEvent]:
    """The events of one action, in time order (a program's inner events before its own).

    ``result`` is what the session's ``execute`` returned: ``controllers`` (per member of a composite:
    its law, written input, bound name, entity and whether it was engaged -- absent: engaged) or, for a
    program, ``program`` and its inner ``steps`` (each with ``state``, ``next`` and its own ``result``);
    ``programs`` maps a program's name to an object with ``state`` (its bindings) and ``goal``.
    """
    if "program" in result:
        name = str(result["program"])
        prog = programs[name]
        inner: list[ControlEvent] = []
        entity = None
        for step in result.get("steps", ()):
            got = control_events(
                step["state"], step["next"], step["result"], prog.state, programs, feedback, depth + 1
            )
            inner.extend(got)
            if _rose(step["state"], step["next"], prog.goal):
                entity = acting_entity(step["result"], prog.goal, prog.state, programs)
        pred = _program_predicate(bindings, name)
        if is_direct(feedback, name) and _rose(before, after, pred):
            assert pred is not None
            inner.append(ControlEvent(name, entity, depth, False, pred))
        return inner
    out = []
    for c in result.get("controllers", ()):
        law = str(c["law"])
        pred = _law_predicate(bindings, law, c["input"])
        if c.get("engaged", True) and is_direct(feedback, law) and _rose(before, after, pred):
            assert pred is not None
            out.append(ControlEvent(str(c["bound"]), c.get("entity"), depth, True, pred))
    return out


def acting_entity(
    result: Mapping[str, Any],
    predicate: str,
    bindings: Sequence[Binding],
    programs: Mapping[str, Any],
) -> str | None:
    """The entity of the controller (or program) of ``result`` that owns ``predicate``, whether or not
    it was paid: the entity a program's goal event acted on."""
    binding = next((b for b in bindings if b.name == predicate), None)
    if binding is None:
        return None
    if "program" in result:
        if binding.program != result["program"]:
            return None
        prog = programs[str(result["program"])]
        for step in reversed(result.get("steps", ())):
            if _rose(step["state"], step["next"], prog.goal):
                return acting_entity(step["result"], prog.goal, prog.state, programs)
        return None
    for c in result.get("controllers", ()):
        if binding.law == c["law"] and tuple(binding.inputs) == tuple(c["input"]):
            return c.get("entity")
    return None


def pay_events(
    catalogs: Catalogs, events: Sequence[ControlEvent], pay_programs: bool = False
) -> list[Payment]:
    """Pay each event in order (a later event sees the entries of the earlier ones).  A program's
    outcome event (``primitive`` false) is its inner goal event seen from above: no entry, 0 -- unless
    ``pay_programs``, where it enters the catalog under the program's name."""
    return [Payment(e, catalogs.pay(e) if e.primitive or pay_programs else 0.0) for e in events]


def level_reward(payments: Sequence[Payment]) -> float:
    """What the current level is paid for one action: its depth-0 events (a program's outcome pays only
    when :func:`pay_events` was told ``pay_programs``); inner events are the lower levels' rewards."""
    return float(sum(p.reward for p in payments if p.event.depth == 0))


def level_discovery(payments: Sequence[Payment]) -> bool:
    """Whether the current level's own laws earned a new reward (what ends its episode)."""
    return any(p.reward > 0 and p.event.depth == 0 and p.event.primitive for p in payments)
