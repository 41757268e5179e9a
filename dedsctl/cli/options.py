"""Option groups shared by commands, as reusable click decorators (one definition each)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import click

F = TypeVar("F", bound=Callable[..., Any])


def _apply(fn: F, *options: Callable[[F], F]) -> F:
    for opt in reversed(options):
        fn = opt(fn)
    return fn


def robot_options(default_robot: str | None = "quadruped") -> Callable[[F], F]:
    """``--robot`` (name or path) and ``--spec`` (default: the robot description's spec)."""

    def deco(fn: F) -> F:
        return _apply(
            fn,
            click.option(
                "--robot",
                default=default_robot,
                show_default=default_robot is not None,
                help="Robot name (a shipped robot or one on $DEDSCTL_ROBOT_PATH) or path to a robot.yaml.",
            ),
            click.option(
                "--spec",
                "spec",
                type=SpecPath(),
                default=None,
                help="Spec file or shipped spec name (default: the robot description's spec).",
            ),
        )

    return deco


def seed_option(fn: F) -> F:
    return click.option(
        "--seed", type=click.IntRange(min=0), default=0, show_default=True,
        help="Seed of every random choice."
    )(fn)


#: dedsctl.learning.episodic.REPLAYS and EpisodicSettings().replay, spelled here so that --help imports no
#: learning code (tests/test_startup.py; tests/test_curriculum.py checks they agree)
REPLAY_CHOICES = ("experience", "backward", "none", "model")
REPLAY_DEFAULT = "experience"
#: dedsctl.learning.episodic.PRESENTATIONS and EpisodicSettings().presentations (the same reason)
PRESENTATION_CHOICES = ("stratified", "independent")
PRESENTATION_DEFAULT = "stratified"
#: dedsctl.learning.episodic.EPSILON_DRAWS and EpisodicSettings().epsilon_draw (the same reason)
EPSILON_DRAW_CHOICES = ("uniform", "least-tried")
EPSILON_DRAW_DEFAULT = "uniform"


def untried_first_option(fn: F) -> F:
    """``--untried-first``: an episodic learner's greedy step tries a never-taken action first."""
    return click.option(
        "--untried-first/--no-untried-first", "untried_first", default=None,
        help="episodic robots: a greedy step takes an enabled action never tried in its state before "
             "exploiting (R-max with one visit); ε-exploration unchanged [off]",
    )(fn)


def untried_goal_option(fn: F) -> F:
    """``--untried-goal``: the same, only in states where the stage's goal predicate reads 0."""
    return click.option(
        "--untried-goal/--no-untried-goal", "untried_goal", default=None,
        help="episodic robots: where the goal predicate reads 0 (its stimulus is there, not yet "
             "converged) a greedy step tries each enabled action once before exploiting [on]",
    )(fn)


def skip_stayed_option(fn: F) -> F:
    """``--skip-stayed``: a greedy step passes over actions that left its state as it was this episode."""
    return click.option(
        "--skip-stayed/--no-skip-stayed", "skip_stayed", default=None,
        help="episodic robots: a greedy step passes over the actions that have left its state unchanged "
             "earlier in the episode while another enabled action has not; ε-exploration unchanged "
             "[off: measured and not adopted, docs/results.md]",
    )(fn)


def frozen_lcb_option(fn: F) -> F:
    """``--lcb-c`` of ``curriculum``: the lower bound the frozen programs rank their actions by."""
    return click.option(
        "--lcb-c", "lcb_c", type=click.FloatRange(min=0), default=None,
        help="the frozen program ranks a state's valued actions by Q(s,a) − c·(largest reward)/√n(s,a) "
             "(0: by Q) [0.25]",
    )(fn)


def replay_option(fn: F) -> F:
    """``--replay``: how an episodic learner backs its experience up (dedsctl/learning/episodic.py)."""
    return click.option(
        "--replay", type=click.Choice(REPLAY_CHOICES), default=None,
        help="episodic robots: Q after every step is the update's fixpoint on the empirical model (model), "
             "each episode replayed once last first (backward), every episode so far replayed after each "
             "(experience), or on-line only (none) "
             f"[{REPLAY_DEFAULT}]",
    )(fn)


def presentations_option(fn: F) -> F:
    """``--presentations``: whether the experimenter presents follows a schedule over the episodes."""
    return click.option(
        "--presentations", type=click.Choice(PRESENTATION_CHOICES), default=None,
        help="episodic robots: the experimenter presents in its stated share of the training episodes, "
             "at random places in the run (stratified), or decides each episode alone (independent) "
             f"[{PRESENTATION_DEFAULT}]",
    )(fn)


def epsilon_draw_option(fn: F) -> F:
    """``--epsilon-draw``: which enabled action an episodic learner's ε step takes."""
    return click.option(
        "--epsilon-draw", type=click.Choice(EPSILON_DRAW_CHOICES), default=None,
        help="episodic robots: an ε step takes any enabled action (uniform) or one of those taken least "
             f"often in its state so far (least-tried); the rate stays ε [{EPSILON_DRAW_DEFAULT}]",
    )(fn)


def json_option(help_text: str) -> Callable[[F], F]:
    def deco(fn: F) -> F:
        return click.option("--json", "as_json", is_flag=True, help=help_text)(fn)

    return deco


def no_supervisor_option(help_text: str) -> Callable[[F], F]:
    def deco(fn: F) -> F:
        return click.option("--no-supervisor", is_flag=True, help=help_text)(fn)

    return deco


# ----------------------------------------------------------------------------- learning
_SCHEDULE = {
    "eps_start": "start",
    "eps_floor": "floor",
    "eps_decay_steps": "decay_steps",
    "eps_decay": "kind",
}
_LEARNER = ("steps", "alpha", "gamma", "plan_every", "checkpoint_every", "window", "explore", "plan",
            "rmax_known", "rmax_reward", "ucb_c", "lcb_c", "transfer_weight", "transfer_schedule",
            "optimism_end", "optimism_patience", "gait_rate", "gait_confirm")


def learner_options(fn: F) -> F:
    """Every learning parameter; unset ones keep LearnerConfig's defaults (shown in brackets)."""
    return _apply(
        fn,
        click.option("--steps", type=int, help="total transitions (learning + evaluation) [default: 1500]"),
        click.option("--alpha", type=float, help="learning rate α [0.2]"),
        click.option("--gamma", type=float, help="discount γ [0.9]"),
        click.option("--eps-start", type=float, help="initial ε [1.0]"),
        click.option("--eps-floor", type=float, help="ε floor [0.1]"),
        click.option("--eps-decay-steps", type=int, help="steps from start to floor [300]"),
        click.option(
            "--eps-decay", type=click.Choice(["exponential", "linear"]), help="decay shape [exponential]"
        ),
        click.option(
            "--explore-until", type=int, help="first evaluation step, ε = 0 after it; -1: never [1000]"
        ),
        click.option("--explore", type=click.Choice(["egreedy", "rmax", "ucb"]),
                     help="what an exploratory step (probability ε) does: a random action (the paper's "
                     "ε-greedy), or the best under R-max or UCB (MBIE-EB) optimism on the model [ucb]"),
        click.option("--plan", type=click.Choice(["none", "vi", "sweep"]),
                     help="planning on the empirical model after each step: value iteration, prioritized "
                     "sweeping, or none (the paper's on-line Q-learning) [vi]"),
        click.option("--plan-every", type=int, help="plan every N steps [1]"),
        click.option("--rmax-known", type=int,
                     help="rmax: tries after which a (state, action) pair is known [1]"),
        click.option("--rmax-reward", type=float,
                     help="rmax/ucb: reward per step assumed for an untried pair "
                     "[best seen + span of rewards seen]"),
        click.option("--ucb-c", type=float, help="ucb: bonus c·(reward span)/√n(x,a) [0.5]"),
        click.option("--lcb-c", type=float,
                     help="pessimism to exploit: greedy and frozen evaluation policy planned on "
                     "r̄(x,a) − c·(reward span)/√n(x,a) [0: on the means]; episodic robots (dexter): "
                     "the frozen program ranks by Q(s,a) − c·(largest reward)/√n(s,a) [0.25]"),
        click.option("--transfer-weight", type=float,
                     help="with --model: a transferred observation counts as this many own tries in "
                     "the n(x,a) of the confidence bounds [1]"),
        click.option("--transfer-schedule", type=click.Choice(["continue", "restart"]),
                     help="with --model: the ε decay counts the transferred observations as steps taken "
                     "(continue: a finished source starts this run at the floor), or starts anew "
                     "[continue]"),
        click.option("--optimism-end", type=click.Choice(["decay", "plateau"]),
                     help="rmax/ucb: all-out optimism ends with the ε decay, or once the greedy rate "
                     "on the model stopped rising for --optimism-patience steps [decay]"),
        click.option("--optimism-patience", type=int,
                     help="plateau: steps without a new best greedy rate that end all-out optimism [100]"),
        click.option("--gait-rate", type=float,
                     help="steps_to_gait: the greedy policy's long-run rate on the model that counts "
                     "as found [0.324]"),
        click.option("--gait-confirm", type=float,
                     help="steps_to_gait: the evaluation rate that confirms it [0.30]"),
        click.option("--checkpoint-every", type=int, help="checkpoint interval in steps [100]"),
        click.option("--window", type=int, help="moving-average window in steps [50]"),
    )


def learner_settings(opts: dict[str, Any], seed: int, supervised: bool) -> dict[str, Any]:
    """LearnerConfig fields from the options of :func:`learner_options`."""
    sched = {name: opts[key] for key, name in _SCHEDULE.items() if opts.get(key) is not None}
    if opts.get("explore_until") is not None:
        sched["explore_until"] = None if opts["explore_until"] < 0 else opts["explore_until"]
    data: dict[str, Any] = {"seed": seed, "supervised": supervised, "schedule": sched}
    data.update({k: opts[k] for k in _LEARNER if opts.get(k) is not None})
    return data


def run_options(fn: F) -> F:
    """Where a learning run goes, what it starts from, what it may replace, what it renders."""
    return _apply(
        fn,
        click.option("--out", type=click.Path(file_okay=False), help="run directory (default: runs/learn-…)"),
        click.option("--runs-dir", type=click.Path(file_okay=False), default="runs", show_default=True),
        click.option("--resume", "resume", type=click.Path(file_okay=False),
                     help="continue the run in RUN from its checkpoint"),
        click.option("--model", "model_run", type=click.Path(file_okay=False),
                     help="start from RUN's transition counts (transfer); a --trials RUN: trial i "
                     "from its trial-NN"),
        click.option("--offline/--no-offline", default=True, show_default=True,
                     help="with --model: seed Q by value iteration on the transferred model"),
        click.option("--force", is_flag=True, help="replace an existing run in --out"),
        click.option("--gif-actions", type=int, default=12, show_default=True,
                     help="after learning, render this many actions of the learned gait into gait.gif "
                     "(0: none)"),
    )


def trial_options(fn: F) -> F:
    return _apply(
        fn,
        click.option(
            "--trials",
            type=int,
            default=1,
            show_default=True,
            help="independent trials (seeds SEED, SEED+1, …)",
        ),
        click.option(
            "--jobs", type=int, default=1, show_default=True, help="trials run in parallel processes"
        ),
        click.option(
            "--executor",
            type=click.Choice(["local", "ray"]),
            default="local",
            show_default=True,
            help="where trials run: a local process pool, or Ray tasks (the [cluster] extra; "
            "docs/cluster.md)",
        ),
        click.option(
            "--address",
            help="with --executor ray: the cluster (auto, HOST:PORT, ray://HOST:PORT) [a local Ray]",
        ),
    )


def backend_option(fn: F) -> F:
    return click.option(
        "--backend",
        "backend_kind",
        type=click.Choice(["pybullet", "fake"]),
        default="pybullet",
        show_default=True,
        help="the robot: PyBullet physics, or the fake world (supervisor outcomes, no physics)",
    )(fn)


class SpecPath(click.ParamType):
    """A spec file, or the name of a spec that ships with dedsctl (``quadruped`` -> its quadruped.yaml).

    An existing file always wins; a name that is neither stays a path, so the loader's
    "no such file" is what the user sees.
    """

    name = "spec"

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> Path:
        from dedsctl.packaged import packaged_spec

        path = Path(value)
        if path.exists() or str(value) == "-":
            return path
        return packaged_spec(str(value)) or path
