"""``dedsctl simulate``: execute supervisor-enabled actions on the simulated robot.

Each action is a composite chosen among those the supervisor enables at the
*observed* predicate state (``--no-supervisor``: among all concurrent controllers).
The backend runs it to convergence or timeout and observes the next state from the
physics.  A next state outside the supervisor's states, or a fall of the body, is a
safety violation: printed, counted in the summary, never corrected.  After a fall the
robot is reset (reported as ``reset: true``) so that the run can continue.
"""

from __future__ import annotations

import contextlib
import json
from pathlib import Path

import click

from dedsctl.cli import main
from dedsctl.cli.options import json_option, no_supervisor_option, robot_options, seed_option


@main.command("simulate")
@robot_options()
@click.option(
    "--policy",
    default="random",
    show_default=True,
    help="'random', a JSON policy FILE (or a run's model.json), or gait:NAME (a gait of the robot).",
)
@click.option(
    "--steps", default=20, show_default=True, type=click.IntRange(min=0), help="Actions to execute."
)
@seed_option
@no_supervisor_option("Offer every concurrent controller, not only enabled ones.")
@json_option("One JSON object per transition.")
@click.option("--gui", is_flag=True, help="Open the PyBullet window.")
@click.option(
    "--gif",
    "gif_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Render the run headless (TinyRenderer) to an animated GIF.",
)
@click.option("--force", is_flag=True, help="Overwrite an existing --gif file.")
@click.option(
    "--episodes",
    type=click.IntRange(min=1),
    default=None,
    help="Episodic robots (dexter): run N episodes of the --spec stage (--policy program:NAME or random).",
)
def simulate(
    robot: str,
    spec: str | None,
    policy: str,
    steps: int,
    seed: int,
    no_supervisor: bool,
    as_json: bool,
    gui: bool,
    gif_path: Path | None,
    force: bool,
    episodes: int | None,
) -> None:
    """Run actions on the simulated robot and print each transition."""
    from dedsctl.fileio import atomic_write_with, check_new

    if gif_path is not None:
        check_new([gif_path], force)  # before any work: exists without --force, or cannot be written
    if episodes is not None:
        from dedsctl.backends.episodes import simulate_episodes

        simulate_episodes(robot, spec, policy, episodes, seed, as_json, click.echo)
        return
    from dedsctl.backends.gaits import load_gait
    from dedsctl.backends.pybullet import make_backend
    from dedsctl.backends.robots import resolve_spec
    from dedsctl.backends.rollout import Chooser, Tally, rollout
    from dedsctl.spec import load_spec
    from dedsctl.synthesis import synthesize

    spec_obj = load_spec(resolve_spec(robot, spec))
    table = None
    if policy.startswith("gait:"):
        table = {k: [v] for k, v in load_gait(policy[5:], robot).policy().items()}
    sup = synthesize(spec_obj)
    if table is None and policy != "random":
        from dedsctl.learning.policyfile import load_policy

        table = load_policy(Path(policy), sup.predicates, lambda a: sup.basis.find(a).name)
    be = make_backend(robot, spec_obj, seed=seed, gui=gui)
    recorder = None
    tally = Tally()
    with contextlib.ExitStack() as stack:
        stack.callback(be.close)
        if gif_path is not None:
            from dedsctl.backends.pybullet.render import GifRecorder

            recorder = GifRecorder(be.world)
            stack.enter_context(be.observing(recorder))
        for t in rollout(
            be, sup, steps, Chooser(table, seed), seed, supervised=not no_supervisor, tally=tally
        ):
            if as_json:
                click.echo(json.dumps(t.row()))
            else:
                r = t.result
                flag = "  SAFETY VIOLATION" + (" (fall)" if r.fell else "") if t.judgement.violation else ""
                click.echo(
                    f"{t.step:4d} {r.state} --[{r.action}]--> {r.next_state}  dyaw {r.yaw_change:+.3f} rad"
                    f"  h {r.body_height:.3f} m  {r.sim_steps} steps{flag}"
                )
        summary = {
            "summary": True,
            "steps": steps,
            "safety_violations": tally.violations,
            "falls": tally.falls,
            "resets": tally.resets,
            "total_yaw": round(tally.total_yaw, 5),
            "supervised": not no_supervisor,
        }
        if as_json:
            click.echo(json.dumps(summary))
        else:
            click.echo(
                f"{steps} actions, {tally.violations} safety violations ({tally.falls} falls), "
                f"total yaw {tally.total_yaw:+.3f} rad, supervisor {'off' if no_supervisor else 'on'}"
            )
        if recorder is not None and gif_path is not None and recorder.frames:
            atomic_write_with(gif_path, recorder.save, ".gif")
