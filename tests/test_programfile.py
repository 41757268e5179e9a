"""program.json: a learned stage's frozen greedy policy round-trips into the session's Program, runs as the
reference programs do, and hostile files are refused in one positioned line."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace as NS

import pytest

from dedsctl.backends.programs import load_programs
from dedsctl.backends.session import EpisodicSession
from dedsctl.errors import UserError
from dedsctl.learning.episodic import load_stage, repeatable
from dedsctl.learning.programfile import (
    read_outcome,
    read_program,
    resolve_program_arg,
    write_program,
)

ROOT = Path(__file__).resolve().parents[1]
PROGRAMS = ROOT / "robots" / "dexter" / "programs.yaml"
TRACK, SACCADE = "track(motion)->head", "saccade(head)->head"


@pytest.fixture(scope="module")
def stage1():
    return load_stage(ROOT / "specs" / "dexter-stage1.yaml", load_programs(PROGRAMS), PROGRAMS)


def result(greedy):
    return NS(greedy=greedy, goal_outcomes={"-": 14, "0": 0, "1": 11})


def test_round_trip(tmp_path, stage1):
    greedy = {"XX": TRACK, "X-": SACCADE, "1-": f"{SACCADE} ◁ {TRACK}", "10": TRACK}
    (tmp_path / "run").mkdir()
    path = write_program(tmp_path / "run" / "program.json", stage1, result(greedy))
    data = json.loads(path.read_text())
    assert data["name"] == "SaccadeTrack" and data["goal"] == "p_track" and data["version"] == 1
    assert data["features"] == {"motion": "saturated"}  # the reference program's rebinding
    assert data["outcome"] == {"-": 14, "0": 0, "1": 11} and not Path(data["spec"]).is_absolute()
    prog = read_program(path)
    assert prog.name == "SaccadeTrack" and prog.goal == "p_track" and prog.cap == 20
    assert [b.name for b in prog.state] == ["p_saccade", "p_track"]
    assert Path(prog.spec) == (ROOT / "specs" / "dexter-stage1.yaml").resolve()
    assert prog.actions == stage1.actions
    for code, action in greedy.items():
        assert prog.choose({"p_saccade": code[0], "p_track": code[1]}) == action
    assert prog.choose({"p_saccade": "0", "p_track": "1"}) is None  # the goal: stop
    assert prog.choose({"p_saccade": "1", "p_track": "X"}) is None  # never seen: stop
    assert read_outcome(path) == {"-": 14, "0": 0, "1": 11}
    # --program NAME=RUN: the run directory or the file itself
    assert resolve_program_arg(f"SaccadeTrack={tmp_path / 'run'}").rules == prog.rules
    assert resolve_program_arg(f"SaccadeTrack={path}").name == "SaccadeTrack"
    # the learned program drives the stage-2 lookup exactly as the reference does
    programs = {**load_programs(PROGRAMS), "SaccadeTrack": prog}
    stage2 = load_stage(ROOT / "specs" / "dexter-stage2.yaml", programs, PROGRAMS)
    assert "SaccadeTrack" in stage2.actions and stage2.feedback["track"] == "direct"


def good(tmp_path, stage1) -> dict:
    path = write_program(tmp_path / "program.json", stage1, result({"XX": TRACK, "X-": SACCADE}))
    return json.loads(path.read_text())


def hostile(tmp_path, data=None, text=None) -> str:
    p = tmp_path / "bad.json"
    p.write_text(text if text is not None else json.dumps(data, indent=2))
    with pytest.raises(UserError) as err:
        read_program(p)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(str(p))
    return msg


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d["policy"].update({"XX": "grab(left_hand)->left_hand"}), "unknown action"),
        (lambda d: d["policy"].update({"XQ": TRACK}), "is not 2 values"),
        (lambda d: d["policy"].update({"X" * 3: TRACK}), "is not 2 values"),
        (lambda d: d.update(goal="p_grab"), "is not one of its state predicates"),
        (lambda d: d["state"].append({"name": "p_track", "law": "track", "input": ["blue"]}), "twice"),
        (lambda d: d["state"][0].update(colour="red"), "unknown key 'colour'"),
        (lambda d: d.update(extra=1), "unknown key 'extra'"),
        (lambda d: d.pop("policy"), "missing key 'policy'"),
        (lambda d: d.update(version=2), "not supported"),
        (lambda d: d.update(version=True), "not supported"),
        (lambda d: d.update(cap="20"), "cap must be"),
        (lambda d: d.update(cap=10**9), "cap must be"),
        (lambda d: d["outcome"].update({"1": -1}), "outcome"),
        (lambda d: d["outcome"].update({"1": 2.5}), "outcome"),
        (lambda d: d.update(actions=[]), "non-empty list"),
        (lambda d: d.update(actions=[TRACK, TRACK]), "twice"),
        (lambda d: d.update(actions=[TRACK, "wave"]), "actions:"),
        (lambda d: d.update(name="a b"), "must be a name"),
        (lambda d: d.update(name=["x"]), "must be a name"),
        (lambda d: d.update(policy=[]), "policy must be an object"),
        (lambda d: d.update(features={"motion": 3}), "features"),
        (lambda d: d.update(spec=7), "spec must be"),
        (lambda d: d.update(format="other"), "format must be"),
        (lambda d: d.update(posture={"postures": [[0.0, 0.3]], "weights": [0.5]}), "sum to 0.5"),
        (lambda d: d.update(posture={"postures": [[0.0, 0.3]], "weights": [0.5, 0.5]}), "weight per cell"),
        (lambda d: d.update(posture={"postures": [[0.0]], "weights": [1.0]}), "one weight per cell"),
        (lambda d: d.update(posture={"postures": [[0.0, 0.3], [0.2, 0.3]], "weights": [1.5, -0.5]}),
         "one weight per cell"),
        (lambda d: d.update(posture={"weights": [1.0]}), "posture must be"),
    ],
)
def test_hostile_content(tmp_path, stage1, edit, message):
    data = good(tmp_path, stage1)
    edit(data)
    assert message in hostile(tmp_path, data)


def test_hostile_files(tmp_path, stage1):
    text = json.dumps(good(tmp_path, stage1)).replace('"version": 1', '"version": NaN')
    assert "NaN is not a JSON number" in hostile(tmp_path, text=text)
    assert "malformed JSON" in hostile(tmp_path, text='{"name": ')
    assert "a JSON object" in hostile(tmp_path, text="[1, 2]")
    dup = json.dumps(good(tmp_path, stage1)).replace(
        '"policy": {', '"policy": {"XX": "track(motion)->head", '
    )
    assert "appears twice" in hostile(tmp_path, text=dup)
    assert "nested too deeply" in hostile(tmp_path, text="[" * 100_000 + "]" * 100_000)
    assert "larger than the limit" in hostile(tmp_path, text=" " * 1_000_001)
    p = tmp_path / "latin.json"
    p.write_bytes(b'{"name": "\xff"}')
    with pytest.raises(UserError, match="not UTF-8"):
        read_program(p)


def test_positions_point_at_the_problem(tmp_path, stage1):
    data = good(tmp_path, stage1)
    data["policy"]["XX"] = "wave(head)->head"
    msg = hostile(tmp_path, data)
    line = next(i for i, t in enumerate(json.dumps(data, indent=2).splitlines(), 1) if '"XX"' in t)
    assert msg.split(":")[1] == str(line)


@pytest.mark.parametrize(
    ("arg", "message"),
    [
        ("SaccadeTrack", "NAME=RUN"),
        ("=x", "NAME=RUN"),
        ("a b=x", "not a program name"),
        ("SaccadeTrack=/nonexistent/program.json", "no such file"),
    ],
)
def test_program_arg_errors(arg, message):
    with pytest.raises(UserError, match=message):
        resolve_program_arg(arg)


def test_program_arg_checks_the_name_and_the_run_dir(tmp_path, stage1):
    write_program(tmp_path / "program.json", stage1, result({"XX": TRACK}))
    with pytest.raises(UserError, match="is 'SaccadeTrack', not 'ReachGrab'"):
        resolve_program_arg(f"ReachGrab={tmp_path}")
    (tmp_path / "empty").mkdir()
    with pytest.raises(UserError, match="has no program.json"):
        resolve_program_arg(f"SaccadeTrack={tmp_path / 'empty'}")


def test_a_learned_program_runs_as_one_action_of_the_next_stage(tmp_path, stage1):
    """In PyBullet: a learned SaccadeTrack (cap 2) replaces the reference in a stage-2 session; executed as
    one action it follows its own policy on `saturated` and its predicate reads its goal's outcome."""
    pytest.importorskip("pybullet", reason="the session runs Dexter in PyBullet")
    from dedsctl.robots.dexter.session import DexterSession
    from dedsctl.robots.dexter.settings import load_settings

    greedy = {"XX": TRACK, "X-": f"{SACCADE} ◁ {TRACK}", "1-": f"{SACCADE} ◁ {TRACK}", "10": TRACK}
    prog = read_program(write_program(tmp_path / "program.json", stage1, result(greedy), cap=2))
    programs = {**load_programs(PROGRAMS), "SaccadeTrack": prog}
    stage2 = load_stage(ROOT / "specs" / "dexter-stage2.yaml", programs, PROGRAMS)
    session = DexterSession(load_settings(ROOT / "robots" / "dexter" / "robot.yaml"), 2, programs)
    try:
        session.reset(1)
        assert session.observe(stage2.predicates)["p_SaccadeTrack"] == "X"
        out = session.execute("SaccadeTrack")
        after = session.observe(stage2.predicates)
    finally:
        session.close()
    assert out["program"] == "SaccadeTrack" and 1 <= out["actions"] <= prog.cap == 2
    assert len(out["steps"]) == out["actions"]
    assert out["outcome"] in ("-", "0", "1") and after["p_SaccadeTrack"] == out["outcome"]
    for step in out["steps"]:
        assert step["action"] == greedy["".join(step["state"][p] for p in ("p_saccade", "p_track"))]
        track = next(c for c in step["result"]["controllers"] if c["law"] == "track")
        assert track["bound"] == "track(saturated)->head"  # the program's features rebinding


class Scripted:
    """A session stand-in for EpisodicSession.run_program: every action leaves the state where it is (a
    saccade that finds nothing, in X-), counting the actions."""

    run_program = EpisodicSession.run_program

    def __init__(self, prog):
        self.programs, self.features, self.outcomes, self.executed = {prog.name: prog}, {}, {}, 0

    def observe(self, preds):
        return {"p_saccade": "1", "p_track": "-"}

    def execute(self, action):
        self.executed += 1
        return {"converged": True, "controllers": []}


def test_a_learned_program_stops_when_an_action_leaves_its_state_unchanged(tmp_path, stage1):
    """Its value did not ascend (Φ̇ = 0): one action, outcome −, where the same rules as a reference-style
    program (stop_unchanged false) run to their cap."""
    from dataclasses import replace

    prog = read_program(write_program(tmp_path / "program.json", stage1, result({"1-": SACCADE})))
    assert prog.stop_unchanged
    learned = Scripted(prog)
    out = learned.run_program("SaccadeTrack")
    assert (out["actions"], out["outcome"], learned.executed) == (1, "-", 1)
    looping = Scripted(replace(prog, stop_unchanged=False))
    assert looping.run_program("SaccadeTrack")["actions"] == prog.cap == 20
    assert not load_programs(PROGRAMS)["SaccadeTrack"].stop_unchanged  # the paper's loop stays a loop


class Retrying(Scripted):
    """The saccade leaves 1- only on its third try (the cue comes into view)."""

    def observe(self, preds):
        return {"p_saccade": "1", "p_track": "1" if self.executed >= 3 else "-"}


def test_a_learned_program_repeats_an_action_that_was_not_stuck_in_training(tmp_path, stage1):
    """``repeat`` (written from the training episodes): at 1- the saccade left the state in 1 of its 4
    tries, so the program takes it again after a try that left 1- as it was, up to ⌈6/2⌉ = 3 tries in a
    row, and reaches its goal on the third; with 1 in 2 it may take ⌈4/2⌉ = 2 and stops after the second;
    without the entry it stops after the first.  A stuck action is not listed."""
    def step(s, a, y):
        return {"state": s, "action": a, "next": y, "reward": 0.0}

    def learned(tmp: Path, tries_at_1: int):
        eps = [NS(steps=[step("1-", SACCADE, "1-")] * (tries_at_1 - 1) + [step("1-", SACCADE, "11")]),
               NS(steps=[step("X-", TRACK, "X-")] * 25)]
        res = NS(greedy={"1-": SACCADE, "X-": TRACK}, goal_outcomes={"-": 1, "0": 0, "1": 1}, episodes=eps)
        return write_program(tmp, stage1, res, repeat=repeatable(res.greedy, eps, stage1.cap))

    path = learned(tmp_path / "program.json", 4)
    assert json.loads(path.read_text())["repeat"] == {"1-": 3}
    prog = read_program(path)
    assert prog.repeat == {"1-": 3}
    out = Retrying(prog).run_program("SaccadeTrack")
    assert (out["actions"], out["outcome"]) == (3, "1")
    out = Retrying(read_program(learned(tmp_path / "p3.json", 2))).run_program("SaccadeTrack")
    assert (out["actions"], out["outcome"]) == (2, "-")
    assert Retrying(read_program(write_program(tmp_path / "p2.json", stage1, result({"1-": SACCADE})))
                    ).run_program("SaccadeTrack")["actions"] == 1  # no episodes, no repeat: stops


def test_a_repeat_list_of_the_first_format_allows_the_cap(tmp_path, stage1):
    """program.json files written before the bound list their repeat states: each may take the cap."""
    path = write_program(tmp_path / "program.json", stage1, result({"1-": SACCADE}))
    data = json.loads(path.read_text())
    data["repeat"] = ["1-"]
    path.write_text(json.dumps(data))
    prog = read_program(path)
    assert prog.repeat == {"1-": prog.cap}
    assert Retrying(prog).run_program("SaccadeTrack")["actions"] == 3


def test_a_repeat_bound_is_written_within_the_programs_cap(tmp_path, stage1):
    """A bound from a longer training cap than the program's is written as the program's cap, so the
    file reads back (read_program holds every bound to 1 ≤ n ≤ cap)."""
    path = write_program(tmp_path / "program.json", stage1, result({"1-": SACCADE}), cap=5,
                         repeat={"1-": 20})
    assert json.loads(path.read_text())["repeat"] == {"1-": 5}
    assert read_program(path).repeat == {"1-": 5}


REPEAT_MUST = 'repeat must map policy states to the tries in a row, 1 ≤ n ≤ cap: {"10-": 5}'


@pytest.mark.parametrize(
    ("repeat", "message"),
    [('"1-"', REPEAT_MUST),
     ('[3]', REPEAT_MUST),
     ('{"1-": 0}', REPEAT_MUST),
     ('{"1-": 21}', REPEAT_MUST),
     ('{"1-": true}', REPEAT_MUST),
     ('{"1-": 2.5}', REPEAT_MUST),
     ('["11"]', "repeat: '11' is not a state of the policy"),
     ('{"11": 2}', "repeat: '11' is not a state of the policy")],
)
def test_a_hostile_repeat_entry_is_one_positioned_line(tmp_path, stage1, repeat, message):
    path = write_program(tmp_path / "program.json", stage1, result({"1-": SACCADE}))
    data = json.loads(path.read_text())
    text = json.dumps(data, indent=2)[:-2] + f',\n  "repeat": {repeat}\n}}\n'
    path.write_text(text)
    with pytest.raises(UserError) as err:
        read_program(path)
    assert err.value.message == message
    assert err.value.position.line == text[: text.index('"repeat"')].count("\n") + 1


def test_a_learned_saccade_track_carries_its_posture_model(tmp_path, stage1):
    """Stage 1's Pr(θ_head | u = u₀) goes into program.json and comes back as the Program's model; a program
    without one (stages 2 and 3, the reference programs) carries none."""
    from dedsctl.backends.programs import PostureModel

    model = PostureModel(((0.0, 0.3), (0.2, 0.3)), (0.75, 0.25))
    path = write_program(tmp_path / "program.json", stage1, result({"XX": TRACK}), posture=model)
    assert read_program(path).posture == model
    assert json.loads(path.read_text())["posture"]["weights"] == [0.75, 0.25]
    assert read_program(write_program(tmp_path / "p2.json", stage1, result({"XX": TRACK}))).posture is None
    assert all(p.posture is None for p in load_programs(PROGRAMS).values())


class Switching(Scripted):
    """At 1- the saccade never leaves the state; track does (the cue is there, the saccade cannot find it)."""

    def __init__(self, prog):
        super().__init__(prog)
        self.tracked = False
        self.taken: list[str] = []

    def observe(self, preds):
        return {"p_saccade": "1", "p_track": "1" if self.tracked else "-"}

    def execute(self, action):
        self.taken.append(action)
        self.tracked = self.tracked or action == TRACK
        return super().execute(action)


def test_a_learned_program_takes_its_alternatives_where_its_action_stayed(tmp_path, stage1):
    """``alternatives`` round-trip; at 1- the program takes its saccade its two tries in a row, then the
    next ranked action, track, which reaches the goal; without alternatives it stops after the saccades."""
    path = write_program(tmp_path / "program.json", stage1, result({"1-": SACCADE, "XX": TRACK}),
                         repeat={"1-": 2},
                         alternatives={"1-": [(TRACK, 3)], "XX": [(TRACK, 1)], "11": [(TRACK, 1)]})
    data = json.loads(path.read_text())
    assert data["alternatives"] == {"1-": [[TRACK, 3]]}  # the policy's own action, unknown states: dropped
    prog = read_program(path)
    assert prog.alternatives == {"1-": ((TRACK, 3),)}
    run = Switching(prog)
    out = run.run_program("SaccadeTrack")
    assert (out["actions"], out["outcome"], run.taken) == (3, "1", [SACCADE, SACCADE, TRACK])
    bare = Switching(read_program(write_program(tmp_path / "p2.json", stage1, result({"1-": SACCADE}),
                                                repeat={"1-": 2})))
    out = bare.run_program("SaccadeTrack")
    assert (out["actions"], out["outcome"]) == (2, "-")


ALTERNATIVES_MUST = "alternatives must map policy states to [[action, tries in a row], ...], 1 ≤ n ≤ cap"


@pytest.mark.parametrize(
    ("alternatives", "message"),
    [('[]', ALTERNATIVES_MUST),
     ('{"1-": "track"}', ALTERNATIVES_MUST),
     ('{"1-": [["track(motion)->head"]]}', ALTERNATIVES_MUST),
     ('{"1-": [["track(motion)->head", 0]]}', ALTERNATIVES_MUST),
     ('{"1-": [["track(motion)->head", 21]]}', ALTERNATIVES_MUST),
     ('{"1-": [["track(motion)->head", true]]}', ALTERNATIVES_MUST),
     ('{"1-": [[3, 1]]}', ALTERNATIVES_MUST),
     ('{"11": [["track(motion)->head", 1]]}', "alternatives: '11' is not a state of the policy"),
     ('{"1-": [["grab(left_hand)->left_hand", 1]]}',
      "alternatives at 1-: unknown action 'grab(left_hand)->left_hand' (not in actions)"),
     ('{"1-": [["saccade(head)->head", 1]]}',
      "alternatives at 1-: 'saccade(head)->head' is listed twice or is the policy's own"),
     ('{"1-": [["track(motion)->head", 1], ["track(motion)->head", 2]]}',
      "alternatives at 1-: 'track(motion)->head' is listed twice or is the policy's own")],
)
def test_a_hostile_alternatives_entry_is_one_positioned_line(tmp_path, stage1, alternatives, message):
    path = write_program(tmp_path / "program.json", stage1, result({"1-": SACCADE}))
    head = json.dumps(json.loads(path.read_text()), indent=2)[:-2]
    text = head + f',\n  "alternatives": {alternatives}\n}}\n'
    path.write_text(text)
    with pytest.raises(UserError) as err:
        read_program(path)
    assert err.value.message == message
    assert err.value.position.line == text[: text.index('"alternatives"')].count("\n") + 1
