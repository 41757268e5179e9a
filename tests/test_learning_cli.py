"""``dedsctl learn`` end to end on the toy fake backend (the factory seams are replaced)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner
from learning_fake import ToyBackend, ToySupervisor

import dedsctl.learning.trials as cli_learn
from dedsctl.cli import main

FAST = ["--steps", "200", "--eps-decay-steps", "80", "--explore-until", "150", "--checkpoint-every", "50"]


@pytest.fixture
def toy(monkeypatch, tmp_path):
    spec = tmp_path / "toy.yaml"
    spec.write_text("name: toy\n")
    made = []

    def backend(robot, spec_path, supervisor, seed):
        b = ToyBackend(seed)
        made.append(b)
        return b

    monkeypatch.setattr(cli_learn, "load_supervisor", lambda p: ToySupervisor())
    monkeypatch.setattr(cli_learn, "make_backend", backend)
    return {"spec": spec, "backends": made}


def _learn(*args: str):
    return CliRunner().invoke(main, ["learn", *args], catch_exceptions=False)


def test_learn_prints_run_dir_and_writes_files(toy, tmp_path):
    out = tmp_path / "run"
    r = _learn("--robot", "quadruped", "--spec", str(toy["spec"]), "--out", str(out), *FAST)
    assert r.exit_code == 0, r.output
    assert r.stdout.strip() == str(out)
    assert "step 200/200" in r.stderr and "rad/step" in r.stderr and "ε=" in r.stderr
    for f in (
        "config.json",
        "model.json",
        "metrics.json",
        "learning_curve.png",
        "policy.svg",
        "checkpoint.json",
    ):
        assert (out / f).is_file(), f
    assert toy["backends"][0].closed
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["robot"] == "quadruped" and cfg["learner"]["steps"] == 200
    assert cfg["robot_description"]["sha256"] and cfg["robot_description"]["model_sha256"]
    # never overwritten without --force; --force replaces
    r = CliRunner().invoke(
        main, ["learn", "--robot", "quadruped", "--spec", str(toy["spec"]), "--out", str(out), *FAST]
    )
    assert r.exit_code == 2 and "--force" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    r = _learn(
        "--robot",
        "quadruped",
        "--spec",
        str(toy["spec"]),
        "--out",
        str(out),
        "--force",
        "--json",
        "-q",
        *FAST,
    )
    assert r.exit_code == 0 and json.loads(r.stdout)["summary"]["steps"] == 200


def test_resume_extends_and_refuses_changed_spec(toy, tmp_path):
    out = tmp_path / "run"
    assert (
        _learn("--robot", "quadruped", "--spec", str(toy["spec"]), "--out", str(out), "-q", *FAST).exit_code
        == 0
    )
    r = _learn("--resume", str(out), "--steps", "260", "-q")
    assert r.exit_code == 0 and r.stdout.strip() == str(out)
    m = json.loads((out / "metrics.json").read_text())
    assert m["summary"]["steps"] == 260 and m["summary"]["resumes"] == [200]
    cfg = json.loads((out / "config.json").read_text())
    cfg["robot_description"]["sha256"] = "0" * 64  # as if robot.yaml had been edited since
    (out / "config.json").write_text(json.dumps(cfg))
    r = CliRunner().invoke(main, ["learn", "--resume", str(out), "--steps", "300"])
    assert r.exit_code == 2 and "robot description or model of 'quadruped' changed" in r.stderr
    cfg["robot_description"] = None
    (out / "config.json").write_text(json.dumps(cfg))
    toy["spec"].write_text("name: toy\ndescription: edited\n")
    r = CliRunner().invoke(main, ["learn", "--resume", str(out), "--steps", "300"])
    assert r.exit_code == 2
    assert f"the spec {toy['spec'].resolve()} changed since the run started" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_ctrl_c_keeps_a_checkpoint_and_resume_finishes(monkeypatch, toy, tmp_path):
    monkeypatch.setattr(cli_learn, "make_backend", lambda *a: ToyBackend(0, fail_at=77))
    out = tmp_path / "run"
    r = CliRunner().invoke(
        main, ["learn", "--robot", "quadruped", "--spec", str(toy["spec"]), "--out", str(out), "-q", *FAST]
    )
    assert r.exit_code == 130
    assert "interrupted at step 76" in r.stderr and f"--resume {out}" in r.stderr
    assert json.loads((out / "checkpoint.json").read_text())["step_index"] == 76
    monkeypatch.setattr(cli_learn, "make_backend", lambda *a: ToyBackend(0))
    r = _learn("--resume", str(out), "-q")
    assert r.exit_code == 0
    assert json.loads((out / "metrics.json").read_text())["summary"]["steps"] == 200


def test_bad_input_one_line_exit_2(toy, tmp_path):
    cases = [
        (["--robot", "nosuchbot"], "unknown robot 'nosuchbot'"),
        (["--robot", "quadruped", "--spec", str(toy["spec"]), "--task", "walk"], "unknown task 'walk'"),
        (["--robot", "quadruped", "--spec", str(tmp_path / "missing.yaml")], "does not exist"),
        (
            ["--robot", "quadruped", "--spec", str(toy["spec"]), "--alpha", "3"],
            "invalid learning option alpha",
        ),
        (
            ["--robot", "quadruped", "--spec", str(toy["spec"]), "--model", str(tmp_path)],
            "not a learning run",
        ),
        (["--resume", str(tmp_path / "nope")], "not a run directory"),
        ([], "--robot is required"),
    ]
    for args, msg in cases:
        r = CliRunner().invoke(main, ["learn", *args, "--out", str(tmp_path / "o"), "-q"])
        assert r.exit_code == 2, (args, r.output)
        assert msg in r.stderr and len(r.stderr.strip().splitlines()) == 1, (args, r.stderr)
        assert "Traceback" not in r.output


def test_transfer_from_cli(toy, tmp_path):
    src = tmp_path / "ccw"
    assert (
        _learn("--robot", "quadruped", "--spec", str(toy["spec"]), "--out", str(src), "-q", *FAST).exit_code
        == 0
    )
    dst = tmp_path / "cw"
    r = _learn("--robot", "quadruped", "--spec", str(toy["spec"]), "--out", str(dst), "--task", "turn-cw",
               "--model", str(src), "-q", *FAST)
    assert r.exit_code == 0
    t = json.loads((dst / "config.json").read_text())["transfer"]
    assert t["offline"] and t["run"] == str(src)
    assert json.loads((dst / "metrics.json").read_text())["summary"]["eval_yaw_per_step"] < -0.25


def test_trials_in_parallel_print_a_table(toy, tmp_path):
    out = tmp_path / "trials"
    r = _learn("--robot", "quadruped", "--spec", str(toy["spec"]), "--out", str(out), "--trials", "3",
               "--jobs", "2", *FAST)
    assert r.exit_code == 0, r.output
    lines = r.stdout.strip().splitlines()
    assert lines[-1] == str(out)
    assert "eval rad/step" in lines[0] and "mean±std" in r.stdout
    assert sum(1 for ln in lines if ln.strip()[:1].isdigit()) == 3
    agg = json.loads((out / "trials.json").read_text())
    assert agg["trials"] == 3 and agg["aggregate"]["eval_rad_per_step"]["mean"] == pytest.approx(
        0.36, abs=0.08
    )
    assert agg["aggregate"]["safety_violations"]["mean"] == 0
    for i in range(3):
        assert (out / f"trial-{i:02d}" / "policy.svg").is_file()
    assert Path(agg["rows"][1]["run"]).name == "trial-01" and agg["rows"][1]["seed"] == 1
    # the method is in the table and in each trial's config; steps_to_gait is a column
    assert "method" in lines[0] and "steps to gait" in lines[0] and "ucb+vi" in lines[2]
    assert agg["aggregate"]["steps_to_gait"]["n"] == 3


def test_explore_and_plan_options_are_recorded_and_shown(toy, tmp_path):
    out = tmp_path / "trials"
    r = _learn("--robot", "quadruped", "--spec", str(toy["spec"]), "--out", str(out), "--trials", "2",
               "--explore", "egreedy", "--plan", "none", "-q", *FAST)
    assert r.exit_code == 0, r.output
    assert "egreedy+none" in r.stdout
    cfg = json.loads((out / "trial-00" / "config.json").read_text())["learner"]
    assert cfg["explore"] == "egreedy" and cfg["plan"] == "none"
    r = _learn("--robot", "quadruped", "--spec", str(toy["spec"]), "--out", str(tmp_path / "x"),
               "--explore", "rmax", "--plan", "none", *FAST)
    assert r.exit_code == 2 and "plan=vi or sweep" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_transfer_from_a_trials_run_pairs_trial_i_with_its_trial_nn(toy, tmp_path):
    src = tmp_path / "ccw"
    assert _learn("--robot", "quadruped", "--spec", str(toy["spec"]), "--out", str(src), "--trials", "2",
                  "--jobs", "1", "-q", *FAST).exit_code == 0
    dst = tmp_path / "cw"
    r = _learn("--robot", "quadruped", "--spec", str(toy["spec"]), "--out", str(dst), "--task", "turn-cw",
               "--trials", "2", "--jobs", "1", "--model", str(src), "-q", *FAST)
    assert r.exit_code == 0, r.output
    for i in range(2):
        t = json.loads((dst / f"trial-{i:02d}" / "config.json").read_text())["transfer"]
        assert t["run"] == str(src / f"trial-{i:02d}")
    # more trials than the source has, or one run from a set of trials: one line, exit 2
    for extra, msg in ((["--trials", "3", "--jobs", "1"], "trial trial-02 is missing"),
                       ([], "a --trials run; name one of its trial-NN runs")):
        r = CliRunner().invoke(main, ["learn", "--robot", "quadruped", "--spec", str(toy["spec"]), "--out",
                                      str(tmp_path / "o"), "--task", "turn-cw", "--model", str(src), "-q",
                                      *extra, *FAST])
        assert r.exit_code == 2 and msg in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.output


def test_trials_with_a_failed_one_exit_1_after_writing_every_row(toy, tmp_path, monkeypatch):
    """A failed trial is a row of trials.json and of the table, and the command's status says so."""
    def backend(robot, spec_path, supervisor, seed):
        if seed == 1:
            raise RuntimeError("the simulator lost its contact solver")
        return ToyBackend(seed)

    monkeypatch.setattr(cli_learn, "make_backend", backend)
    out = tmp_path / "set"
    r = _learn("--robot", "quadruped", "--spec", str(toy["spec"]), "--out", str(out), "--trials", "2",
               "--jobs", "1", "-q", *FAST)
    assert r.exit_code == 1, r.output
    assert r.stderr.strip().splitlines()[-1] == (
        f"dedsctl: 1 of 2 trials failed (their errors: {out / 'trials.json'})")
    rows = json.loads((out / "trials.json").read_text())["rows"]
    assert rows[0]["error"] is None
    assert rows[1]["error"] == "RuntimeError: the simulator lost its contact solver"
    assert "failed: RuntimeError" in r.stdout and r.stdout.strip().splitlines()[-1] == str(out)
