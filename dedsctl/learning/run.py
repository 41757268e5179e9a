"""A learning run from start to finish: create or resume the run directory, learn, write outputs.

This is the one place that ties the learner to the run directory, so the CLI (and
anyone scripting experiments) gets checkpointing, resume, transfer and the output
files by calling :func:`new_run` or :func:`resume_run` and then :func:`execute`.

* **Checkpoints** every ``checkpoint_every`` steps *and* whenever learning stops
  abnormally (Ctrl-C, a crash in the simulator): the exception propagates after
  the learner's last consistent state is on disk, so nothing is lost.
* **Resume** refuses a run whose spec (file or synthesised supervisor) changed:
  counts and values keyed by state and action names would silently mean
  something else.
* **Transfer** (``--model RUN``) starts from another run's counts -- transition
  probabilities are a property of robot and environment, not of the task
  (paper, Section 4.1) -- and, if the task can price the transferred transitions
  from their measurements, seeds Q(x, a, y) by off-line value iteration on that
  model before any step is taken.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from dedsctl.backends.base import Backend
from dedsctl.errors import UserError
from dedsctl.fileio import file_sha256
from dedsctl.learning import figures, rundir
from dedsctl.learning.actions import ActionSpace
from dedsctl.learning.checkpoint import validate_checkpoint, validate_config, validate_model
from dedsctl.learning.learner import Learner, LearnerConfig, StepCallback
from dedsctl.learning.metrics import summarize
from dedsctl.learning.model import TransitionModel
from dedsctl.learning.tasks import Task
from dedsctl.learning.value_iteration import value_iteration

RUN_FORMAT = 1


def read_config(path: Path) -> dict[str, Any]:
    """The config of the run at ``path`` (a :class:`UserError` if it is not a run)."""
    path = Path(path)
    if not path.is_dir():
        raise UserError(f"{path} is not a run directory")
    cfg = rundir.read_json(path / rundir.CONFIG)
    if not isinstance(cfg, dict) or cfg.get("kind") != "learn":
        raise UserError(f"{path / rundir.CONFIG} is not the config of a dedsctl learning run")
    validate_config(cfg, path / rundir.CONFIG)
    return cfg


def learner_config(data: dict[str, Any]) -> LearnerConfig:
    """Validate learner settings; bad values are user errors, one line each."""
    try:
        return LearnerConfig.model_validate(data)
    except ValidationError as err:
        e = err.errors()[0]
        where = ".".join(str(p) for p in e["loc"])
        raise UserError(f"invalid learning option {where}: {e['msg']}") from None


def load_model(run: Path, predicates: tuple[str, ...]) -> TransitionModel:
    """The model of a finished (or checkpointed) run, checked against our predicates."""
    run = Path(run)
    read_config(run)
    mpath = run / rundir.MODEL
    source = mpath if os.path.lexists(mpath) else run / rundir.CHECKPOINT
    data = rundir.read_json(source)
    if source != mpath:
        data = data.get("model") if isinstance(data, dict) else None
    validate_model(data, source, predicates)
    model = TransitionModel.from_dict(data)
    if tuple(model.predicates) != tuple(predicates):
        raise UserError(
            f"{run}: its model is over predicates {', '.join(model.predicates)}, "
            f"this robot's spec has {', '.join(predicates)}"
        )
    return model


def transfer_model(
    source: TransitionModel, task: Task, actions: ActionSpace, config: LearnerConfig, offline: bool
) -> tuple[TransitionModel, dict[str, Any]]:
    """A new model with ``source``'s counts; rewards priced by ``task`` and Q seeded off-line if possible."""
    model = TransitionModel(actions.predicates, config.q_init).with_counts_of(source)
    info: dict[str, Any] = {"pairs": sum(1 for _ in model.pairs()), "triples": model.n_triples}
    priced = 0
    for x, a, y, _ in model.triples():
        r = task.reward_from_measurements(model.mean_measurements(x, a, y))
        if r is not None:
            model.set_reward_sum(x, a, y, r)
            priced += 1
    info["priced_triples"] = priced
    info["offline"] = bool(offline and priced == model.n_triples and priced > 0)
    if offline and not info["offline"]:
        info["offline_skipped"] = (
            f"task {task.name!r} cannot price the transferred transitions from measurements"
        )
    if info["offline"]:
        vi = value_iteration(
            model, config.gamma, is_terminal=lambda s: not actions.is_safe(s), allowed=actions.names
        )
        for (x, a, y), v in vi.q3.items():
            model.set_q3(x, a, y, v)
        info["value_iteration"] = {"iterations": vi.iterations, "converged": vi.converged}
    return model, info


def new_run(
    path: Path,
    *,
    backend: Backend,
    actions: ActionSpace,
    task: Task,
    config: LearnerConfig,
    robot: str,
    spec_path: str | Path | None,
    force: bool = False,
    transfer_from: Path | None = None,
    offline: bool = True,
    extra: dict[str, Any] | None = None,
) -> Learner:
    """Prepare ``path`` for a fresh run and write its ``config.json``."""
    model = None
    transfer_info = None
    if transfer_from is not None:
        source = load_model(Path(transfer_from), actions.predicates)
        model, transfer_info = transfer_model(source, task, actions, config, offline)
        src_cfg = read_config(Path(transfer_from))
        transfer_info.update(
            run=str(transfer_from),
            source_task=src_cfg.get("task"),
            source_spec_sha256=src_cfg.get("spec", {}).get("sha256"),
            observations=source.n_observations,
        )
        if config.transfer_schedule == "continue":
            # the source's observations are the system identification the decay is for
            config = config.model_copy(update={"experience": source.n_observations})
    learner = Learner(backend, actions, task, config, model)
    cfg = {
        "kind": "learn",
        "format": RUN_FORMAT,
        "robot": robot,
        "task": task.name,
        "spec": {
            "path": str(spec_path) if spec_path is not None else None,
            "sha256": file_sha256(spec_path),
            "supervisor_fingerprint": actions.fingerprint(),
        },
        "learner": config.model_dump(mode="json"),
        "transfer": transfer_info,
        "versions": rundir.versions(),
        "command": sys.argv,
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        **(extra or {}),
    }
    # config and a step-0 checkpoint exist before the directory does (a run without a checkpoint is damaged)
    rundir.claim_new(Path(path), "run", force, {
        rundir.CONFIG: rundir.json_bytes(cfg),
        rundir.CHECKPOINT: rundir.json_bytes({"format": RUN_FORMAT, **learner.state_dict()}),
    })
    return learner


def check_resumable(
    path: Path, cfg: dict[str, Any], actions: ActionSpace, spec_path: str | Path | None
) -> None:
    """Refuse to resume if the spec file or the supervisor changed since the run started."""
    spec = cfg.get("spec", {})
    old_sha, new_sha = spec.get("sha256"), file_sha256(spec_path)
    if old_sha is not None and new_sha is not None and old_sha != new_sha:
        raise UserError(
            f"cannot resume {path}: the spec {spec_path} changed since the run started (sha256 differs)"
        )
    if spec.get("supervisor_fingerprint") != actions.fingerprint():
        raise UserError(
            f"cannot resume {path}: the synthesised supervisor differs from the one the run started with"
        )


def check_resume_request(
    path: Path,
    cfg: dict[str, Any],
    robot: str | None,
    task: str | None,
    spec: str | None,
    robot_now: dict[str, Any] | None,
) -> Path:
    """What a user asks to resume must be what the run learns; returns the spec to use.

    ``robot``/``task``/``spec`` are the user's options (None: not given); ``robot_now`` the
    current fingerprint of the run's robot (:meth:`RobotDescription.fingerprint`): a
    changed description, model or robot module would make the counts mean something else.
    """
    if robot and robot != cfg["robot"]:
        raise UserError(f"{path} was learnt with --robot {cfg['robot']}, not {robot}")
    if task and task != cfg["task"]:
        raise UserError(f"{path} learns task {cfg['task']!r}, not {task!r}")
    if not (spec or cfg["spec"].get("path")):
        raise UserError(f"cannot resume {path}: its config names no spec file; pass --spec FILE")
    spec_path = Path(spec or cfg["spec"]["path"])
    if not spec_path.is_file():
        raise UserError(f"cannot resume {path}: its spec {spec_path} no longer exists")
    then = cfg.get("robot_description")
    if then and robot_now:
        keys = [k for k in ("sha256", "model_sha256", "module_sha256") if k in then and k in robot_now]
        if any(then[k] != robot_now[k] for k in keys):
            raise UserError(f"cannot resume {path}: the robot description or model of {cfg['robot']!r} "
                            "changed since the run started")
    return spec_path


def resume_run(
    path: Path,
    *,
    backend: Backend,
    actions: ActionSpace,
    task: Task,
    spec_path: str | Path | None,
    steps: int | None = None,
) -> Learner:
    """A learner restored from ``path``'s checkpoint; ``steps`` may extend the run."""
    path = Path(path)
    cfg = read_config(path)
    rundir.claim_existing(path, "run")  # one writer at a time; released by execute()
    try:
        check_resumable(path, cfg, actions, spec_path)
        if cfg.get("task") != task.name:
            raise UserError(f"cannot resume {path} with task {task.name!r}: it learns {cfg.get('task')!r}")
        data = dict(cfg["learner"])
        if steps is not None:
            data["steps"] = steps
        config = learner_config(data)
        learner = Learner(backend, actions, task, config)
        learner.load_state_dict(load_checkpoint(path, actions, transferred=cfg.get("transfer") is not None))
        if not rundir.has_marker(path):
            rundir.write_marker(path, "run")  # a run from before markers, now proved valid
    except BaseException:
        rundir.release(path)
        raise
    if steps is not None and steps < learner.step_index:
        rundir.release(path)
        raise UserError(f"{path} is already at step {learner.step_index}; --steps {steps} would shorten it")
    learner.resumes.append(learner.step_index)
    if steps is not None and steps != cfg["learner"]["steps"]:
        cfg["learner"]["steps"] = steps
        rundir.atomic_write_json(path / rundir.CONFIG, cfg)
    return learner


def load_checkpoint(path: Path, actions: ActionSpace, transferred: bool = False) -> dict[str, Any]:
    """The run's checkpoint, validated (:mod:`dedsctl.learning.checkpoint`).

    A missing checkpoint is refused, never restarted from scratch.
    """
    ck = Path(path) / rundir.CHECKPOINT
    if not os.path.lexists(ck):
        raise UserError(f"cannot resume {path}: it has no {rundir.CHECKPOINT}; the run cannot be continued "
                        "(start a new one elsewhere)")
    data = rundir.read_json(ck)

    def offered(name: str) -> bool:
        try:
            actions.composite(name)
        except KeyError:
            return False
        return True

    validate_checkpoint(data, ck, actions.predicates, offered, transferred)
    return data


def checkpoint(path: Path, learner: Learner) -> None:
    rundir.atomic_write_json(Path(path) / rundir.CHECKPOINT, {"format": RUN_FORMAT, **learner.state_dict()})


def execute(path: Path, learner: Learner, on_step: StepCallback | None = None) -> dict[str, Any]:
    """Learn until the configured number of steps, checkpointing; then write every output file."""
    path = Path(path)
    t0 = time.perf_counter()
    base = learner.model.n_observations - len(learner.records)  # counts transferred from another run
    stop = rundir.Interrupts()

    def step_done(lr: Learner, rec: dict[str, Any]) -> None:
        if on_step is not None:
            on_step(lr, rec)
        stop.check()  # Ctrl-C or SIGTERM during the step takes effect here, between steps

    def consistent() -> bool:
        n = len(learner.records)
        return learner.step_index == n and learner.model.n_observations - base == n

    try:
        try:
            with stop:
                learner.run(on_step=step_done, on_checkpoint=lambda lr: checkpoint(path, lr))
        except BaseException:
            if (learner.records or learner.step_index) and consistent():
                checkpoint(path, learner)  # else the last periodic checkpoint stays: it is consistent
            raise
        checkpoint(path, learner)
        return finish(path, learner, learn_seconds=time.perf_counter() - t0)
    finally:
        rundir.release(path)


def finish(path: Path, learner: Learner, learn_seconds: float | None = None) -> dict[str, Any]:
    """Write model.json, metrics.json, learning_curve.png and policy.svg; return the summary."""
    path = Path(path)
    actions = learner.actions
    policy = learner.policy()
    sup_triples = actions.supervisor_transitions()
    summary = summarize(
        learner.records, learner.model, actions, policy, learner.start_state, learner.config.window,
        sup_triples, gait_rate=learner.config.gait_rate, gait_confirm=learner.config.gait_confirm,
    )
    summary["method"] = f"{learner.config.explore}+{learner.config.plan}"
    summary["task"] = learner.task.name
    summary["supervised"] = learner.config.supervised
    summary["seed"] = learner.config.seed
    summary["resumes"] = learner.resumes
    if learn_seconds is not None:
        summary["learn_seconds_this_session"] = learn_seconds
    model = learner.model.to_dict()
    model["policy"] = policy
    model["start_state"] = learner.start_state
    model["task"] = learner.task.name
    model["central_cycle"] = summary.get("central_cycle")
    rundir.atomic_write_json(path / rundir.MODEL, model)
    rundir.atomic_write_json(path / rundir.METRICS, {"summary": summary, "steps": learner.records})
    title = f"{learner.task.name}, seed {learner.config.seed}"
    title += "" if learner.config.supervised else ", no supervisor"
    figures.learning_curve(
        learner.records, path / rundir.CURVE, learner.config.window, title, summary.get("eval_rad_per_step")
    )
    warnings = []
    if learner.start_state is not None:
        cyc = summary.get("central_cycle") or {}
        w = figures.policy_graph(
            learner.model, policy, learner.start_state, cyc.get("states"), lambda s: not actions.is_safe(s),
            path / rundir.POLICY_SVG, path / rundir.POLICY_DOT, title=f"learned policy ({title})",
        )
        if w:
            warnings.append(w)
    summary["warnings"] = warnings
    if warnings:
        rundir.atomic_write_json(path / rundir.METRICS, {"summary": summary, "steps": learner.records})
    return summary

