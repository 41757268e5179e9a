"""``dedsctl curriculum``: learn the stages of a curriculum in order, each using the programs before it.

    dedsctl curriculum robots/dexter/curriculum.yaml --out DIR [--seed S] [--trials K] [--jobs J]
                       [--episodes N] [--eval-episodes N] [--no-figures] [--force] [--lcb-c C]
                       [--presentations stratified|independent] [--epsilon-draw uniform|least-tried]

stdout carries the stages x trials table and then the directory; progress goes to stderr.
The work is :mod:`dedsctl.learning.curriculum`'s.
"""

from __future__ import annotations

import json
from typing import Any

import click

from dedsctl.cli import exit_if_failed, main
from dedsctl.cli.options import (
    epsilon_draw_option,
    frozen_lcb_option,
    json_option,
    presentations_option,
    replay_option,
    seed_option,
    skip_stayed_option,
    untried_first_option,
    untried_goal_option,
)
from dedsctl.errors import UserError


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity mask where the platform has one)."""
    import os

    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


@main.command("curriculum")
@click.argument("curriculum_file", type=click.Path(dir_okay=False))
@click.option("--out", required=True, type=click.Path(file_okay=False), help="the curriculum's directory")
@seed_option
@click.option("--trials", type=int, default=1, show_default=True, help="independent trials (seeds S, S+1, …)")
@click.option("--jobs", type=int, default=None,
              help="processes: over the trials, or over one trial's evaluation episodes [the usable CPUs]")
@click.option("--episodes", type=click.IntRange(min=1), help="training episodes of every stage [the file's]")
@click.option("--eval-episodes", type=click.IntRange(min=1),
              help="achievable evaluation episodes per policy and stage [the file's, 50]")
@click.option("--figures/--no-figures", default=True, show_default=True,
              help="render each stage's camera snapshot and greedy GIF")
@click.option("--force", is_flag=True, help="replace an earlier curriculum in --out")
@click.option("--quiet", "-q", is_flag=True, help="no progress lines")
@replay_option
@presentations_option
@untried_first_option
@untried_goal_option
@skip_stayed_option
@epsilon_draw_option
@frozen_lcb_option
@json_option("print the summary as one JSON object instead of the table")
def curriculum(**opts: Any) -> None:
    """Run a curriculum's stages in order (robots/dexter/curriculum.yaml); print the table."""
    from dedsctl.learning.curriculum import run_curriculum
    from dedsctl.outdir import check_claim

    if opts["jobs"] is None:
        opts["jobs"] = usable_cpus()
    if opts["trials"] < 1 or opts["jobs"] < 1:
        raise UserError("--trials and --jobs must be at least 1")
    check_claim(opts["out"], "curriculum", opts["force"])
    quiet = opts["quiet"]

    def progress(s: str) -> None:
        if not quiet:
            click.echo(s, err=True)

    def on_done(o: Any) -> None:
        if not quiet:
            click.echo(f"trial {o.index} (seed {o.seed}) done: {o.error or 'ok'}", err=True)

    res = run_curriculum(opts["curriculum_file"], opts["out"], opts["seed"], opts["trials"], opts["jobs"],
                         opts["episodes"], opts["force"], opts["eval_episodes"], opts["figures"],
                         progress, on_done, replay=opts["replay"],
                         untried_first=opts["untried_first"], untried_goal=opts["untried_goal"],
                         lcb_c=opts["lcb_c"], presentations=opts["presentations"],
                         skip_stayed=opts["skip_stayed"], epsilon_draw=opts["epsilon_draw"])
    if opts["as_json"]:
        click.echo(json.dumps({"run": str(res.parent), "aggregate": res.aggregate,
                               "wall_seconds": res.wall_seconds}))
    else:
        click.echo(res.table)
        click.echo(f"{opts['trials']} trial(s) in {res.wall_seconds:.1f} s with {opts['jobs']} job(s)",
                   err=True)
        click.echo(str(res.parent))
    exit_if_failed([o.error for o in res.outcomes], res.parent / "summary.json")
