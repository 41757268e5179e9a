"""The curriculum file (strict schema, positioned errors), the curriculum run (stand-in train, no physics),
and the CLI's one-line refusals."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner
from dexter_fake import install_stand_in

pytest.importorskip("pybullet", reason="the Dexter stage code imports the PyBullet session")

from dedsctl.cli import main  # noqa: E402
from dedsctl.errors import UserError  # noqa: E402
from dedsctl.learning import curriculum as cur  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "robots" / "dexter" / "curriculum.yaml"
SPECS = ROOT / "specs"

GOOD = f"""\
robot: dexter
evaluation: {{episodes: 3}}
stages:
  - name: SaccadeTrack
    spec: {SPECS / 'dexter-stage1.yaml'}
    episodes: 4
"""


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "curriculum.yaml"
    p.write_text(text)
    return p


def test_the_shipped_curriculum_lists_the_papers_three_stages():
    c = cur.load_curriculum(SHIPPED)
    assert [s.name for s in c.stages] == ["SaccadeTrack", "ReachGrab", "VisualInspect"]
    assert [s.programs for s in c.stages] == [(), ("SaccadeTrack",), ("ReachGrab",)]
    assert all(s.task == "mmi" and s.episodes == 25 for s in c.stages) and c.eval_episodes == 50
    # the paper's ε = 0.2 everywhere; stages 2 and 3 draw an ε step among the least-tried actions
    least = {"epsilon_draw": "least-tried"}
    assert [s.learning for s in c.stages] == [{}, least, least]


@pytest.mark.parametrize(
    ("text", "where", "message"),
    [
        (GOOD.replace("    episodes: 4", "    episods: 4"), ":6:5", "unknown key 'episods'"),
        (GOOD.replace("episodes: 4", "episodes: '4'"), ":6:", "episodes"),
        (GOOD.replace("episodes: 4", "episodes: 0"), ":6:", "greater than or equal to 1"),
        (GOOD.replace("episodes: 4", "episodes: 4.5"), ":6:", "episodes"),
        (GOOD.replace("robot: dexter\n", ""), "", "missing key 'robot'"),
        (GOOD + "    task: turn-ccw\n", ":7:", "task"),
        (GOOD + "    programs: [ReachGrab]\n", ":7:16", "not learned by an earlier stage"),
        (GOOD.replace("name: SaccadeTrack", "name: ReachGrab"), ":4:", "learns program 'SaccadeTrack'"),
        (GOOD.replace("dexter-stage1.yaml", "nope.yaml"), ":5:", "not found"),
        (GOOD + GOOD.split("stages:\n")[1], ":7:", "appears twice"),
        (GOOD.replace("robot: dexter", "robot: quadruped"), ":1:", "no programs.yaml"),
        ("- just a list\n", ":1:1", "a curriculum is a mapping"),
        ("robot: dexter\nstages: []\n", ":2:", "stages"),
        (GOOD + "    learning: {epsilon_drw: least-tried}\n", ":7:16", "unknown key 'epsilon_drw'"),
        (GOOD + "    learning:\n      epsilon_draw: most-tried\n", ":8:21", "epsilon_draw is one of uniform"),
        (GOOD + "    learning:\n      gamma: 1.5\n", ":8:14", "gamma must be a number in [0, 1]"),
        (GOOD + "    learning:\n      untried_goal: 'yes'\n", ":8:21", "valid boolean"),
        (GOOD + "    learning:\n      episodes: 3\n", ":8:7", "unknown key 'episodes'"),  # the stage's key
        (GOOD + "    learning: least-tried\n", ":7:15", "stages.0.learning: should be a mapping"),
    ],
)
def test_hostile_curricula_are_one_positioned_line(tmp_path, text, where, message):
    p = write(tmp_path, text)
    with pytest.raises(UserError) as err:
        cur.load_curriculum(p)
    line = str(err.value)
    assert "\n" not in line and message in line
    assert line.startswith(str(p) + where), line


def test_the_cli_refuses_a_bad_curriculum_in_one_line_exit_2(tmp_path):
    p = write(tmp_path, GOOD.replace("episodes: 4", "episodes: many"))
    r = CliRunner().invoke(main, ["curriculum", str(p), "--out", str(tmp_path / "out")])
    assert r.exit_code == 2 and r.output.count("\n") == 1 and str(p) in r.output
    assert not (tmp_path / "out").exists()


def test_the_replay_option_offers_what_the_learner_knows():
    from dedsctl.cli.options import (
        EPSILON_DRAW_CHOICES,
        EPSILON_DRAW_DEFAULT,
        PRESENTATION_CHOICES,
        PRESENTATION_DEFAULT,
        REPLAY_CHOICES,
        REPLAY_DEFAULT,
    )
    from dedsctl.learning.episodic import EPSILON_DRAWS, PRESENTATIONS, REPLAYS, EpisodicSettings

    assert REPLAYS == REPLAY_CHOICES and EpisodicSettings().replay == REPLAY_DEFAULT
    assert PRESENTATIONS == PRESENTATION_CHOICES
    assert EpisodicSettings().presentations == PRESENTATION_DEFAULT
    assert EPSILON_DRAWS == EPSILON_DRAW_CHOICES and EpisodicSettings().epsilon_draw == EPSILON_DRAW_DEFAULT


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--robot", "dexter", "--task", "turn-ccw", "--spec", str(SPECS / "dexter-stage1.yaml")],
         "learns in episodes"),
        (["--robot", "quadruped", "--task", "mmi"], "needs an episodic robot"),
        (["--robot", "dexter", "--task", "mmi"], "needs --spec"),
        (["--robot", "dexter", "--spec", str(SPECS / "dexter-stage2.yaml"), "--program", "SaccadeTrack"],
         "NAME=RUN"),
        (["--robot", "dexter", "--spec", str(SPECS / "dexter-stage1.yaml"), "--trials", "2"],
         "dedsctl curriculum"),
        (["--robot", "quadruped", "--episodes", "3"], "for episodic robots"),
        (["--robot", "quadruped", "--replay", "model"], "for episodic robots"),
        (["--robot", "quadruped", "--no-untried-goal"], "for episodic robots"),
        (["--robot", "quadruped", "--skip-stayed"], "for episodic robots"),
        (["--robot", "quadruped", "--epsilon-draw", "least-tried"], "for episodic robots"),
        (["--robot", "quadruped", "--presentations", "independent"], "for episodic robots"),
        (["--robot", "dexter", "--spec", str(SPECS / "dexter-stage1.yaml"), "--lcb-c", "-0.5"],
         "lcb_c must be a number ≥ 0"),
        (["--robot", "dexter", "--spec", str(SPECS / "dexter-stage1.yaml"), "--lcb-c", "nan"],
         "lcb_c must be a number ≥ 0"),
    ],
)
def test_learn_refuses_what_a_robot_cannot_supply_in_one_line(args, message, tmp_path):
    r = CliRunner().invoke(main, ["learn", *args, "--out", str(tmp_path / "run")])
    assert r.exit_code == 2, r.output
    assert r.output.count("\n") == 1 and message in r.output, r.output
    assert not (tmp_path / "run").exists()


@pytest.fixture
def stand_in(monkeypatch):
    return install_stand_in(monkeypatch)


def test_a_curriculum_runs_its_stages_in_order_and_writes_the_table(stand_in, tmp_path):
    p = write(tmp_path, GOOD)
    out = tmp_path / "cur"
    res = cur.run_curriculum(str(p), out, seed=3, n_trials=1, jobs=1, episodes=2, force=False,
                             figures=False)
    run = out / "stage-1-SaccadeTrack"
    m = json.loads((run / "metrics.json").read_text())
    assert m["episodes"] == 2 and m["greedy_eval"]["episodes"] == 3
    summary = json.loads((out / "summary.json").read_text())
    assert summary["aggregate"][0]["greedy_success"]["mean"] == m["greedy_eval"]["success_rate"]
    assert (out / "table.md").read_text().startswith("| stage | trial |")
    assert "mean ± std" in res.table
    assert json.loads((out / ".dedsctl-run").read_text())["kind"] == "curriculum"
    with pytest.raises(UserError, match="already holds a curriculum"):
        cur.run_curriculum(str(p), out, 3, 1, 1, 2, False, figures=False)
    cur.run_curriculum(str(p), out, 3, 1, 1, 2, True, figures=False)  # --force replaces it
    with pytest.raises(UserError, match="not a curriculum directory"):
        cur.run_curriculum(str(p), run, 3, 1, 1, 2, True, figures=False)  # a run is not a curriculum
    assert json.loads((run / "config.json").read_text())["learning"]["replay"] == "experience"
    assert json.loads((run / "config.json").read_text())["learning"]["untried_first"] is False
    assert json.loads((run / "config.json").read_text())["learning"]["untried_goal"] is True
    assert json.loads((run / "config.json").read_text())["learning"]["lcb_c"] == 0.25
    assert json.loads((run / "config.json").read_text())["learning"]["skip_stayed"] is False
    assert json.loads((run / "config.json").read_text())["learning"]["presentations"] == "stratified"
    assert json.loads((run / "config.json").read_text())["learning"]["epsilon_draw"] == "uniform"
    cur.run_curriculum(str(p), out, 3, 1, 1, 2, True, figures=False, replay="none",  # every stage's
                       untried_first=True, untried_goal=False, lcb_c=0.0, presentations="independent",
                       skip_stayed=False, epsilon_draw="least-tried")
    assert json.loads((run / "config.json").read_text())["learning"]["epsilon_draw"] == "least-tried"
    assert json.loads((out / "config.json").read_text())["epsilon_draw"] == "least-tried"
    assert json.loads((run / "config.json").read_text())["learning"]["presentations"] == "independent"
    assert json.loads((out / "config.json").read_text())["presentations"] == "independent"
    assert json.loads((out / "config.json").read_text())["replay"] == "none"
    assert json.loads((run / "config.json").read_text())["learning"]["replay"] == "none"
    assert json.loads((run / "config.json").read_text())["learning"]["untried_first"] is True
    assert json.loads((run / "config.json").read_text())["learning"]["untried_goal"] is False
    assert json.loads((out / "config.json").read_text())["untried_goal"] is False
    assert json.loads((run / "config.json").read_text())["learning"]["lcb_c"] == 0.0
    assert json.loads((out / "config.json").read_text())["lcb_c"] == 0.0
    assert json.loads((run / "config.json").read_text())["learning"]["skip_stayed"] is False
    assert json.loads((out / "config.json").read_text())["skip_stayed"] is False


def test_trials_go_through_the_local_executor(stand_in, tmp_path, monkeypatch):
    from dedsctl.learning import trials

    seen = []

    class Serial(trials.LocalExecutor):
        def run(self, queued, on_done):  # the executor's seam, in this process (the stand-in is patched here)
            seen.append((self.jobs, self.worker))
            outs = [self.worker(t) for t in queued]
            for o in outs:
                on_done(o)
            return outs

    monkeypatch.setattr(trials, "LocalExecutor", Serial)
    out = tmp_path / "cur"
    res = cur.run_curriculum(str(write(tmp_path, GOOD)), out, 0, 2, 2, 2, False, figures=False)
    assert seen == [(2, cur.run_local)]
    assert [o.seed for o in res.outcomes] == [0, 1] and all(o.error is None for o in res.outcomes)
    for i in (0, 1):
        assert (out / f"trial-{i:02d}" / "stage-1-SaccadeTrack" / "metrics.json").is_file()
    assert res.aggregate[0]["trials"] == 2



def test_a_stage_gives_its_own_learning_settings_and_the_command_line_overrides_them(tmp_path, monkeypatch):
    """curriculum.yaml's ``learning:`` reaches its stage only; an option given on the command line wins."""
    two = GOOD + f"""\
    learning:
      epsilon_draw: least-tried
      replay: backward
  - name: ReachGrab
    spec: {SPECS / 'dexter-stage2.yaml'}
    episodes: 4
    programs: [SaccadeTrack]
"""
    p = write(tmp_path, two)
    assert [s.learning for s in cur.load_curriculum(p).stages] == [
        {"epsilon_draw": "least-tried", "replay": "backward"}, {}]
    given: list[dict] = []
    monkeypatch.setattr(cur, "run_stage", lambda cfg, progress: given.append(cfg.learning) or {})
    monkeypatch.setattr(cur, "table_row", lambda m, st: {})
    cur.run_curriculum_trial(cur.CurriculumTrial(0, 3, str(tmp_path / "t"), str(p)))
    assert given == [{"epsilon_draw": "least-tried", "replay": "backward"}, {}]
    given.clear()
    cur.run_curriculum_trial(cur.CurriculumTrial(0, 3, str(tmp_path / "t"), str(p), epsilon_draw="uniform"))
    assert given == [{"epsilon_draw": "uniform", "replay": "backward"}, {"epsilon_draw": "uniform"}]


def test_a_stages_learning_settings_reach_its_run_and_the_curriculums_config(stand_in, tmp_path):
    p = write(tmp_path, GOOD + "    learning: {epsilon_draw: least-tried, cap: 7}\n")
    out = tmp_path / "cur"
    cur.run_curriculum(str(p), out, 3, 1, 1, 2, False, figures=False)
    learned = json.loads((out / "stage-1-SaccadeTrack" / "config.json").read_text())["learning"]
    assert (learned["epsilon_draw"], learned["cap"], learned["replay"]) == ("least-tried", 7, "experience")
    stages = json.loads((out / "config.json").read_text())["stages"]
    assert stages[0]["learning"] == {"epsilon_draw": "least-tried", "cap": 7}


def test_a_curriculum_with_a_failed_trial_exits_1_and_keeps_the_others(stand_in, tmp_path, monkeypatch):
    real = cur.run_stage

    def run_stage(cfg, progress):
        if cfg.seed == 1:
            raise RuntimeError("the simulator lost its contact solver")
        return real(cfg, progress)

    monkeypatch.setattr(cur, "run_stage", run_stage)
    out = tmp_path / "cur"
    args = ["--out", str(out), "--trials", "2", "--jobs", "1", "--episodes", "2", "--no-figures", "-q"]
    r = CliRunner().invoke(main, ["curriculum", str(write(tmp_path, GOOD)), *args])
    assert r.exit_code == 1, r.output
    assert r.stderr.strip().splitlines()[-1] == (
        f"dedsctl: 1 of 2 trials failed (their errors: {out / 'summary.json'})")
    rows = json.loads((out / "summary.json").read_text())["rows"]
    assert rows[0]["error"] is None and rows[0]["stages"][0]["name"] == "SaccadeTrack"
    assert rows[1]["error"] == "RuntimeError: the simulator lost its contact solver"
