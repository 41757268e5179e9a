"""``dedsctl learn``: on-line Q-learning of a task in the DEDS supervisor, on a robot backend.

    dedsctl learn --robot quadruped [--task turn-ccw] [--steps N] [--seed S] [--out DIR]
                  [--resume RUN] [--model RUN] [--force] [--no-supervisor] [--trials K --jobs J]
    dedsctl learn --robot dexter --spec specs/dexter-stageN.yaml [--task mmi] [--episodes N]
                  [--program NAME=RUN ...] [--eval-episodes N] [--seed S] [--out DIR] [--force]

The second form is one stage run of an episodic robot (:mod:`dedsctl.learning.stage`).

stdout carries only the result (the run directory, or the trials table), so the
command composes in scripts; the progress bar (step, ε, rad/step) goes to stderr.
The work is :mod:`dedsctl.learning.trials`'s; the backend is imported only when a run
starts, so this module and ``dedsctl --help`` work without the simulator.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

import click

from dedsctl.cli import exit_if_failed, main
from dedsctl.cli.options import (
    backend_option,
    epsilon_draw_option,
    json_option,
    learner_options,
    learner_settings,
    no_supervisor_option,
    presentations_option,
    replay_option,
    robot_options,
    run_options,
    seed_option,
    skip_stayed_option,
    trial_options,
    untried_first_option,
    untried_goal_option,
)
from dedsctl.errors import UserError

DEFAULT_TASK = "turn-ccw"


class _Progress:
    """A progress bar on stderr (a line every 5 % when stderr is not a terminal).

    It starts at the step of the first record it sees, so a resumed run's bar starts
    where the checkpoint left off.
    """

    def __init__(self, total: int, label: str, enabled: bool) -> None:
        self.total, self.label, self.enabled = total, label, enabled
        self.bar: Any = None
        self.next_line: int | None = None
        self.every = max(1, total // 20)

    def __call__(self, learner: Any, rec: dict[str, Any]) -> None:
        if not self.enabled:
            return
        msg = f"ε={rec['epsilon']:.2f} rad/step={learner.moving_average():+.3f}"
        if self.next_line is None:
            self.next_line = learner.step_index
            if sys.stderr.isatty():
                self.bar = click.progressbar(
                    length=self.total,
                    label=self.label,
                    file=sys.stderr,
                    show_pos=True,
                    item_show_func=lambda s: s,
                )
                self.bar.__enter__()
                self.bar.update(learner.step_index - 1)
        if self.bar is not None:
            self.bar.update(1, msg)
        elif learner.step_index >= self.next_line or learner.step_index == self.total:
            click.echo(f"step {learner.step_index}/{self.total} {msg}", err=True)
            self.next_line = learner.step_index + self.every

    def close(self) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)
            self.bar = None


def _with_progress(fn: Any, total: int, label: str, enabled: bool) -> dict[str, Any]:
    """Run ``fn(progress)``; Ctrl-C (the checkpoint is on disk) says how to go on and exits 130."""
    from dedsctl.learning.trials import TrialInterrupted

    bar = _Progress(total, label, enabled)
    try:
        return fn(bar)  # type: ignore[no-any-return]
    except TrialInterrupted as stop:
        bar.close()
        click.echo(
            f"dedsctl: interrupted at step {stop.step}; checkpoint saved; "
            f"continue with: dedsctl learn --resume {stop.run}",
            err=True,
        )
        raise click.exceptions.Exit(130) from None
    finally:
        bar.close()


def _report(out: Path, summary: dict[str, Any], as_json: bool) -> None:
    for w in summary.get("warnings", []):
        click.echo(f"dedsctl: warning: {w}", err=True)
    if as_json:
        click.echo(json.dumps({"run": str(out), "summary": summary}))
        return
    ev = summary.get("eval_rad_per_step")
    click.echo(
        f"eval {ev:+.3f} rad/step, {summary['safety_violations']} safety violations, {summary['steps']} steps"
        if ev is not None
        else f"{summary['steps']} steps (no evaluation phase)",
        err=True,
    )
    click.echo(str(out))


@main.command("learn")
@robot_options(default_robot=None)
@click.option(
    "--task", "task_name", default=None, help=f"task name, or MODULE:ATTR [default: {DEFAULT_TASK}]"
)
@seed_option
@run_options
@no_supervisor_option("ablation: offer every concurrent controller in every state")
@trial_options
@backend_option
@learner_options
@json_option("print the summary as one JSON object instead of the path")
@click.option("--quiet", "-q", is_flag=True, help="no progress bar")
@click.option("--episodes", type=click.IntRange(min=1), help="episodic robots (dexter): episodes [25]")
@click.option("--program", "programs", multiple=True, metavar="NAME=RUN",
              help="episodic robots: a learned program (run directory or program.json) used as an action")
@click.option("--eval-episodes", type=click.IntRange(min=1), default=50, show_default=True,
              help="episodic robots: achievable evaluation episodes per policy")
@replay_option
@presentations_option
@untried_first_option
@untried_goal_option
@skip_stayed_option
@epsilon_draw_option
def learn(**opts: Any) -> None:
    """Learn a task (default turn-ccw) on-line inside the DEDS supervisor; print the run directory."""
    from dedsctl.learning import get_task, trials

    if opts["trials"] < 1 or opts["jobs"] < 1:
        raise UserError("--trials and --jobs must be at least 1")
    if opts["address"] and opts["executor"] != "ray":
        raise UserError("--address names a Ray cluster; it needs --executor ray")
    if opts["robot"] and not opts["resume"]:
        from dedsctl.learning.stage import is_episodic

        if is_episodic(opts["robot"]) or opts["task_name"] == "mmi":
            return _learn_stage(opts)
    if (opts["episodes"] or opts["programs"] or opts["replay"] or opts["presentations"]
            or opts["untried_first"] is not None or opts["untried_goal"] is not None
            or opts["skip_stayed"] is not None or opts["epsilon_draw"]):
        raise UserError("--episodes, --program, --replay, --presentations, --untried-first, "
                        "--untried-goal, --skip-stayed and --epsilon-draw are for episodic robots (dexter)")
    if opts["resume"]:
        return _resume(opts)
    if not opts["robot"]:
        raise UserError("--robot is required (or --resume RUN)")
    from dedsctl.backends.robots import resolve_spec

    robot = opts["robot"]
    task = get_task(opts["task_name"] or DEFAULT_TASK)  # unknown task: UserError before anything starts
    spec_path = resolve_spec(robot, opts["spec"])
    supervised = not opts["no_supervisor"]
    model_runs = _model_runs(opts["model_run"], opts["trials"])
    tag = (Path(robot).stem if robot.endswith((".yaml", ".yml")) else Path(robot).name) + (
        "" if supervised else "-nosup"
    )

    def trial(i: int, out: Path) -> trials.Trial:
        return trials.Trial(
            index=i, robot=robot, spec_path=str(spec_path), task=task.name, out=str(out),
            settings=learner_settings(opts, opts["seed"] + i, supervised),
            force=opts["force"] and opts["trials"] == 1,  # trials: the parent is replaced as a whole
            model_run=model_runs[i], offline=opts["offline"], gif_actions=opts["gif_actions"],
            backend=opts["backend_kind"],
        )

    if opts["trials"] == 1:
        from dedsctl.learning.rundir import default_run_dir

        out = (
            Path(opts["out"])
            if opts["out"]
            else default_run_dir(Path(opts["runs_dir"]), tag, task.name, opts["seed"])
        )
        from dedsctl.outdir import check_claim

        check_claim(out, "run", opts["force"])  # refuse before the simulator starts
        total = opts["steps"] or 1500
        summary = _with_progress(
            lambda bar: trials.run_trial(trial(0, out), bar),
            total,
            f"learning {task.name}",
            not opts["quiet"],
        )
        _report(out, summary, opts["as_json"])
        return None
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
    parent = (
        Path(opts["out"]) if opts["out"] else Path(opts["runs_dir"]) / f"trials-{tag}-{task.name}-{stamp}"
    )
    trials.prepare_parent(parent, opts["force"])
    queued = [trial(i, parent / f"trial-{i:02d}") for i in range(opts["trials"])]
    done = 0

    def on_done(o: trials.TrialOutcome) -> None:
        nonlocal done
        done += 1
        if not opts["quiet"]:
            ev = (o.summary or {}).get("eval_rad_per_step")
            msg = o.error if o.error is not None else ("-" if ev is None else f"eval {ev:+.3f} rad/step")
            where = f" on {o.host}" if o.host else ""
            click.echo(f"trial {o.index} (seed {o.seed}) done [{done}/{len(queued)}]{where}: {msg}", err=True)

    meta = {
        "robot": robot,
        "task": task.name,
        "supervised": supervised,
        "jobs": opts["jobs"],
        "executor": opts["executor"],
    }
    executor: trials.TrialExecutor = (
        trials.RayTrials(opts["address"], opts["jobs"])
        if opts["executor"] == "ray"
        else trials.LocalExecutor(opts["jobs"])
    )
    res = trials.run_trials(queued, parent, executor, on_done, meta)
    if opts["as_json"]:
        click.echo(
            json.dumps({"run": str(parent), "aggregate": res.aggregate, "wall_seconds": res.wall_seconds})
        )
    else:
        click.echo(trials.trials_table(res.rows, res.aggregate))
        click.echo(f"{len(queued)} trials in {res.wall_seconds:.1f} s with {opts['jobs']} jobs", err=True)
        click.echo(str(parent))
    exit_if_failed([r.get("error") for r in res.rows], parent / "trials.json")
    return None


def _model_runs(model_run: str | None, n_trials: int) -> list[str | None]:
    """The run each trial transfers from: one run for all, or trial i from trial-NN of a ``--trials`` run.

    Why pair trials: ten trials of a transfer experiment should start from ten independent source
    models, as the ten source trials were independent; one source for all would measure that one model.
    """
    if model_run is None:
        return [None] * n_trials
    src = Path(model_run)
    if (src / "config.json").is_file():
        return [model_run] * n_trials
    if not (src / "trials.json").is_file():
        raise UserError(f"--model {model_run}: not a learning run (no config.json) nor a --trials run")
    if n_trials == 1:
        raise UserError(
            f"--model {model_run}: a --trials run; name one of its trial-NN runs, or give --trials"
        )
    runs = [src / f"trial-{i:02d}" for i in range(n_trials)]
    missing = [r.name for r in runs if not (r / "config.json").is_file()]
    if missing:
        raise UserError(f"--model {model_run}: trial {missing[0]} is missing; "
                        f"a --trials run pairs trial i with its trial-NN")
    return [str(r) for r in runs]


def _resume(opts: dict[str, Any]) -> None:
    from dedsctl.learning import trials
    from dedsctl.learning.run import read_config

    run = Path(opts["resume"])
    if opts["trials"] != 1 or opts["model_run"] or opts["force"]:
        raise UserError("--resume continues one run; it does not combine with --trials, --model or --force")
    cfg = read_config(run)
    total = opts["steps"] or int(cfg["learner"].get("steps", 1500))
    summary = _with_progress(
        lambda bar: trials.resume_trial(
            run,
            opts["steps"],
            opts["gif_actions"],
            bar,
            spec=opts["spec"],
            robot=opts["robot"],
            task=opts["task_name"],
        ),
        total,
        f"learning {cfg.get('task')}",
        not opts["quiet"],
    )
    _report(run, summary, opts["as_json"])


def _learn_stage(opts: dict[str, Any]) -> None:
    """One stage run of an episodic robot (``--task mmi``); prints the run directory."""
    from dedsctl.learning.rundir import default_run_dir
    from dedsctl.learning.stage import StageConfig, check_task, run_stage
    from dedsctl.outdir import check_claim

    robot, task = opts["robot"], opts["task_name"] or "mmi"
    check_task(robot, task)
    for flag, given in (("--trials", opts["trials"] != 1), ("--model", opts["model_run"]),
                        ("--no-supervisor", opts["no_supervisor"]), ("--steps", opts["steps"])):
        if given:
            raise UserError(f"{flag} is not for --task {task} (for several trials: dedsctl curriculum)")
    if opts["spec"] is None:
        raise UserError("--task mmi needs --spec (a stage of the robot, e.g. specs/dexter-stage1.yaml)")
    programs = []
    for text in opts["programs"]:
        name, eq, run = text.partition("=")
        if not eq or not name or not run:
            raise UserError(f"--program wants NAME=RUN, not '{text}'")
        programs.append((name, run))
    out = Path(opts["out"]) if opts["out"] else default_run_dir(Path(opts["runs_dir"]), "dexter", task,
                                                               opts["seed"])
    check_claim(out, "run", opts["force"])  # refuse before the simulator starts
    keys = ("alpha", "gamma", "replay", "presentations", "untried_first", "untried_goal", "skip_stayed",
            "epsilon_draw", "lcb_c")
    learning = {k: opts[k] for k in keys if opts.get(k) is not None}
    cfg = StageConfig(robot=robot, spec=str(opts["spec"]), out=str(out), task=task,
                      episodes=opts["episodes"] or 25, seed=opts["seed"], programs=tuple(programs),
                      eval_episodes=opts["eval_episodes"], force=opts["force"],
                      figures=opts["gif_actions"] > 0, learning=learning, eval_jobs=opts["jobs"])
    quiet = opts["quiet"]
    metrics = run_stage(cfg, (lambda s: None) if quiet else (lambda s: click.echo(s, err=True)))
    for w in metrics.get("warnings", []):
        click.echo(f"dedsctl: warning: {w}", err=True)
    if opts["as_json"]:
        click.echo(json.dumps({"run": str(out), "metrics": metrics}))
        return
    g, r, x = (metrics[f"{k}_eval"] for k in ("greedy", "reference", "random"))
    click.echo(f"{metrics['program']}: greedy {g['success_rate']} ({g['mean_actions']} actions), reference "
               f"{r['success_rate']} ({r['mean_actions']}), random {x['success_rate']} ({x['mean_actions']}) "
               f"over {g['episodes']} achievable episodes", err=True)
    click.echo(str(out))
