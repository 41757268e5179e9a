"""Learning runs and independent trials, behind an executor seam.

One *trial* is one learning run (:func:`run_trial`): synthesise the supervisor, make the
robot backend, create the run directory, learn, write every output file (and the
learned gait's GIF).  ``dedsctl learn`` runs one trial; ``--trials K`` runs K with seeds
SEED, SEED+1, … through a :class:`TrialExecutor`:

* :class:`LocalExecutor` -- a process pool on this machine; each worker writes its run
  directory in place (today's behaviour);
* :class:`RayTrials` -- Ray tasks (:mod:`dedsctl.learning.ray_executor`): each worker learns
  its trial in a temporary directory and returns the run's files as bytes with its
  summary; the driver writes them into the trial's run directory.  A trial that fails
  comes back with its error, not lost.

Any other executor implements :class:`TrialExecutor` the same way: run each
:class:`Trial` somewhere (:func:`run_trial_kwargs` is the picklable entry point),
report a :class:`TrialOutcome` per trial.

The trials' figures are aggregated once (:func:`aggregate`: mean ± std over the trials
that have them), written to ``trials.json`` and shown by :func:`trials_table`.
"""

from __future__ import annotations

import multiprocessing
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from dedsctl.errors import UserError
from dedsctl.learning import rundir
from dedsctl.learning.learner import StepCallback


# ----------------------------------------------------------------------------- seams (tests replace these)
def load_supervisor(spec_path: Path) -> Any:
    from dedsctl.spec import load_spec
    from dedsctl.synthesis import synthesize

    return synthesize(load_spec(spec_path))


def make_backend(robot: str, spec_path: Path, supervisor: Any, seed: int) -> Any:
    """The robot backend (PyBullet for the shipped robots), imported only when a run starts."""
    try:
        from dedsctl.backends.pybullet import make_backend as make
    except ImportError as err:
        raise UserError(f"the PyBullet backend is not available ({err}); install pybullet") from None
    return make(robot=robot, spec=supervisor.spec, seed=seed, gui=False)


def open_backend(kind: str, robot: str, spec_path: Path, supervisor: Any, seed: int) -> Any:
    """``fake``: the supervisor's own model made stochastic (no physics); else :func:`make_backend`."""
    if kind == "fake":
        from dedsctl.backends.fake import FakeBackend

        return FakeBackend(supervisor)
    return make_backend(robot, spec_path, supervisor, seed)


def robot_fingerprint(robot: str) -> dict[str, Any] | None:
    from dedsctl.backends.robots import load_robot

    try:
        return load_robot(robot).fingerprint()
    except UserError:
        return None


# ----------------------------------------------------------------------------- one trial
@dataclass(frozen=True)
class Trial:
    """Everything one learning run needs (plain data: it pickles to any worker)."""

    index: int
    robot: str
    spec_path: str
    task: str
    out: str  # the run directory the trial's files end up in
    settings: dict[str, Any]  # LearnerConfig fields (seed included)
    force: bool = False
    model_run: str | None = None  # transfer: start from this run's counts
    offline: bool = True
    gif_actions: int = 0
    backend: str = "pybullet"  # or "fake" (dedsctl.backends.fake)

    @property
    def seed(self) -> int:
        return int(self.settings.get("seed", 0))


@dataclass
class TrialOutcome:
    """What came back from a trial: its summary or its error (and where it ran)."""

    index: int
    seed: int
    run: str
    summary: dict[str, Any] | None = None
    error: str | None = None
    host: str | None = None  # where it ran, if not here

    def row(self) -> dict[str, Any]:
        base = {"seed": self.seed, "run": self.run}
        return {**base, "error": self.error} if self.error is not None else {**base, **(self.summary or {})}


class TrialInterrupted(KeyboardInterrupt):
    """Ctrl-C during a trial: the checkpoint is on disk; ``step`` is where it stopped."""

    def __init__(self, run: Path, step: int) -> None:
        super().__init__(f"interrupted at step {step}")
        self.run = run
        self.step = step


def run_trial(trial: Trial, on_step: StepCallback | None = None) -> dict[str, Any]:
    """Learn ``trial`` into ``trial.out``; the run's summary.  UserError before anything starts."""
    from dedsctl.learning import ActionSpace, get_task
    from dedsctl.learning.run import learner_config, new_run

    task = get_task(trial.task)
    config = learner_config(trial.settings)
    spec_path = Path(trial.spec_path)
    sup = load_supervisor(spec_path)
    actions = ActionSpace(sup, supervised=config.supervised)
    backend = open_backend(trial.backend, trial.robot, spec_path, sup, config.seed)
    try:
        check_predicates(backend, sup)
        learner = new_run(
            Path(trial.out), backend=backend, actions=actions, task=task, config=config, robot=trial.robot,
            spec_path=spec_path, force=trial.force, offline=trial.offline,
            transfer_from=Path(trial.model_run) if trial.model_run else None,
            extra={"robot_description": robot_fingerprint(trial.robot), "backend": trial.backend},
        )
        return learn(Path(trial.out), learner, on_step, trial.gif_actions)
    finally:
        backend.close()


def resume_trial(run: Path, steps: int | None, gif_actions: int, on_step: StepCallback | None = None,
                 spec: str | None = None, robot: str | None = None,
                 task: str | None = None) -> dict[str, Any]:
    """Continue the run in ``run`` from its checkpoint (refused if its robot, task or spec changed)."""
    from dedsctl.learning import ActionSpace, get_task
    from dedsctl.learning.run import check_resume_request, learner_config, read_config, resume_run

    cfg = read_config(run)
    spec_path = check_resume_request(run, cfg, robot, task, spec, robot_fingerprint(cfg["robot"]))
    config = learner_config(cfg["learner"])
    sup = load_supervisor(spec_path)
    actions = ActionSpace(sup, supervised=config.supervised)
    backend = open_backend(cfg.get("backend") or "pybullet", cfg["robot"], spec_path, sup, config.seed)
    try:
        check_predicates(backend, sup)
        learner = resume_run(run, backend=backend, actions=actions, task=get_task(cfg["task"]),
                             spec_path=spec_path, steps=steps)
        return learn(run, learner, on_step, gif_actions)
    finally:
        backend.close()


def learn(run: Path, learner: Any, on_step: StepCallback | None, gif_actions: int) -> dict[str, Any]:
    """Learn to the last step (Ctrl-C checkpoints and raises TrialInterrupted); then the GIF."""
    from dedsctl.learning.run import execute

    try:
        summary = execute(run, learner, on_step)
    except KeyboardInterrupt:
        raise TrialInterrupted(run, learner.step_index) from None
    if gif_actions > 0:
        warning = gait_gif(run, learner, gif_actions)
        if warning:
            summary.setdefault("warnings", []).append(warning)
    return summary


def gait_gif(run: Path, learner: Any, n_actions: int) -> str | None:
    """Render the learned policy headless into ``gait.gif`` (PyBullet only); a warning or None.

    The robot is reset and follows the learned policy (no exploration, no learning) for
    ``n_actions`` actions, stopping at the first violation; these are not learning steps.
    """
    try:
        from dedsctl.backends.pybullet import PyBulletBackend
        from dedsctl.backends.pybullet.render import policy_gif
    except ImportError as err:
        return f"gait.gif not written: {err}"
    if not isinstance(learner.backend, PyBulletBackend):
        return "gait.gif not written: the backend cannot render"
    policy = {x: [a] for x, a in learner.policy().items()}
    cfg = learner.config
    ok = policy_gif(learner.backend, learner.actions.supervisor, policy, n_actions, cfg.seed, cfg.supervised,
                    run / "gait.gif")
    return None if ok else "gait.gif not written: no frames"


def check_predicates(backend: Any, sup: Any) -> None:
    if tuple(backend.predicates) != tuple(sup.predicates):
        raise UserError(
            f"the backend observes predicates {', '.join(backend.predicates)}, "
            f"the spec has {', '.join(sup.predicates)}"
        )


def _outcome(trial: Trial, fn: Callable[[], dict[str, Any]]) -> TrialOutcome:
    try:
        return TrialOutcome(trial.index, trial.seed, trial.out, summary=fn())
    except (UserError, TrialInterrupted):
        raise
    except Exception as err:  # a crashed trial is reported, not hidden
        tb = traceback.format_exc(limit=3).strip().splitlines()[-1]
        return TrialOutcome(
            trial.index, trial.seed, trial.out, error=f"{type(err).__name__}: {err}" if str(err) else tb
        )


def run_local(trial: Trial) -> TrialOutcome:
    """One trial in this process, writing its run directory in place (module level: it pickles)."""
    return _outcome(trial, lambda: run_trial(trial))


def run_trial_kwargs(**kw: Any) -> dict[str, Any]:
    """:func:`run_trial` with the trial's fields as keywords (a remote worker's entry point)."""
    paths = ("out", "spec_path", "model_run")
    fields = {k: (str(v) if k in paths and v is not None else v) for k, v in kw.items()}
    fields.setdefault("index", 0)
    return run_trial(Trial(**fields))


# ----------------------------------------------------------------------------- executors
class TrialExecutor(Protocol):
    """Runs trials somewhere; calls ``on_done`` in the driver as each finishes, in any order."""

    def run(self, trials: Sequence[Trial], on_done: Callable[[TrialOutcome], None]) -> list[TrialOutcome]: ...


def pool_context() -> multiprocessing.context.BaseContext | None:
    """How a local pool starts its workers: fork where the OS has it, unless Ray runs in this process.

    Fork is fast and keeps what the driver set up; but a process in which Ray has started holds
    gRPC threads and objects, and a forked child that touches them (its garbage collector does)
    dies of SIGSEGV, which left a set of trials with every row failed.  There the workers come
    from a fresh forkserver, which holds none of Ray's state (everything a trial needs pickles).
    ``None`` is the platform's default.
    """
    if "fork" not in multiprocessing.get_all_start_methods():
        return None
    ray = sys.modules.get("ray")  # imported only by whoever uses Ray; never imported here
    if ray is not None and ray.is_initialized():
        return multiprocessing.get_context("forkserver")
    return multiprocessing.get_context("fork")


@dataclass
class LocalExecutor:
    """A process pool of ``jobs`` workers on this machine (started by :func:`pool_context`).

    ``worker`` runs one trial and reports its outcome (module level, so it pickles); anything with
    the ``index``, ``seed`` and ``out`` of a :class:`Trial` can be run (the curriculum's trials are).
    """

    jobs: int = 1
    worker: Callable[[Any], TrialOutcome] = run_local

    def run(self, trials: Sequence[Trial], on_done: Callable[[TrialOutcome], None]) -> list[TrialOutcome]:
        out: dict[int, TrialOutcome] = {}
        workers = max(1, min(self.jobs, len(trials)))
        with ProcessPoolExecutor(max_workers=workers, mp_context=pool_context()) as pool:
            futs = {pool.submit(self.worker, t): t for t in trials}
            for fut in as_completed(futs):
                t = futs[fut]
                try:
                    res = fut.result()
                except UserError:
                    raise
                except Exception as err:  # the worker process itself died
                    res = TrialOutcome(t.index, t.seed, t.out, error=f"{type(err).__name__}: {err}")
                out[t.index] = res
                on_done(res)
        return [out[t.index] for t in trials]


@dataclass
class RayTrials:
    """Trials as Ray tasks (``address`` None: a local Ray of ``num_cpus``).

    See :mod:`dedsctl.learning.ray_executor`: what travels to a worker and back.
    """

    address: str | None = None
    num_cpus: int | None = None

    def run(self, trials: Sequence[Trial], on_done: Callable[[TrialOutcome], None]) -> list[TrialOutcome]:
        from dedsctl.learning.ray_executor import RayExecutor

        jobs = [{k: v for k, v in asdict(t).items() if k != "index"} for t in trials]
        out: dict[int, TrialOutcome] = {}

        def done(i: int, res: dict[str, Any]) -> None:
            t, host = trials[i], res.pop("host", None)
            err = res.get("error")
            out[i] = TrialOutcome(t.index, t.seed, t.out, summary=None if err else res, error=err, host=host)
            on_done(out[i])

        RayExecutor(self.address, num_cpus=self.num_cpus).run(run_trial_kwargs, jobs, done)
        return [out[i] for i in range(len(trials))]


# ----------------------------------------------------------------------------- many trials
COLUMNS = (  # a "{}" column is a label (the method): one value if the trials agree, else "-"
    ("method", "method", "{}"),
    ("eval rad/step", "eval_rad_per_step", "{:+.3f}"),
    ("steps to gait", "steps_to_gait", "{:d}"),
    ("steps to 90%", "steps_to_90pct", "{:d}"),
    ("safety viol.", "safety_violations", "{:d}"),
    ("unobserved", "unobserved_transition_fraction", "{:.1%}"),
    ("unobs. (tried)", "unobserved_outcome_fraction_tried", "{:.1%}"),
    ("policy/best", "policy_to_best_ratio", "{:.2f}"),
)


def aggregate(rows: Sequence[dict[str, Any]]) -> dict[str, dict[str, float] | None]:
    """Mean, standard deviation (population, ddof 0) and count of each figure over the trials having it."""
    agg: dict[str, dict[str, float] | None] = {}
    for _, key, fmt in COLUMNS:
        if fmt == "{}":
            continue
        vals = [float(r[key]) for r in rows if r.get(key) is not None]
        agg[key] = (
            {
                "mean": float(np.mean(vals)),
                "std": float(np.std(vals)),
                "n": len(vals),
            }
            if vals
            else None
        )
    return agg


def _fmt(fmt: str, v: Any) -> str:
    if v is None:
        return "-"
    try:
        return fmt.format(v)
    except (ValueError, TypeError):
        return str(v)


def trials_table(rows: Sequence[dict[str, Any]], agg: dict[str, dict[str, float] | None]) -> str:
    """Per-trial figures, then the aggregate's mean ± std."""
    head = ["trial", "seed", *(c[0] for c in COLUMNS)]
    body = []
    for i, r in enumerate(rows):
        if r.get("error") is not None:
            body.append([str(i), str(r.get("seed", "")), f"failed: {r['error']}"] + [""] * (len(COLUMNS) - 1))
        else:
            body.append([str(i), str(r["seed"]), *(_fmt(f, r.get(k)) for _, k, f in COLUMNS)])
    last = ["mean±std", ""]
    for _, k, f in COLUMNS:
        if f == "{}":  # a label: one value if the trials agree
            labels = {str(r[k]) for r in rows if r.get(k) is not None}
            last.append(labels.pop() if len(labels) == 1 else "-")
            continue
        a = agg.get(k)
        ff = f.replace(":d", ":.1f")
        last.append("-" if a is None else f"{_fmt(ff, a['mean'])} ± {_fmt(ff.replace('+', ''), a['std'])}")
    table = [head, *body, last]
    widths = [max(len(row[i]) for row in table if i < len(row)) for i in range(len(head))]
    lines = ["  ".join(cell.rjust(w) for cell, w in zip(row, widths, strict=False)) for row in table]
    rule = "  ".join("-" * w for w in widths)
    return "\n".join([lines[0], rule, *lines[1:-1], rule, lines[-1]])


def prepare_parent(parent: Path, force: bool) -> None:
    """The trials' parent directory, marked and locked (:func:`dedsctl.outdir.claim_new`).

    ``force`` replaces only an earlier set of trials; :func:`run_trials` releases the lock.
    """
    rundir.claim_new(parent, "trials", force)


@dataclass
class TrialsResult:
    parent: Path
    rows: list[dict[str, Any]]
    aggregate: dict[str, dict[str, float] | None]
    wall_seconds: float


def run_trials(trials: Sequence[Trial], parent: Path, executor: TrialExecutor,
               on_done: Callable[[TrialOutcome], None] = lambda o: None,
               meta: dict[str, Any] | None = None) -> TrialsResult:
    """Run every trial through ``executor``; aggregate once; write ``trials.json``; release ``parent``."""
    try:
        t0 = time.perf_counter()
        outcomes = executor.run(trials, on_done)
        wall = time.perf_counter() - t0
        rows = [o.row() for o in outcomes]
        agg = aggregate(rows)
        keys = [k for _, k, _ in COLUMNS]
        body = {**(meta or {}), "trials": len(trials), "wall_seconds": wall, "aggregate": agg,
                "rows": [{k: r.get(k) for k in ("seed", "run", "error", *keys)} for r in rows]}
        rundir.atomic_write_json(parent / "trials.json", body)
    finally:
        rundir.release(parent)
    return TrialsResult(parent, rows, agg, wall)
