"""Episodes on Dexter: reset, the experimenter's presentation, actions (composites and programs), outcomes.

A *session* holds one world, one body, one experimenter and the control-basis runtime for one stage.
An action is either a subject-to composite of the stage's laws -- run by the robot-generic runtime
to its primary's convergence event or the timeout -- or a *program* of an earlier stage
(``robots/dexter/programs.yaml``): its policy is run, one action of its own level at a time, until
its goal predicate reads 1 or its action cap; its own predicate then reads the goal's value
(−, 0 or 1), and X before it ever ran (Fig. 1 of the paper: a program is one temporally extended
action with three outcomes).  A program's predicates are those of the spec it was written for.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from dedsctl.backends.pybullet.dexter import laws as _laws  # noqa: F401 (registers the law kinds)
from dedsctl.backends.pybullet.dexter.body import DexterBody
from dedsctl.backends.pybullet.dexter.experimenter import Experimenter, Presentation
from dedsctl.backends.pybullet.dexter.settings import DexterSettings
from dedsctl.backends.pybullet.dexter.world import DexterWorld
from dedsctl.control.predicates import PredicateValue as P
from dedsctl.control.runtime import ExecutionSettings, Runtime
from dedsctl.errors import Position, UserError
from dedsctl.spec.yamlpos import load_yaml
from dedsctl.synthesis.controllers import Composite, Controller, normalize_action_name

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


@dataclass(frozen=True)
class PredicateBinding:
    """One predicate of a spec: a law on inputs, or a program's outcome."""

    name: str
    law: str | None
    inputs: tuple[str, ...] = ()
    program: str | None = None


def predicate_bindings(spec: Any) -> tuple[PredicateBinding, ...]:
    """From a loaded spec (``spec.predicates``: name -> object with ``law``, ``input``, ``program``)."""
    out = []
    for name, p in spec.predicates.items():
        out.append(PredicateBinding(str(name), p.law, tuple(p.input or ()), getattr(p, "program", None)))
    return tuple(out)


@dataclass(frozen=True)
class Rule:
    when: dict[str, tuple[str, ...]]  # predicate -> accepted values (all must hold)
    action: str  # an action name, or "stop"

    def matches(self, state: Mapping[str, str]) -> bool:
        return all(state[p] in vals for p, vals in self.when.items())


@dataclass(frozen=True)
class Program:
    """A hand-written (or learned) policy: first matching rule wins."""

    name: str
    goal: str  # the predicate whose 1 ends it
    actions: tuple[str, ...]  # the stage's action set A_i (random policies draw from it)
    rules: tuple[Rule, ...]
    state: tuple[PredicateBinding, ...] = ()  # its spec's predicates, in order
    cap: int = 20
    features: dict[str, str] = field(default_factory=dict)  # feature rebinding when run inside another stage
    spec: str | None = None  # the spec file it was written for (relative to programs.yaml)

    def choose(self, state: Mapping[str, str]) -> str | None:
        for rule in self.rules:
            if rule.matches(state):
                return None if rule.action == "stop" else rule.action
        return None


def load_programs(path: Path) -> dict[str, Program]:
    """``programs.yaml``: name -> {goal, actions, policy: [{when: {p: v | [v...]}, do: action}], cap}."""
    pos = Position(str(path))
    try:
        data = load_yaml(path).data  # bounded, positioned errors
        out = {}
        for name, d in data.items():
            rules = []
            for r in d["policy"]:
                when = {
                    str(k): tuple(str(x) for x in (v if isinstance(v, list) else [v]))
                    for k, v in (r.get("when") or {}).items()
                }
                rules.append(Rule(when, normalize_action_name(str(r["do"])) if r["do"] != "stop" else "stop"))
            actions = tuple(normalize_action_name(str(a)) for a in d["actions"])
            state = tuple(
                PredicateBinding(
                    str(p), v.get("law"), tuple(str(r) for r in v.get("input") or ()), v.get("program")
                )
                for p, v in d["state"].items()
            )
            names = {b.name for b in state}
            for r in rules:
                for p in r.when:
                    if p not in names:
                        raise UserError(f"program {name}: rule names unknown predicate '{p}'", pos)
            if d["goal"] not in names:
                raise UserError(f"program {name}: goal '{d['goal']}' is not one of its predicates", pos)
            for r in rules:
                if r.action != "stop" and r.action not in actions:
                    raise UserError(f"program {name}: action '{r.action}' is not in its actions", pos)
            out[str(name)] = Program(
                name=str(name),
                goal=str(d["goal"]),
                actions=actions,
                rules=tuple(rules),
                state=state,
                cap=int(d.get("cap", 20)),
                features={str(k): str(v) for k, v in (d.get("features") or {}).items()},
                spec=d.get("spec"),
            )
    except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError) as err:
        raise UserError(f"cannot read programs: {err}", pos) from None
    return out


def parse_action(name: str, programs: Mapping[str, Program]) -> Composite | str:
    """``law(in)->out ◁ …`` as a composite (primary first), or a program's name."""
    name = normalize_action_name(name)
    if name in programs:
        return name
    chain = []
    for part in reversed(name.split("◁")):
        part = part.strip()
        head, _, outs = part.partition("->")
        law, _, ins = head.partition("(")
        if not outs or not ins.endswith(")"):
            raise UserError(f"cannot read action '{name}' (want law(inputs)->outputs)")
        chain.append(Controller(law, tuple(ins[:-1].split(",")), tuple(outs.split(",")), None))
    return Composite(tuple(chain))


class DexterSession:
    """One stage of Dexter: world, body, experimenter and runtime."""

    def __init__(
        self,
        settings: DexterSettings,
        stage: int,
        programs: Mapping[str, Program],
        gui: bool = False,
        execution: ExecutionSettings = DEXTER_EXECUTION,
    ) -> None:
        self.settings = settings
        self.stage = stage
        self.programs = dict(programs)
        self.world = DexterWorld(settings, gui=gui)
        self.body = DexterBody(settings)
        self.experimenter = Experimenter(settings.raw["experimenter"], stage)
        self.world.tick_hooks.append(self.experimenter.tick)
        self.runtime = Runtime(self.world, self.body, (), execution)
        self.outcomes: dict[str, P] = {}
        self.features: dict[str, str] = {}
        self.sim_steps = 0

    # -- episodes ---------------------------------------------------------------------------
    def reset(self, seed: int) -> Presentation:
        rng = np.random.default_rng(seed)
        self.world.rng = np.random.default_rng(seed + 1_000_003)
        self.runtime.reset(rng)
        presentation = self.experimenter.begin(self.world, rng)
        self.world.step(int(0.3 / self.world.time_step))  # the experimenter's object comes to rest
        self.outcomes = {}
        self.features = {}
        return presentation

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
        acted = self.acted_on(bound)
        controllers = [
            {"controller": c.name, "law": c.law, "input": list(c.input), "bound": b.name, "entity": e}
            for c, b, e in zip(parsed.controllers, bound.controllers, acted, strict=True)
        ]
        return {"converged": ex.converged, "sim_steps": ex.sim_steps, "controllers": controllers}

    def acted_on(self, composite: Composite) -> list[str | None]:
        """Per controller, the entity (a body of the world) it acted on, measured now -- what the MMI's
        per-entity catalogs are keyed by: track/cond, the object whose blob of its feature it selects (the
        blue patch belongs to the ball); grab, the body both fingertips press on; reach, the saturated
        entity its target was triangulated from (the nearest in direction from the shoulder); else None."""
        from dedsctl.backends.pybullet.dexter.sensors import entity_geometry

        state = self.world.snapshot()
        by_uid = {uid: name for name, uid in self.world.ids.items()}
        geometry = entity_geometry(self.world)
        owner = {ent: by_uid.get(g[3]) for ent, g in geometry.items()}
        out: list[str | None] = []
        for c in composite.controllers:
            kind = self.body.law_for(c.law).kind if c.law in self.body.law_kinds else None
            entity = None
            if kind in ("track", "cond"):
                blob = self.body.select_blob(state, c.input[0])
                entity = owner.get(blob.entity) if blob is not None else None
                if kind == "cond" and self.body.held_point(state, c.input[0]) is None:
                    entity = None
            elif kind == "grab":
                uid = self.body.grasped_body(state)
                entity = by_uid.get(uid) if uid is not None else None
            elif kind == "reach" and self.body.memory.reach_target is not None:
                shoulder = np.asarray(self.body.law_settings.workspace[:3])
                aim = self.body.memory.reach_target - shoulder
                feature = self.settings.features.get(self.body.law_settings.reach_feature)
                best = None
                for ent in feature.entities if feature is not None else ():
                    d = geometry[ent][0] - shoulder
                    cos = float(aim @ d / (np.linalg.norm(aim) * np.linalg.norm(d) + 1e-12))
                    if best is None or cos > best[0]:
                        best = (cos, owner.get(ent))
                entity = best[1] if best is not None else None
            out.append(entity)
        return out

    def run_program(self, name: str, cap: int | None = None) -> dict[str, Any]:
        """Run program ``name`` to its goal or its cap; its predicate then reads the goal's value."""
        prog = self.programs[name]
        preds = prog.state
        saved = self.features
        self.features = {**prog.features, **saved}
        actions = 0
        state = self.observe(preds)
        steps = []  # its own level's steps: what the MMI reads its inner events from
        while actions < (cap or prog.cap) and state[prog.goal] != "1":
            choice = prog.choose(state)
            if choice is None:
                break
            result = self.execute(choice)
            actions += 1
            nxt = self.observe(preds)
            steps.append({"action": choice, "state": state, "next": nxt, "result": result})
            state = nxt
        value = P(state[prog.goal])
        self.outcomes[name] = P.NO_REFERENCE if value is P.UNKNOWN else value
        self.features = saved
        return {"program": name, "actions": actions, "outcome": self.outcomes[name].value, "steps": steps}

    def close(self) -> None:
        self.world.close()
