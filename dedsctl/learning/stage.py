"""One stage run: learn a Dexter stage by the MMI, freeze its program, evaluate it, write its run directory.

``dedsctl learn --robot dexter --spec specs/dexter-stageN.yaml --task mmi`` and every stage of
``dedsctl curriculum`` come here.  The run directory (a ``run`` of :mod:`dedsctl.outdir`: marker,
lock, ``--force`` replaces only a marked run, atomic writes) holds:

* ``config.json``   the full configuration (stage, spec, seeds, settings, programs used and their
  sha256, versions) -- what repeating the run needs;
* ``episodes.jsonl`` one line per training episode (rewritten atomically after each);
* ``program.json``  the frozen greedy policy as a program (:mod:`dedsctl.learning.programfile`);
* ``metrics.json``  ``stage``, ``program``, ``episodes``, ``rewarded_episodes``, ``mmi_rewards``,
  ``safety_violations``, ``greedy_eval``, ``reference_eval``, ``random_eval``, ``program_eval`` (see
  :mod:`dedsctl.learning.episode_eval`), ``policy``, ``policy_chain``, ``program_outcomes`` and, in
  stage 1, ``posture`` (Pr(θ_head | u = u₀), :mod:`dedsctl.learning.posture`);
* the figures of :mod:`dedsctl.learning.episode_figures`.

Stage 1's posture distribution is learned *during* training: after every episode in which track
converged (the goal p_track read 1) the head posture is counted and the saccade draws from the
updated distribution from the next episode on (the paper's Fig. 4b "after 25 training episodes"),
and program.json carries it; a later stage using that program draws its saccades from it
(``posture: carried``; metrics ``saccade_model``).
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dedsctl.errors import UserError
from dedsctl.fileio import atomic_write_bytes
from dedsctl.learning import rundir
from dedsctl.learning.episode_eval import EvalSettings, start_evaluation
from dedsctl.learning.posture import PostureDistribution, carried_posture, posture_model
from dedsctl.learning.stage_summary import mmi_rewards, policy_chain

EPISODES = "episodes.jsonl"
PROGRAM = "program.json"
EPISODIC_TASKS = ("mmi",)


@dataclass(frozen=True)
class StageConfig:
    """Everything one stage run needs (plain data: it pickles to a worker)."""

    robot: str
    spec: str
    out: str
    task: str = "mmi"
    episodes: int = 25
    seed: int = 0
    programs: tuple[tuple[str, str], ...] = ()  # (NAME, RUN dir or program.json): learned programs used
    eval_episodes: int = 50
    force: bool = False
    figures: bool = True  # the camera snapshot and the GIF need rendering (seconds)
    eval_jobs: int = 1  # worker processes playing the evaluation episodes (same results as 1)
    learning: dict[str, Any] = field(default_factory=dict)  # EpisodicSettings fields beyond episodes


def is_episodic(robot: str) -> bool:
    """A robot with ``programs.yaml`` beside its ``robot.yaml`` learns in episodes (Dexter)."""
    from dedsctl.backends.robots import find_robot

    return (find_robot(robot).parent / "programs.yaml").is_file()


def check_task(robot: str, task: str) -> None:
    """Refuse, in one line, a task this robot cannot supply."""
    episodic = is_episodic(robot)
    if episodic and task not in EPISODIC_TASKS:
        raise UserError(
            f"robot '{robot}' learns in episodes: its task is {' or '.join(EPISODIC_TASKS)}, not '{task}'"
        )
    if not episodic and task in EPISODIC_TASKS:
        raise UserError(f"task '{task}' needs an episodic robot with programs (dexter); '{robot}' has none")


# ----------------------------------------------------------------------------- seams (tests replace these)
def open_session(robot_yaml: Path, stage_number: int, programs: Mapping[str, Any]) -> Any:
    """The robot's episodic session of one stage, through its module (as ``run_episodes`` opens it)."""
    from dedsctl.backends.robots import robot_module

    return robot_module(robot_yaml).open_session(robot_yaml, stage_number, programs)


def train(session: Any, stage: Any, settings: Any, seed: int, on_episode: Callable[[Any], None]) -> Any:
    from dedsctl.learning.episodic import train as mmi_train

    return mmi_train(session, stage, settings, seed, on_episode=on_episode)


# ----------------------------------------------------------------------------- the pieces
@dataclass
class Prepared:
    robot_yaml: Path
    programs_path: Path
    programs: dict[str, Any]  # the session's: programs.yaml's, learned ones replacing theirs by name
    stage: Any  # the episodes code's Stage (its reference program): what evaluation plays
    learning: Any  # mmi's LearningStage (predicates, actions, goal, supervisor, feedback): what train() reads
    learned: dict[str, str]  # NAME -> program.json used

    @property
    def supervisor(self) -> Any:
        return self.learning.supervisor


def learned_program_path(text: str) -> Path:
    p = Path(text)
    return p / PROGRAM if p.is_dir() else p


def prepare(cfg: StageConfig) -> Prepared:
    """Load robot, programs, stage, spec and supervisor; every problem a UserError before any physics."""
    from dedsctl.backends.episodes import find_stage
    from dedsctl.backends.programs import load_programs
    from dedsctl.backends.robots import find_robot
    from dedsctl.learning.episodic import load_stage

    check_task(cfg.robot, cfg.task)
    robot_yaml = find_robot(cfg.robot)
    programs_path = robot_yaml.parent / "programs.yaml"
    reference = load_programs(programs_path)
    stage = find_stage(reference, programs_path, Path(cfg.spec))
    programs = dict(reference)
    learned: dict[str, str] = {}
    for name, text in cfg.programs:
        prog = resolve_program(f"{name}={text}")
        if prog.name == stage.program.name:
            raise UserError(f"--program {name}: that is this stage's own program, not one it uses")
        if prog.name not in reference:
            raise UserError(f"--program {name}: no program of that name in {programs_path.name}")
        if not prog.features and reference[prog.name].features:  # feature rebinding comes with the name
            prog = dataclasses.replace(prog, features=dict(reference[prog.name].features))
        programs[prog.name] = prog
        learned[prog.name] = str(learned_program_path(text))
    learning = load_stage(cfg.spec, programs, programs_path)  # the spec checked, its supervisor made
    return Prepared(robot_yaml, programs_path, programs, stage, learning, learned)


def resolve_program(arg: str) -> Any:
    from dedsctl.learning.programfile import resolve_program_arg

    return resolve_program_arg(arg)


def robot_record(robot_yaml: Path) -> dict[str, Any]:
    """The robot description the run used (paths and hashes) and its own settings as read -- the
    experimenter's presentation direction among them -- so a run's config says what world it learned in."""
    from dedsctl.backends.robots import load_robot

    desc = load_robot(str(robot_yaml))
    return {"robot_description": desc.fingerprint(), "robot_settings": desc.file.settings}


def _record(e: Any) -> dict[str, Any]:
    return dataclasses.asdict(e) if dataclasses.is_dataclass(e) else dict(e)


# ----------------------------------------------------------------------------- the run
def run_stage(cfg: StageConfig, progress: Callable[[str], None] = lambda s: None) -> dict[str, Any]:
    """Make the stage run ``cfg.out``; returns its metrics."""
    from dedsctl.learning.episodic import EpisodicSettings

    prep = prepare(cfg)
    settings = EpisodicSettings(**{**cfg.learning, "episodes": cfg.episodes})
    out = Path(cfg.out)
    rundir.claim_new(out, "run", cfg.force)
    t0 = time.perf_counter()
    try:
        config = {
            "kind": "stage", "robot": cfg.robot, "task": cfg.task, "spec": str(cfg.spec),
            "spec_sha256": _sha(cfg.spec), "stage": prep.stage.number, "program": prep.stage.program.name,
            "seed": cfg.seed, "learning": dataclasses.asdict(settings), "eval_episodes": cfg.eval_episodes,
            "programs": {n: {"path": p, "sha256": _sha(p)} for n, p in prep.learned.items()},
            "programs_yaml": str(prep.programs_path), "figures": cfg.figures,
            "options": dataclasses.asdict(cfg), "versions": rundir.versions(),
            **robot_record(prep.robot_yaml),
        }
        rundir.atomic_write_json(out / rundir.CONFIG, config)
        session = open_session(prep.robot_yaml, prep.stage.number, prep.programs)
        try:
            metrics = _learn_and_evaluate(cfg, prep, settings, session, out, progress)
        finally:
            session.close()
        metrics["wall_seconds"] = round(time.perf_counter() - t0, 1)
        rundir.atomic_write_json(out / rundir.METRICS, metrics)
    finally:
        rundir.release(out)
    return metrics


def _learn_and_evaluate(cfg: StageConfig, prep: Prepared, settings: Any, session: Any, out: Path,
                        progress: Callable[[str], None]) -> dict[str, Any]:
    from dedsctl.learning import episode_figures as figs

    stage = prep.stage
    names = [b.name for b in stage.program.state]
    posture = None
    direction = None
    carried = None  # (program, weights): the saccade model a used learned program brought along
    if stage.number == 1:
        posture = PostureDistribution(session.body.saccade_postures)
        session.body.saccade_weights = posture.weights
        raw = session.settings.raw or {}
        direction = ((raw.get("experimenter") or {}).get("stage1") or {}).get("direction")
    elif settings.posture == "carried":
        carried = carried_posture(prep.programs, session.body.saccade_postures)
        if carried is not None:
            session.body.saccade_weights = carried[1]
    fixed_weights = None if carried is None else tuple(float(w) for w in carried[1])
    before_bits = posture.entropy_bits() if posture is not None else 0.0
    lines: list[bytes] = []

    def on_episode(rec: Any) -> None:
        if posture is not None and rec.success:  # track converged: where the head looks now
            snap = session.world.snapshot()
            posture.observe(snap.q[session.body.cols["head"]])
            session.body.saccade_weights = posture.weights
        lines.append(json.dumps(_record(rec), allow_nan=False).encode() + b"\n")
        atomic_write_bytes(out / EPISODES, b"".join(lines))
        progress(f"episode {rec.episode + 1}/{settings.episodes}: {rec.actions} actions, "
                 f"reward {rec.reward:g}")

    from dedsctl.learning.episode_pool import SessionRecipe

    eval_settings = EvalSettings(episodes=cfg.eval_episodes, cap=settings.cap, jobs=cfg.eval_jobs)

    def is_unsafe(code: str) -> bool:
        return not prep.supervisor.is_admissible(code)

    early, planned = _start_fixed_evaluation(cfg, prep, settings, eval_settings, is_unsafe,
                                             posture is None, fixed_weights)
    if early is not None:
        progress("reference and random evaluation episodes started beside training")
    t_train, cpu0 = time.perf_counter(), os.times()
    try:
        result = train(session, prep.learning, settings, cfg.seed, on_episode)
    except BaseException:
        if early is not None:
            early.cancel()
        raise
    train_seconds = time.perf_counter() - t_train
    cpu1 = os.times()
    episodes = list(result.episodes)
    steps = [s for e in episodes for s in e.steps]
    held = result.persistence  # program.json, the greedy evaluation and program_eval alike
    write_program(out / PROGRAM, prep.learning, result, None if posture is None else posture_model(posture),
                  held)
    progress(f"evaluating over {cfg.eval_episodes} achievable episodes (greedy, reference, random)")
    t_eval = time.perf_counter()
    weights = tuple(float(w) for w in posture.weights) if posture is not None else fixed_weights
    opener = SessionRecipe(prep.robot_yaml, stage.number, prep.programs, weights)
    exclude = [e.seed for e in episodes]
    if early is not None and set(exclude) != set(planned):  # training played other seeds: start again
        early.cancel()
        early = None
    gif = (start_gif(out, opener, session, stage, result.greedy, prep.supervisor, cfg.seed, exclude, held)
           if cfg.figures else None)
    pending = early or start_evaluation(session, stage, prep.supervisor, cfg.seed, eval_settings, exclude,
                                        is_unsafe, opener)
    evals = pending.finish(result.greedy, held)
    eval_seconds = time.perf_counter() - t_eval
    cpu2 = os.times()
    start = "X" * len(names)
    goal_index = names.index(stage.program.goal)
    metrics: dict[str, Any] = {
        "stage": stage.number,
        "program": stage.program.name,
        "episodes": len(episodes),
        "achievable_episodes": sum(bool(e.achievable) for e in episodes),
        "rewarded_episodes": sum(bool(e.rewarded) for e in episodes),
        "successful_episodes": sum(bool(e.success) for e in episodes),
        "mmi_rewards": mmi_rewards(episodes),
        "safety_violations": sum(int(e.safety_violations) for e in episodes),
        "distractor_reaches": sum(s.get("entity") == "window" and "reach(" in s["action"] for s in steps),
        **evals,
        "policy": dict(sorted(result.greedy.items())),
        "policy_chain": policy_chain(result.greedy, [s for e in episodes if e.achievable for s in e.steps],
                                 start, goal_index),  # the path where the goal can be reached
        "program_outcomes": result.program_outcomes,
        "goal_outcomes": result.goal_outcomes,
        "predicates": names,
        "programs_used": prep.learned,
        "train_seconds": round(train_seconds, 1),
        "eval_seconds": round(eval_seconds, 1),
        # CPU seconds (user + system): training in this process; the evaluation's in every process it
        # used (its workers and forks are waited for, so they are counted): a load-independent figure
        "cpu_seconds": {"train": round(_cpu(cpu0, cpu1), 1),
                        "eval": round(_cpu(cpu1, cpu2) + _cpu(cpu0, cpu2, children=True), 1)},
    }
    if posture is not None:
        metrics["posture"] = {**posture.summary(direction, before_bits), "learned_during_training": True}
    else:  # which model this stage's saccades drew from (docs/dexter.md, "posture")
        metrics["saccade_model"] = "uniform" if carried is None else f"carried by {carried[0]}"
    progress("figures")
    metrics["warnings"] = figs.write_all(out, metrics, episodes, steps, session, stage, result.greedy,
                                         cfg.seed, render=cfg.figures and gif is None, held=held)
    if gif is not None:
        metrics["warnings"] += gif.wait()
    return metrics


def _start_fixed_evaluation(cfg: StageConfig, prep: Prepared, settings: Any,
                            eval_settings: EvalSettings, is_unsafe: Callable[[str], bool],
                            independent: bool, weights: tuple[float, ...] | None) -> tuple[Any, list[int]]:
    """Where the evaluation's session does not depend on training (``independent``: no posture is
    learned; the programs used are fixed) and workers are asked for, start the reference and random
    episodes now, on the training seeds training will draw: they then run beside training.

    The evaluation's seeds are drawn on a session of their own (``probe``), never on training's:
    previewing a presentation needs one reset first, and a reset steps the world (the experimenter
    settles the ball), whose traces a later reset does not remove (episode_pool.py).  Drawn on the
    training session, that one reset changed the training episodes with ``--jobs`` (seed 497: its
    stage 3 diverged at episode 15 between ``--trials 1 --jobs 2`` and a pool worker's trial)."""
    from dedsctl.learning.episode_pool import SessionRecipe
    from dedsctl.learning.episodic import episode_seed

    if not independent or cfg.eval_jobs <= 1:
        return None, []
    planned = [episode_seed(cfg.seed, ep) for ep in range(settings.episodes)]
    opener = SessionRecipe(prep.robot_yaml, prep.stage.number, prep.programs, weights)
    probe = opener()
    try:
        early = start_evaluation(probe, prep.stage, prep.supervisor, cfg.seed, eval_settings, planned,
                                 is_unsafe, opener)
        started = early.start_fixed()  # the pool's workers open their own sessions: probe is done
        if not started:
            early.cancel()
    finally:
        probe.close()
    return (early, planned) if started else (None, [])


def start_gif(out: Path, opener: Any, session: Any, stage: Any, greedy: Mapping[str, str], supervisor: Any,
              seed: int, exclude: list[int], held: Any = None) -> Any:
    """Render the GIF of the first evaluation episode in a forked process (None: not possible here, or
    no achievable seed: the figures then render it in this process, after the evaluation)."""
    from dedsctl.learning import episode_eval as ev
    from dedsctl.learning.episode_figures import BackgroundGif
    from dedsctl.learning.episode_pool import can_fork

    if not can_fork():
        return None
    seeds, _ = ev.achievable_seeds(session, ev.eval_seeds(seed, exclude), 1, ev.EvalSettings().max_draws)
    if not seeds:
        return None
    names = [b.name for b in stage.program.state]
    chooser = ev.GreedyChooser(greedy, ev.Enabled(stage.program.actions, names, supervisor),
                               ev.episode_rng(seed, ev.GREEDY_STREAM, 0), held)
    return BackgroundGif(out, opener, stage, greedy, seeds[0], chooser)


def write_program(path: Path, stage: Any, result: Any, posture: Any = None, held: Any = None) -> None:
    """program.json, with how the program holds its states (``held``: a Persistence) when given."""
    from dedsctl.learning.programfile import write_program as write

    write(path, stage, result, posture=posture, repeat=None if held is None else held.repeat,
          alternatives=None if held is None else held.alternatives)


def _cpu(a: os.times_result, b: os.times_result, children: bool = False) -> float:
    """User + system CPU seconds from ``a`` to ``b``: this process's, or its waited-for children's."""
    if children:
        return (b.children_user - a.children_user) + (b.children_system - a.children_system)
    return (b.user - a.user) + (b.system - a.system)


def _sha(path: str | Path) -> str | None:
    from dedsctl.fileio import file_sha256

    return file_sha256(path)
