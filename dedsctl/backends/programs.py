"""Programs: hand-written (or learned) policies over a spec's predicates, run as one action of a later stage.

A program (``robots/<name>/programs.yaml``) names its goal predicate, its stage's action set A_i (a
random policy draws from it), the predicates of the spec it was written for, and rules over their
values (first match wins).  Used as an action of a later stage it is one temporally extended action
with three outcomes (−, 0, 1: Fig. 1 of Hart, Sen & Grupen); its predicate reads X before it ever ran.
Nothing here knows a robot or a simulator: :mod:`dedsctl.backends.session` runs programs.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from dedsctl.errors import Position, UserError
from dedsctl.spec.yamlpos import load_yaml
from dedsctl.synthesis.controllers import Composite, Controller, normalize_action_name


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
        out.append(PredicateBinding(str(name), p.law, tuple(p.input or ()), p.program))
    return tuple(out)


@dataclass(frozen=True)
class Rule:
    when: dict[str, tuple[str, ...]]  # predicate -> accepted values (all must hold)
    action: str  # an action name, or "stop"

    def matches(self, state: Mapping[str, str]) -> bool:
        return all(state[p] in vals for p, vals in self.when.items())


@dataclass(frozen=True)
class PostureModel:
    """An empirical model a learned program's saccade depends on: Pr(θ_head | u = u₀) as weights over a
    grid of head postures (stage 1's posterior, Fig. 4b).  A program that carries one takes it along
    into later stages, where its saccade draws from it instead of a uniform guess."""

    postures: tuple[tuple[float, float], ...]  # cell centres (pan, tilt), rad
    weights: tuple[float, ...]  # one per cell, summing to 1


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
    stop_unchanged: bool = False  # learned: an action that left its state as it was ends it (Φ̇ = 0)
    # learned: the state codes (predicate values in ``state`` order) whose action is taken again although
    # it left the state unchanged (it is not stuck there), each with the most tries in a row it may take
    # there (dedsctl/learning/episodic.py, ``repeatable``)
    repeat: Mapping[str, int] = field(default_factory=dict)
    posture: PostureModel | None = None  # learned: the saccade's empirical model it was learned with
    # learned: per state code, its next valued actions in rank order, each with its tries in a row: taken,
    # one after the other, where the action before left the state as it was that often (Persistence)
    alternatives: Mapping[str, tuple[tuple[str, int], ...]] = field(default_factory=dict)

    def choose(self, state: Mapping[str, str]) -> str | None:
        for rule in self.rules:
            if rule.matches(state):
                return None if rule.action == "stop" else rule.action
        return None

    def code(self, state: Mapping[str, str]) -> str:
        """``state`` as this program's state code (its predicates' values in ``state`` order)."""
        return "".join(state[b.name] for b in self.state)

    @property
    def persistence(self) -> Persistence:
        return Persistence(dict(self.repeat), dict(self.alternatives))


@dataclass(frozen=True)
class Persistence:
    """How a learned program holds a state: its first action there may take ``repeat[code]`` tries in a
    row that leave the state as it was (1 where the code is not listed), and then each of
    ``alternatives[code]`` -- its next valued actions in rank order -- its own number of tries; after the
    last it stops (its convergence event, Φ̇ = 0).  Plain data: it pickles into evaluation workers.

    Why alternatives: a state code can stand for situations the predicates do not tell apart (stage 2's
    ``X0-``: reach descending, the hand still far from the ball or already beside it), and a program
    frozen from 25 episodes may rank first an action one lucky try paid there.  Where that action leaves
    the state unchanged, the episode has shown it is not the one that works *here*; the program then takes
    what training valued next, as a robot would try another controller, instead of stopping (and a later
    stage losing the whole call) or repeating it to the cap.  Every action listed has positive value."""

    repeat: Mapping[str, int] = field(default_factory=dict)
    alternatives: Mapping[str, tuple[tuple[str, int], ...]] = field(default_factory=dict)


class RankedChoice:
    """One activation of a learned program: which of its ranked actions it takes in the state it is in.

    ``first`` gives the program's own action at a state code (None: it has none, it stops).  Call
    :meth:`choose` with each state code and :meth:`stayed` after an action that left the state as it
    was; a changed state starts its ranking again from the top."""

    def __init__(self, first: Callable[[str], str | None], persistence: Persistence) -> None:
        self.first, self.persistence = first, persistence
        self.code: str | None = None
        self.rank = 0  # 0: the program's own action; k: alternatives[code][k - 1]
        self.in_a_row = 0  # tries of the current rank that left the state as it was

    def choose(self, code: str) -> str | None:
        """The action to take at ``code`` (None: every ranked action has stayed its tries: stop)."""
        if code != self.code:
            self.code, self.rank, self.in_a_row = code, 0, 0
        if self.rank == 0:
            return self.first(code)
        row = self.persistence.alternatives.get(code, ())
        return row[self.rank - 1][0] if self.rank <= len(row) else None

    def stayed(self) -> None:
        """The action just chosen left the state as it was."""
        if self.code is None:
            return
        self.in_a_row += 1
        row = self.persistence.alternatives.get(self.code, ())
        limit = self.persistence.repeat.get(self.code, 1) if self.rank == 0 else (
            row[self.rank - 1][1] if self.rank <= len(row) else 1)
        if self.in_a_row >= limit:
            self.rank, self.in_a_row = self.rank + 1, 0

    def restart(self) -> None:
        """Take the program's own action at the current state again (the greedy evaluation, which does
        not stop where the program would)."""
        self.rank = self.in_a_row = 0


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
