"""Episodes of an episodic robot: reset with an experimenter, actions (composites and programs), outcomes.

A *session* holds one world, one body, one experimenter and the control-basis runtime for one stage.
An action is either a subject-to composite of the stage's laws -- run by the robot-generic runtime
to its primary's convergence event or the timeout -- or a *program* of an earlier stage
(:mod:`dedsctl.backends.programs`): its policy is run, one action of its own level at a time, until
its goal predicate reads 1 or its action cap; its own predicate then reads the goal's value
(−, 0 or 1), and X before it ever ran (Fig. 1 of Hart, Sen & Grupen: a program is one temporally
extended action with three outcomes); a learned program also stops when an action leaves its state
unchanged (``Program.stop_unchanged``), unless that action is one it may repeat there (``Program.repeat``:
it was not stuck in that state in training), and then after as many tries in a row as training's rate of
leaving gives it -- and where training valued other actions in that state (``Program.alternatives``) it
takes those, in rank order, before it stops (:class:`~dedsctl.backends.programs.RankedChoice`).
A program's predicates are those of the spec it was written for.

Nothing here imports a simulator: the robot (e.g. ``robots/dexter/session.py``) builds its world, body
and experimenter and hands them over.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any, Protocol

import numpy as np

from dedsctl.backends.programs import PredicateBinding, Program, RankedChoice, parse_action
from dedsctl.control.law import Body
from dedsctl.control.predicates import PredicateValue as P
from dedsctl.control.runtime import ExecutionSettings, Runtime
from dedsctl.synthesis.controllers import Composite


class Presentation(Protocol):
    """What an experimenter presented in one episode (the robot's own class carries more)."""

    achievable: bool  # whether what the stage's goal needs was presented
    mode: str  # a word for the presentation ("absent", "handed", ...)


class Experimenter(Protocol):
    """Sets up each episode (seeded) and may act on the world every control tick."""

    def draw(self, rng: np.random.Generator, world: Any, presentation: float | None = None) -> Presentation:
        """The seeded choice ``begin`` makes first, without touching the world (evaluation previews
        achievable seeds with it).  ``presentation``: the uniform on [0, 1) the decision whether to
        present takes instead of its own draw (a training schedule; the rest of the draw is unchanged)."""
        ...

    def begin(self, world: Any, rng: np.random.Generator, presentation: float | None = None) -> Presentation:
        ...

    def tick(self, world: Any) -> None: ...

    def idle(self, world: Any) -> bool:
        """Whether it will not act on the world again this episode (False when it cannot tell): a
        world at rest with an idle experimenter lets an action end early (the runtime's quiescence)."""
        ...


class EpisodicSession:
    """One stage of an episodic robot: world, body, experimenter and runtime.

    ``world`` is a :class:`~dedsctl.control.world.World` that also has ``tick_hooks`` (called every
    control tick), ``idle_checks`` (all must hold for :meth:`~dedsctl.control.world.World.at_rest`),
    ``rng`` (sensor noise), ``time_step``, ``step(n)`` and ``close()``.
    """

    def __init__(
        self,
        world: Any,
        body: Body,
        experimenter: Experimenter,
        stage: int,
        programs: Mapping[str, Program],
        execution: ExecutionSettings,
        present_settle: float = 0.3,
    ) -> None:
        self.stage = stage
        self.programs = dict(programs)
        self.world = world
        self.body = body
        self.experimenter = experimenter
        self.world.tick_hooks.append(self.experimenter.tick)
        self.world.idle_checks.append(lambda: bool(self.experimenter.idle(self.world)))
        self.runtime = Runtime(self.world, self.body, (), execution)
        self.present_settle = present_settle  # s the presented objects are given to come to rest
        self.outcomes: dict[str, P] = {}
        self.features: dict[str, str] = {}
        self.sim_steps = 0
        self._draws_first = False  # a reset has shown that the experimenter's draw is its first use of rng

    # -- episodes ---------------------------------------------------------------------------
    def reset(self, seed: int, presentation: float | None = None) -> Presentation:
        """A new episode: the robot back to its start, the experimenter's presentation drawn from
        ``seed`` (``presentation``: the uniform its decision whether to present takes, from a training
        schedule; None: its own draw, as every evaluation episode)."""
        rng = np.random.default_rng(seed)
        self.world.rng = np.random.default_rng(seed + 1_000_003)
        fresh = rng.bit_generator.state
        self.runtime.reset(rng)
        self._draws_first = rng.bit_generator.state == fresh  # the robot's reset drew nothing from rng
        shown = self.experimenter.begin(self.world, rng, presentation)
        self.world.step(int(self.present_settle / self.world.time_step))
        self.outcomes = {}
        self.features = {}
        return shown

    def preview(self, seed: int) -> Presentation | None:
        """What ``reset(seed)`` will present, without touching the world (None: cannot tell yet).

        The experimenter's ``draw(rng, world)`` is the seeded choice its ``begin`` makes first; it is
        what ``reset(seed)`` presents when nothing used the episode's generator before it, which a
        reset checks (the generator's state is unchanged by the robot's own reset) -- so evaluation
        finds its achievable seeds without simulating the rest."""
        if not self._draws_first:
            return None
        return self.experimenter.draw(np.random.default_rng(seed), self.world)

    def observe(self, predicates: Sequence[PredicateBinding]) -> dict[str, str]:
        state = self.world.snapshot()
        out = {}
        for p in predicates:
            if p.program is not None:
                out[p.name] = self.outcomes.get(p.program, P.UNKNOWN).value
            else:
                inputs = tuple(self.features.get(r, r) for r in p.inputs)
                out[p.name] = self.body.law_for(p.law).observe(self.body, inputs, state).value
        return out

    # -- actions ----------------------------------------------------------------------------
    def execute(self, action: str) -> dict[str, Any]:
        """Run one action of the current level; returns what happened (for the step record)."""
        parsed = parse_action(action, self.programs)
        if isinstance(parsed, str):
            return self.run_program(parsed)
        bound = Composite(
            tuple(
                replace(c, input=tuple(self.features.get(r, r) for r in c.input)) for c in parsed.controllers
            )
        )
        ex = self.runtime.execute(bound)
        self.sim_steps += ex.sim_steps
        controllers = [  # per member (primary first): what the MMI reads (dedsctl/learning/mmi.py)
            {"controller": c.name, "law": c.law, "input": list(c.input), "bound": b.name, "entity": e,
             "engaged": free}
            for c, b, e, free in zip(parsed.controllers, bound.controllers, self.acted_on(bound), ex.engaged,
                                     strict=True)
        ]
        return {"converged": ex.converged, "quiescent": ex.quiescent, "sim_steps": ex.sim_steps,
                "controllers": controllers}

    def acted_on(self, composite: Composite) -> list[str | None]:
        """Per controller of ``composite``, the entity (a body of the world) it acted on, measured after it
        ran; the MMI's catalogs are per entity.  A robot that can tell overrides this (None: unknown)."""
        return [None] * len(composite.controllers)

    def run_program(self, name: str, cap: int | None = None) -> dict[str, Any]:
        """Run program ``name`` to its goal or its cap; its predicate then reads the goal's value."""
        prog = self.programs[name]
        preds = prog.state
        saved = self.features
        self.features = {**prog.features, **saved}
        actions = 0
        state = self.observe(preds)
        steps = []  # its own level's steps: where the MMI finds its inner events
        names = [b.name for b in preds]
        ranked = RankedChoice(lambda code: prog.choose(dict(zip(names, code, strict=True))),
                              prog.persistence)
        while actions < (cap or prog.cap) and state[prog.goal] != "1":
            # a learned program stops once every ranked action of its state left it unchanged as often
            # as it may (its value did not ascend: its convergence event); a hand-written one loops
            choice = ranked.choose(prog.code(state)) if prog.stop_unchanged else prog.choose(state)
            if choice is None:
                break
            result = self.execute(choice)
            actions += 1
            nxt = self.observe(preds)
            steps.append({"action": choice, "state": state, "next": nxt, "result": result})
            if nxt == state:
                ranked.stayed()
            state = nxt
        value = P(state[prog.goal])
        self.outcomes[name] = P.NO_REFERENCE if value is P.UNKNOWN else value
        self.features = saved
        return {"program": name, "actions": actions, "outcome": self.outcomes[name].value, "steps": steps}

    def close(self) -> None:
        self.world.close()
