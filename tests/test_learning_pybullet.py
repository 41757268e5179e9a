"""On-line learning runs in PyBullet: a short one writes every run file; the README's main job (1500
transitions, seed 0) learns the ccw turn.

The short run (300 transitions, planning on the empirical model every 20 steps) checks the pipeline,
not the learning: on a fresh environment of 2026-12-24 its frozen policy turned in 1 of seeds 0–2 (seed
0: 0.008 rad/step; it turned at main f185f57 in the environment before), so 300 transitions are too few
to assert the turn.  The turn is asserted on the main job's run, about 2.5 minutes on the 2-core machine
(0.39 rad/step measured).  Both skip when pybullet is absent.
"""

from __future__ import annotations

import json

import pytest

pytest.importorskip("pybullet")

from click.testing import CliRunner  # noqa: E402

from dedsctl.cli import main  # noqa: E402


def test_short_pybullet_run_writes_every_file_and_stays_safe(tmp_path, quadruped_path):
    out = tmp_path / "run"
    args = [
        "learn",
        "--robot",
        "quadruped",
        "--spec",
        str(quadruped_path),
        "--out",
        str(out),
        "-q",
        "--steps",
        "300",
        "--eps-decay-steps",
        "120",
        "--explore-until",
        "240",
        "--checkpoint-every",
        "100",
        "--gif-actions",
        "4",
        "--seed",
        "0",
        "--plan-every",
        "20",
    ]
    r = CliRunner().invoke(main, args, catch_exceptions=False)
    assert r.exit_code == 0, r.output
    assert r.stdout.strip() == str(out)
    for f in ("config.json", "checkpoint.json", "model.json", "metrics.json", "learning_curve.png",
              "policy.svg", "policy.dot", "gait.gif"):
        assert (out / f).is_file() and (out / f).stat().st_size > 0, f
    s = json.loads((out / "metrics.json").read_text())["summary"]
    assert s["steps"] == 300 and s["evaluation_steps"] == 60
    assert s["safety_violations"] == 0


def test_the_main_job_learns_to_turn_ccw(tmp_path, quadruped_path):
    """run.sh main's learning run: 1500 transitions, seed 0, the defaults."""
    out = tmp_path / "learn"
    args = ["learn", "--robot", "quadruped", "--spec", str(quadruped_path), "--task", "turn-ccw",
            "--steps", "1500", "--seed", "0", "--out", str(out), "-q"]
    r = CliRunner().invoke(main, args, catch_exceptions=False)
    assert r.exit_code == 0, r.output
    s = json.loads((out / "metrics.json").read_text())["summary"]
    assert s["steps"] == 1500 and s["safety_violations"] == 0
    # the greedy (frozen) policy turns counter-clockwise, measured in physics and on the learnt model
    assert s["eval_yaw_per_step"] > 0.1
    assert s["policy_rad_per_step_on_model"] > 0.1
