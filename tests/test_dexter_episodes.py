"""Dexter episodes: the records simulate prints, seeded, and the command's one-line errors."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

pytest.importorskip("pybullet", reason="Dexter episodes run in PyBullet")

from dedsctl.backends.episodes import run_episodes  # noqa: E402
from dedsctl.cli import main  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DEXTER = ROOT / "robots" / "dexter"
STAGE1 = ROOT / "specs" / "dexter-stage1.yaml"


def records(policy: str, seed: int, episodes: int) -> list[dict]:
    return list(
        run_episodes(DEXTER / "robot.yaml", DEXTER / "programs.yaml", STAGE1, policy, episodes, seed, cap=2)
    )


def test_episode_records_and_summary():
    recs = records("random", 3, 2)
    steps = [r for r in recs if "step" in r]
    episodes = [r for r in recs if "achievable" in r and "summary" not in r]
    summary = recs[-1]
    assert summary["summary"] and summary["episodes"] == 2 == len(episodes)
    assert {e["episode"] for e in episodes} == {0, 1}
    for e in episodes:
        assert set(e) >= {"episode", "achievable", "success", "actions", "safety_violations"}
        assert e["actions"] <= 2
        assert e["actions"] == sum(1 for s in steps if s["episode"] == e["episode"])
    for s in steps:
        assert len(s["state"]) == len(s["next_state"]) == 2
        assert set(s["next_state"]) <= set("X-01") and s["chosen_by"] == "random"
        assert s["next_state"][0] != "X" or not s["action"].startswith("saccade")  # own-predicate rule
    assert summary["actions"] == len(steps)
    # the same seed, the same episodes (the first one again)
    again = records("random", 3, 1)
    assert [(s["action"], s["next_state"]) for s in again if "step" in s] == [
        (s["action"], s["next_state"]) for s in steps if s["episode"] == 0
    ]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--robot", "dexter", "--episodes", "1"], "--episodes needs --spec"),
        (
            ["--robot", "quadruped", "--spec", str(ROOT / "specs" / "quadruped.yaml"), "--episodes", "1"],
            "names no programs",
        ),
        (["--robot", "dexter", "--spec", str(STAGE1), "--steps", "1"], "is episodic"),  # not a backend
    ],
)
def test_simulate_episodes_errors_are_one_line(args, message):
    r = CliRunner().invoke(main, ["simulate", *args])
    assert r.exit_code == 2
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and message in lines[0]


def test_simulate_runs_a_stage_end_to_end_with_the_spec_and_its_supervisor():
    import json

    spec = ROOT / "specs" / "dexter-stage3.yaml"
    r = CliRunner().invoke(
        main,
        [
            "simulate",
            "--robot",
            "dexter",
            "--spec",
            str(spec),
            "--policy",
            "program:VisualInspect",
            "--episodes",
            "1",
            "--seed",
            "1",
            "--json",
        ],
    )
    assert r.exit_code == 0, r.output
    recs = [json.loads(line) for line in r.output.splitlines() if line.startswith("{")]
    episode, summary = recs[-2], recs[-1]
    assert summary["summary"] and summary["stage"] == 3 and summary["episodes"] == 1
    assert set(episode) >= {"episode", "achievable", "success", "actions", "safety_violations"}
    assert summary["safety_violations"] == 0
    # seed 1 presents the ball close to the cameras, patch facing them: XX1 at once, no action needed
    assert episode["presentation"] == "close" and episode["success"] and episode["actions"] == 0


def test_unengaged_track_reads_the_presentation_only_before_the_robot_acts():
    """XX1 is the experimenter's doing; a patch centred later by another law (cond) leaves track at X."""
    from dedsctl.backends.programs import load_programs
    from dedsctl.robots.dexter.session import DexterSession
    from dedsctl.robots.dexter.settings import load_settings

    programs = load_programs(DEXTER / "programs.yaml")
    session = DexterSession(load_settings(DEXTER / "robot.yaml"), 3, programs)
    try:
        assert session.reset(1000).mode == "close"  # the seed of the CLI test above: patch centred at once
        preds = programs["VisualInspect"].state
        assert session.observe(preds)["p_track_blue"] == "1"
        session.body.memory.activated.add(("cond", ("saturated",)))  # as the runtime records a cond run
        assert session.observe(preds)["p_track_blue"] == "X"  # same image, but now not track's doing
    finally:
        session.close()
