"""program.json: a finished stage's frozen greedy policy, to run as ONE action of a later stage.

The file holds the program's name, its goal predicate, the spec it was learned on (relative to the file),
its state predicates in spec order, its action set, the policy state -> action, its cap, the feature
rebinding it runs with inside later stages (e.g. SaccadeTrack: ``motion -> saturated``, from the stage's
reference program), and the outcome p̂ -- counts of the goal's final value -, 0, 1 over the training
episodes (X counted as -, as a program's outcome reads it).  :func:`read_program` turns it into the
session's :class:`Program`: a stop rule at goal = 1, then one rule per policy state (the whole state must
match); in a state the policy has no action for (never seen, or of value 0: ``greedy_policy``) the program
stops and reports its goal's value, as a reference program without a matching rule does, and it also
stops when an action leaves its state unchanged -- its value function did not ascend, the program's
convergence event (§V: absorbing states are convergence events with Φ̇ = 0), where the reference's
hand-written loops (SaccadeTrack's saccades in X−) would spend their cap of 20 actions -- except in the
states listed under ``repeat`` (optional; written since 2026-12-25): there its action left the state in
more than 1/cap of its training tries (not stuck: ``episodic.repeatable``, which the stage computes),
so it is taken again, as the greedy evaluation does, up to the number of tries in a row given with the
state (``{"10-": 5}``: ⌈(n + 2)/(k + 1)⌉ for n training tries of which k left; since 2026-12-25) -- a
list of states, as written before, allows the cap.  Under ``alternatives`` (optional; since 2026-12-25,
sixteenth revision) a state lists the next valued actions of its ranking with their tries in a row
(``{"X0-": [["reach(left_arm)->left_arm", 3]]}``): where the policy's action has stayed its tries, the
program takes these in turn before it stops (``backends.programs.RankedChoice``).  Written
atomically (dedsctl/fileio.py); read with strict checks,
every problem one positioned line (hostile files: wrong types, unknown actions or predicates, NaN, huge).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from dedsctl.backends.programs import PostureModel, PredicateBinding, Program, Rule, parse_action
from dedsctl.errors import Position, UserError
from dedsctl.fileio import atomic_write_text, read_text
from dedsctl.synthesis.controllers import normalize_action_name

FORMAT = "dedsctl-program"
VERSION = 1
MAX_BYTES = 1_000_000
NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_.-]{0,99}$")
VALUES = "X-01"
KEYS = {
    "format",
    "version",
    "name",
    "goal",
    "spec",
    "state",
    "actions",
    "policy",
    "cap",
    "features",
    "outcome",
}
#: keys a program.json may hold: ``posture``, the saccade's empirical model Pr(θ_head | u = u₀) the
#: program was learned with ({"postures": [[pan, tilt], ...], "weights": [...]}; stage 1 writes it)
#: ``repeat``, the policy states whose action is taken again when it left the state unchanged, each with
#: the most tries in a row ({"10-": 5}; a list of states: up to the cap); ``alternatives``, per policy
#: state the next actions of its ranking, each with its tries in a row ({"X0-": [["reach(…)->…", 3]]})
OPTIONAL = {"posture", "repeat", "alternatives"}
MAX_CELLS = 10_000


def program_data(
    stage: Any,
    result: Any,
    name: str | None = None,
    spec: str | None = None,
    features: dict[str, str] | None = None,
    cap: int | None = None,
    posture: PostureModel | None = None,
    repeat: Mapping[str, int] | None = None,
    alternatives: Mapping[str, Sequence[tuple[str, int]]] | None = None,
) -> dict[str, Any]:
    """The program.json content of a trained stage (a LearningStage and its TrainingResult); ``repeat``
    and ``alternatives`` (``episodic.persistence`` of its training episodes) are written when given."""
    state = []
    for b in stage.predicates:
        entry: dict[str, Any] = {"name": b.name}
        if b.program is not None:
            entry["program"] = b.program
        else:
            entry["law"] = b.law
            entry["input"] = list(b.inputs)
        state.append(entry)
    outcome = {v: int(result.goal_outcomes.get(v, 0)) for v in "-01"}
    extra: dict[str, Any] = {} if posture is None else {
        "posture": {"postures": [list(p) for p in posture.postures], "weights": list(posture.weights)}}
    policy = {s: a for s, a in sorted(result.greedy.items()) if a in stage.actions}
    limit = int(cap if cap is not None else stage.cap)
    if repeat is not None:  # within the cap written beside it, which read_program holds it to
        extra["repeat"] = {s: min(int(repeat[s]), limit) for s in sorted(repeat) if s in policy}
    if alternatives:
        rows = {s: [[a, min(int(n), limit)] for a, n in alternatives[s]
                    if a in stage.actions and a != policy[s]]
                for s in sorted(alternatives) if s in policy}
        extra["alternatives"] = {s: row for s, row in rows.items() if row}
    return {
        "format": FORMAT,
        "version": VERSION,
        "name": name or stage.name,
        "goal": stage.goal,
        "spec": spec if spec is not None else str(Path(stage.spec_path).resolve()),
        "state": state,
        "actions": list(stage.actions),
        "policy": policy,
        "cap": limit,
        "features": dict(stage.features if features is None else features),
        "outcome": outcome,
        **extra,
    }


def write_program(
    path: str | Path,
    stage: Any,
    result: Any,
    name: str | None = None,
    features: dict[str, str] | None = None,
    cap: int | None = None,
    posture: PostureModel | None = None,
    repeat: Mapping[str, int] | None = None,
    alternatives: Mapping[str, Sequence[tuple[str, int]]] | None = None,
) -> Path:
    """Write ``path`` (program.json) atomically; the spec is recorded relative to its directory."""
    path = Path(path)
    spec = Path(stage.spec_path).resolve()
    try:
        rel = str(Path(_relpath(spec, path.resolve().parent)))
    except ValueError:
        rel = str(spec)
    data = program_data(stage, result, name, rel, features, cap, posture, repeat, alternatives)
    atomic_write_text(path, json.dumps(data, indent=2, ensure_ascii=False) + "\n")
    return path


def _relpath(target: Path, start: Path) -> str:
    import os

    return os.path.relpath(target, start)


class _Checker:
    """Positions for semantic errors: the first occurrence of a key (or a value) in the file's text."""

    def __init__(self, text: str, file: str) -> None:
        self.text, self.file = text, file

    def fail(self, message: str, near: str | None = None, after: str | None = None) -> UserError:
        """``near``'s first occurrence, or its first one after key ``after``'s (a state under a key)."""
        pos = Position(self.file)
        if near is not None:
            start = max(0, self.text.find(json.dumps(after, ensure_ascii=False))) if after is not None else 0
            k = self.text.find(json.dumps(near, ensure_ascii=False), start)
            if k < 0:
                k = self.text.find(json.dumps(near), start)
            if k >= 0:
                head = self.text[:k]
                pos = Position(self.file, head.count("\n") + 1, k - (head.rfind("\n") + 1) + 1)
        return UserError(message, pos)


def _check_name(ck: _Checker, value: Any, what: str, near: str) -> str:
    if not isinstance(value, str) or not NAME.match(value):
        raise ck.fail(f"{what} must be a name (letters, digits, _ . -), not {value!r}"[:200], near)
    return value


def _check_str_list(ck: _Checker, value: Any, what: str, near: str) -> list[str]:
    if not isinstance(value, list) or not value or not all(isinstance(v, str) and v for v in value):
        raise ck.fail(f"{what} must be a non-empty list of strings", near)
    if len(set(value)) != len(value):
        raise ck.fail(f"{what} lists an entry twice", near)
    return value


def read_program(path: str | Path) -> Program:
    """The session's Program from a program.json, or one positioned UserError."""
    file = str(path)
    text = read_text(path, "program.json", limit=MAX_BYTES)
    ck = _Checker(text, file)
    data = _parse_json(text, file)
    if not isinstance(data, dict):
        raise ck.fail("a program.json is a JSON object")
    missing = sorted(KEYS - set(data))
    unknown = sorted(set(data) - KEYS - OPTIONAL)
    if unknown:
        raise ck.fail(f"unknown key '{unknown[0]}' (keys: {', '.join(sorted(KEYS | OPTIONAL))})", unknown[0])
    if missing:
        raise ck.fail(f"missing key '{missing[0]}'")
    if data["format"] != FORMAT:
        raise ck.fail(f"format must be '{FORMAT}', not {data['format']!r}"[:200], "format")
    if isinstance(data["version"], bool) or data["version"] != VERSION:
        raise ck.fail(
            f"version {data['version']!r} is not supported (this dedsctl reads {VERSION})"[:200], "version"
        )
    name = _check_name(ck, data["name"], "name", "name")
    if not isinstance(data["state"], list) or not data["state"]:
        raise ck.fail("state must be a non-empty list of predicates", "state")
    state = []
    for entry in data["state"]:
        if not isinstance(entry, dict) or "name" not in entry:
            raise ck.fail("each state entry is an object with a 'name'", "state")
        extra = set(entry) - {"name", "law", "input", "program"}
        if extra:
            raise ck.fail(f"unknown key '{sorted(extra)[0]}' in a state entry", sorted(extra)[0])
        pname = _check_name(ck, entry["name"], "a predicate name", "state")
        if "program" in entry:
            if "law" in entry or "input" in entry:
                raise ck.fail(f"predicate '{pname}' names both a program and a law", pname)
            state.append(
                PredicateBinding(pname, None, (), _check_name(ck, entry["program"], "program", pname))
            )
        else:
            law = _check_name(ck, entry.get("law"), f"predicate '{pname}': law", pname)
            inputs = _check_str_list(ck, entry.get("input"), f"predicate '{pname}': input", pname)
            state.append(PredicateBinding(pname, law, tuple(inputs)))
    names = [b.name for b in state]
    if len(set(names)) != len(names):
        raise ck.fail("state names a predicate twice", "state")
    goal = data["goal"]
    if not isinstance(goal, str) or goal not in names:
        raise ck.fail(f"goal {goal!r} is not one of its state predicates ({', '.join(names)})"[:200], "goal")
    actions = tuple(
        normalize_action_name(a) for a in _check_str_list(ck, data["actions"], "actions", "actions")
    )
    programs = {b.program: None for b in state if b.program is not None}
    for a in actions:
        try:
            parse_action(a, programs)  # a program of its state, or law(inputs)->outputs ◁ …
        except UserError as err:
            raise ck.fail(f"actions: {err.message}", a) from None
    policy = data["policy"]
    if not isinstance(policy, dict):
        raise ck.fail("policy must be an object: state string -> action", "policy")
    rules = [Rule({goal: ("1",)}, "stop")]
    for s, a in policy.items():
        if len(s) != len(names) or any(ch not in VALUES for ch in s):
            raise ck.fail(
                f"policy state {s!r} is not {len(names)} values of X - 0 1 (predicates {', '.join(names)})"[
                    :200
                ],
                s,
            )
        if not isinstance(a, str) or normalize_action_name(a) not in actions:
            raise ck.fail(f"policy at {s}: unknown action {a!r} (not in actions)"[:200], s)
        rules.append(Rule({p: (v,) for p, v in zip(names, s, strict=True)}, normalize_action_name(a)))
    cap = data["cap"]
    if isinstance(cap, bool) or not isinstance(cap, int) or not 1 <= cap <= 10_000:
        raise ck.fail(f"cap must be an integer in 1..10000, not {cap!r}"[:200], "cap")
    features = data["features"]
    if not isinstance(features, dict) or not all(
        isinstance(k, str) and NAME.match(k) and isinstance(v, str) and NAME.match(v)
        for k, v in features.items()
    ):
        raise ck.fail("features must map feature names to feature names", "features")
    outcome = data["outcome"]
    if (
        not isinstance(outcome, dict)
        or set(outcome) != set("-01")
        or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in outcome.values())
    ):
        raise ck.fail(
            'outcome must count the goal\'s final values: {"-": n, "0": n, "1": n}, n ≥ 0', "outcome"
        )
    spec = data["spec"]
    if not isinstance(spec, str) or not spec or "\0" in spec:
        raise ck.fail("spec must be the path of the spec it was learned on", "spec")
    spec_path = (Path(file).resolve().parent / spec).resolve()
    posture = _check_posture(ck, data["posture"]) if "posture" in data else None
    repeat = data.get("repeat", {})
    if isinstance(repeat, list) and all(isinstance(r, str) for r in repeat):
        repeat = dict.fromkeys(repeat, cap)  # the first format: up to the cap
    what = 'repeat must map policy states to the tries in a row, 1 ≤ n ≤ cap: {"10-": 5}'
    if not isinstance(repeat, dict):
        raise ck.fail(what, "repeat")
    for r, n in repeat.items():
        if r not in policy:
            raise ck.fail(f"repeat: {r!r} is not a state of the policy"[:200], "repeat")
        if not isinstance(n, int) or isinstance(n, bool) or not 1 <= n <= cap:
            raise ck.fail(what, "repeat")
    alternatives = _check_alternatives(ck, data.get("alternatives", {}), policy, actions, cap)
    return Program(
        name=name,
        goal=goal,
        actions=actions,
        rules=tuple(rules),
        state=tuple(state),
        cap=cap,
        features=dict(features),
        spec=str(spec_path),
        stop_unchanged=True,
        posture=posture,
        repeat=dict(repeat),
        alternatives=alternatives,
    )


def _check_alternatives(ck: _Checker, value: Any, policy: Mapping[str, Any], actions: tuple[str, ...],
                        cap: int) -> dict[str, tuple[tuple[str, int], ...]]:
    """``alternatives``: per policy state, distinct actions of ``actions`` other than the policy's own,
    each with its tries in a row, 1 ≤ n ≤ cap."""
    what = 'alternatives must map policy states to [[action, tries in a row], ...], 1 ≤ n ≤ cap'
    if not isinstance(value, dict):
        raise ck.fail(what, "alternatives")
    out: dict[str, tuple[tuple[str, int], ...]] = {}
    for s, row in value.items():
        if s not in policy:
            raise ck.fail(f"alternatives: {s!r} is not a state of the policy"[:200], "alternatives")
        if not isinstance(row, list):
            raise ck.fail(what, s, "alternatives")
        seen = {normalize_action_name(policy[s])}
        entries = []
        for entry in row:
            ok = isinstance(entry, list) and len(entry) == 2 and isinstance(entry[0], str)
            n = entry[1] if ok else None
            if not ok or not isinstance(n, int) or isinstance(n, bool) or not 1 <= n <= cap:
                raise ck.fail(what, s, "alternatives")
            a = normalize_action_name(entry[0])
            if a not in actions:
                unknown = f"alternatives at {s}: unknown action {entry[0]!r} (not in actions)"
                raise ck.fail(unknown[:200], s, "alternatives")
            if a in seen:
                twice = f"alternatives at {s}: {entry[0]!r} is listed twice or is the policy's own"
                raise ck.fail(twice[:200], s, "alternatives")
            seen.add(a)
            entries.append((a, int(n)))
        out[s] = tuple(entries)
    return out


def _check_posture(ck: _Checker, value: Any) -> PostureModel:
    """``posture``: as many (pan, tilt) cells as finite non-negative weights, summing to 1."""
    what = 'posture must be {"postures": [[pan, tilt], ...], "weights": [w, ...]}: one weight per cell'
    if not isinstance(value, dict) or set(value) != {"postures", "weights"}:
        raise ck.fail(what, "posture")
    cells, weights = value["postures"], value["weights"]

    def number(v: Any) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

    if (
        not isinstance(cells, list)
        or not isinstance(weights, list)
        or not 1 <= len(cells) <= MAX_CELLS
        or len(cells) != len(weights)
        or not all(isinstance(c, list) and len(c) == 2 and all(number(x) for x in c) for c in cells)
        or not all(number(w) and w >= 0 for w in weights)
    ):
        raise ck.fail(what, "posture")
    if abs(sum(weights) - 1.0) > 1e-6:
        raise ck.fail(f"posture: the weights sum to {sum(weights):.6g}, not 1", "weights")
    return PostureModel(tuple((float(c[0]), float(c[1])) for c in cells), tuple(float(w) for w in weights))


def _parse_json(text: str, file: str) -> Any:
    def no_constant(name: str) -> Any:
        raise ValueError(f"{name} is not a JSON number")

    def no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in pairs:
            if k in out:
                raise ValueError(f"key {k!r} appears twice in one object"[:120])
            out[k] = v
        return out

    try:
        return json.loads(text, parse_constant=no_constant, object_pairs_hook=no_duplicates)
    except json.JSONDecodeError as err:
        raise UserError(f"malformed JSON: {err.msg}", Position(file, err.lineno, err.colno)) from None
    except RecursionError:
        raise UserError("JSON nested too deeply", Position(file)) from None
    except ValueError as err:  # NaN / Infinity, or an absurd number
        raise UserError(f"malformed JSON: {err}"[:200], Position(file)) from None


def read_outcome(path: str | Path) -> dict[str, int]:
    """The outcome p̂ counts of a program.json (after :func:`read_program` accepted it)."""
    read_program(path)
    data = _parse_json(read_text(path, "program.json", limit=MAX_BYTES), str(path))
    return {k: int(v) for k, v in data["outcome"].items()}


def resolve_program_arg(text: str) -> Program:
    """``--program NAME=RUN``: RUN a run directory (its program.json) or a program.json; the file's
    program must be called NAME."""
    name, sep, where = text.partition("=")
    if not sep or not name or not where:
        raise UserError(f"--program wants NAME=RUN (a run directory or a program.json), not {text!r}"[:200])
    if not NAME.match(name):
        raise UserError(f"--program: {name!r} is not a program name"[:200])
    path = Path(where)
    if path.is_dir():
        path = path / "program.json"
        if not path.is_file():
            raise UserError("run directory has no program.json (is the stage finished?)", Position(where))
    prog = read_program(path)
    if prog.name != name:
        raise UserError(f"the program in it is '{prog.name}', not '{name}'", Position(str(path)))
    return prog
