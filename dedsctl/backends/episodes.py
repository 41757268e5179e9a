"""Episodes of one stage of an episodic robot under a policy: what ``dedsctl simulate --episodes N`` prints.

A stage is named by its spec file; the program of ``robots/<name>/programs.yaml`` written for that
spec gives the stage's predicates (checked against the spec when it is loaded), its action set
A_i and its goal.  The policy is ``program:NAME`` (a hand-written policy, which must be over the
same predicates) or ``random`` (uniform over A_i).  Per episode the experimenter presents anew;
the episode ends when the goal predicate reads 1 or after ``cap`` actions (20 by default).

Records: one per step (``episode``, ``step``, ``state``, ``action``, ``next_state``, ``converged``,
``sim_steps``, ``wall_time``, ``safety_violation``, ``chosen_by`` and the measured hand, ball,
fingertip forces and head posture); one per episode (``episode``, ``achievable``, ``success``,
``actions``, ``safety_violations``, ``presentation``); a final summary.  With the spec's supervisor
(simulate synthesizes it), random draws only among the actions it enables at the observed state, and a
step whose next state is outside the supervisor is a safety violation (the Dexter stage specs have no
safety constraints, so only states the supervisor excludes otherwise could count).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Generator, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dedsctl.backends.programs import Program, load_programs
from dedsctl.backends.robots import robot_module
from dedsctl.errors import Position, UserError


@dataclass(frozen=True)
class Stage:
    number: int
    program: Program  # the stage's own program: predicates, action set, goal


def find_stage(programs: dict[str, Program], programs_path: Path, spec_path: Path) -> Stage:
    """The stage whose program was written for ``spec_path`` (by path, else by file name)."""
    spec_path = Path(spec_path).resolve()
    for number, prog in enumerate(programs.values(), start=1):
        if prog.spec and (programs_path.parent / prog.spec).resolve() == spec_path:
            return Stage(number, prog)
    for number, prog in enumerate(programs.values(), start=1):
        if prog.spec and Path(prog.spec).name == spec_path.name:
            return Stage(number, prog)
    known = ", ".join(Path(p.spec).name for p in programs.values() if p.spec)
    raise UserError(
        f"no stage is written for {spec_path.name} (stages: {known})", Position(str(spec_path))
    )


def check_spec(stage: Stage, spec: Any, where: str) -> None:
    """The loaded spec's predicates are the stage program's, in the same order, on the same laws."""
    got = [
        (n, p.law, tuple(p.input or ()), p.program)
        for n, p in spec.predicates.items()
    ]
    want = [(b.name, b.law, b.inputs, b.program) for b in stage.program.state]
    if got != want:
        raise UserError(f"the spec's predicates {got} are not the stage program's {want}", Position(where))


class Chooser:
    """``program:NAME`` or ``random`` (uniform over the stage's action set), seeded."""

    def __init__(
        self, policy: str, programs: dict[str, Program], stage: Stage, seed: int, supervisor: Any = None
    ) -> None:
        self.rng = np.random.default_rng(seed)
        self.stage = stage
        self.supervisor = supervisor
        self.program: Program | None = None
        if policy.startswith("program:"):
            name = policy[len("program:") :]
            if name not in programs:
                raise UserError(f"unknown program '{name}' (programs: {', '.join(programs)})")
            self.program = programs[name]
            if [b.name for b in self.program.state] != [b.name for b in stage.program.state]:
                raise UserError(f"program {name} is not over the predicates of stage {stage.number}")
        elif policy != "random":
            raise UserError(f"--policy for an episodic robot is program:NAME or random, not '{policy}'")

    def __call__(self, state: dict[str, str]) -> tuple[str | None, str]:
        if self.program is not None:
            return self.program.choose(state), "policy"
        actions = list(self.stage.program.actions)
        if self.supervisor is not None:  # uniform over the actions the supervisor enables here
            code = "".join(state[b.name] for b in self.stage.program.state)
            basis = self.supervisor.basis
            actions = [a for a in actions if self.supervisor.is_enabled(code, basis.find(a))]
            if not actions:
                return None, "random"
        return actions[int(self.rng.integers(len(actions)))], "random"


@dataclass
class EpisodeOutcome:
    """How one episode ended: the last state, the actions taken, violations, reaches to the distractor."""

    state: dict[str, str]
    actions: int
    safety_violations: int
    distractor_reaches: int


def play_episode(
    session: Any,  # an EpisodicSession (dedsctl.backends.session), reset for this episode
    stage: Stage,
    chooser: Callable[[dict[str, str]], tuple[str | None, str]],
    episode: int,
    cap: int,
    is_unsafe: Callable[[str], bool] | None = None,
) -> Generator[dict[str, Any], None, EpisodeOutcome]:
    """Run one episode (the session already reset) under ``chooser``; yield each step's record.

    The episode ends when the goal predicate reads 1, after ``cap`` actions, or when the chooser
    has no action.  A step whose action contains reach records ``reach_entity``: the entity the
    session says its target was triangulated from (``window``: a reach to the distractor).
    """
    preds, goal = stage.program.state, stage.program.goal
    state = session.observe(preds)
    actions = violations = distractor = 0
    while actions < cap and state[goal] != "1":
        action, chosen_by = chooser(state)
        if action is None:
            break
        started = time.perf_counter()
        before = session.sim_steps
        result = session.execute(action)
        reach_entity = next(
            (c.get("entity") for c in result.get("controllers", ()) if c.get("law") == "reach"), None
        )
        distractor += reach_entity == "window"
        nxt = session.observe(preds)
        code = "".join(nxt[b.name] for b in preds)
        unsafe = bool(is_unsafe(code)) if is_unsafe is not None else False
        violations += unsafe
        snap = session.world.snapshot()
        yield {
            "episode": episode,
            "step": actions,
            "state": "".join(state[b.name] for b in preds),
            "action": action,
            "next_state": code,
            "converged": bool(result.get("converged", result.get("outcome") == "1")),
            "sim_steps": session.sim_steps - before,
            "wall_time": round(time.perf_counter() - started, 4),
            "safety_violation": unsafe,
            "chosen_by": chosen_by,
            "reach_entity": reach_entity,
            **session.body.diagnostics(None, snap),
        }
        actions += 1
        state = nxt
    return EpisodeOutcome(state, actions, violations, distractor)


def run_episodes(
    robot_yaml: Path,
    programs_path: Path,
    spec_path: Path,
    policy: str,
    episodes: int,
    seed: int,
    cap: int | None = None,
    spec: Any = None,
    supervisor: Any = None,
) -> Iterator[dict[str, Any]]:
    """Yield the step and episode records, then the summary."""
    module = robot_module(Path(robot_yaml))
    if not hasattr(module, "open_session"):
        raise UserError(f"robot {Path(robot_yaml).parent.name} is not episodic (no open_session)")
    programs = load_programs(programs_path)
    stage = find_stage(programs, programs_path, spec_path)
    if spec is not None:
        check_spec(stage, spec, str(spec_path))
    chooser = Chooser(policy, programs, stage, seed, supervisor)
    is_unsafe: Callable[[str], bool] | None = None
    if supervisor is not None:
        is_unsafe = lambda code: not supervisor.is_admissible(code)  # noqa: E731
    cap = cap or stage.program.cap
    goal = stage.program.goal
    session = module.open_session(Path(robot_yaml), stage.number, programs)
    totals = {
        "episodes": 0,
        "achievable": 0,
        "successes": 0,
        "achievable_successes": 0,
        "actions": 0,
        "safety_violations": 0,
        "sim_steps": 0,
    }
    t0 = time.perf_counter()
    try:
        for ep in range(episodes):
            presentation = session.reset(seed * 1000 + ep)
            outcome = yield from play_episode(session, stage, chooser, ep, cap, is_unsafe)
            state, actions, violations = outcome.state, outcome.actions, outcome.safety_violations
            success = state[goal] == "1"
            totals["episodes"] += 1
            totals["achievable"] += presentation.achievable
            totals["successes"] += success
            totals["achievable_successes"] += success and presentation.achievable
            totals["actions"] += actions
            totals["safety_violations"] += violations
            yield {
                "episode": ep,
                "achievable": presentation.achievable,
                "success": success,
                "actions": actions,
                "safety_violations": violations,
                "presentation": presentation.mode,
            }
        totals["sim_steps"] = session.sim_steps
    finally:
        session.close()
    wall = time.perf_counter() - t0
    ach = totals["achievable"]
    yield {
        "summary": True,
        "stage": stage.number,
        "policy": policy,
        **totals,
        "success_rate_achievable": round(totals["achievable_successes"] / ach, 4) if ach else None,
        "wall_time": round(wall, 2),
    }


def simulate_episodes(
    robot: str,
    spec: str | None,
    policy: str,
    episodes: int,
    seed: int,
    as_json: bool,
    echo: Callable[[str], None],
) -> None:
    """``dedsctl simulate --robot dexter --spec … --episodes N``: run and print (JSON lines or text)."""
    import json

    from dedsctl.backends.robots import load_robot
    from dedsctl.spec import load_spec

    desc = load_robot(robot)
    programs = desc.programs_path
    if programs is None:
        raise UserError(f"robot '{desc.name}' names no programs: --episodes is for episodic robots (dexter)")
    if spec is None:
        raise UserError("--episodes needs --spec (a stage of the robot, e.g. specs/dexter-stage1.yaml)")
    from dedsctl.synthesis import synthesize

    loaded = load_spec(spec)  # one loader for specs; four-valued predicates come with issue 13
    supervisor = synthesize(loaded)
    for rec in run_episodes(
        desc.path, programs, Path(spec), policy, episodes, seed, spec=loaded, supervisor=supervisor
    ):
        if as_json:
            echo(json.dumps(rec))
        elif rec.get("summary"):
            echo(
                f"stage {rec['stage']} {policy}: {rec['achievable_successes']}/{rec['achievable']} "
                f"achievable episodes succeeded ({rec['successes']}/{rec['episodes']} in all), "
                f"{rec['actions']} actions, {rec['safety_violations']} safety violations"
            )
        elif "achievable" in rec:
            echo(
                f"episode {rec['episode']:3d} {rec['presentation']:8s} achievable {rec['achievable']!s:5s} "
                f"success {rec['success']!s:5s} {rec['actions']} actions"
            )
