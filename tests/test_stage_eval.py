"""Evaluation of a stage's policies (no physics), a stage run's directory and metrics (a stand-in train),
the posture distribution, and one short physics stage-1 run."""

from __future__ import annotations

import json
import math
import types
from pathlib import Path

import numpy as np
import pytest
from dexter_fake import DIRECTION, SACCADE, TRACK, FakeSession, install_stand_in
from hypothesis import given, settings
from hypothesis import strategies as st

from dedsctl.errors import UserError
from dedsctl.learning import episode_eval as ev
from dedsctl.learning.posture import PostureDistribution

pytest.importorskip("pybullet", reason="the Dexter stage code imports the PyBullet session")

from dedsctl.backends.episodes import Stage  # noqa: E402
from dedsctl.backends.programs import Persistence, PredicateBinding, Program, Rule  # noqa: E402

ALL_X = "X" * 3  # the all-unknown start state of a three-predicate stage

ROOT = Path(__file__).resolve().parents[1]
STAGE1 = ROOT / "specs" / "dexter-stage1.yaml"
ACTIONS = (SACCADE, TRACK)


def toy_stage() -> Stage:
    rules = (Rule({"p_track": ("1",)}, "stop"), Rule({"p_track": ("-",)}, SACCADE), Rule({}, TRACK))
    state = (PredicateBinding("p_saccade", "saccade", ("head",)),
             PredicateBinding("p_track", "track", ("motion",)))
    return Stage(1, Program("SaccadeTrack", "p_track", ACTIONS, rules, state, cap=4))


# ----------------------------------------------------------------------------- evaluation, no physics
def test_the_three_policies_play_the_same_achievable_fresh_seeds():
    session = FakeSession()
    training = [ev.EVAL_SEED_BASE + 7 * 100_000 + k for k in range(5)]  # a collision is skipped
    out = ev.evaluate_stage(session, toy_stage(), {"XX": TRACK}, None, 7, ev.EvalSettings(episodes=6),
                            exclude_seeds=training)
    seeds_played = session.resets
    drawn = out["greedy_eval"]["drawn"]
    probe, played = seeds_played[:drawn], seeds_played[drawn:]
    achievable = [s for s in probe if s % 3]
    assert len(achievable) == 6 and probe[-1] % 3  # drawn until 6 achievable ones
    # greedy and random play the same episodes; the reference chooses TRACK in XX as the greedy policy
    # does and stops where it stops, so each of its episodes is provably the greedy one: taken, not replayed
    assert played == achievable * 2
    assert out["reference_eval"]["shared_with_greedy"] == 6
    assert not set(probe) & set(training)
    for name in ("greedy_eval", "reference_eval", "random_eval"):
        assert out[name]["episodes"] == 6 and out[name]["drawn"] == drawn
    assert out["greedy_eval"]["success_rate"] == 1.0 and out["greedy_eval"]["mean_actions"] == 1.0
    assert out["greedy_eval"]["fallbacks"] == 0
    assert out["reference_eval"]["success_rate"] == 1.0 and out["reference_eval"]["mean_actions"] == 1.0
    # random: a saccade first costs one more action; its mean lies between 1 and the cap
    assert 1.0 <= out["random_eval"]["mean_actions"] <= 4.0
    assert out["random_eval"]["success_rate"] >= 0.5  # fails only where it saccades to the cap (1/16)


def test_an_unseen_state_takes_the_counted_fallback_and_a_bad_policy_fails():
    session = FakeSession()
    out = ev.evaluate_stage(session, toy_stage(), {"XX": SACCADE, "1X": SACCADE}, None, 1,
                            ev.EvalSettings(episodes=4))
    g = out["greedy_eval"]
    assert g["success_rate"] == 0.0 and g["mean_actions"] == 4.0  # saccades to the cap, never tracks
    assert g["fallbacks"] == 0
    assert out["reference_eval"]["shared_with_greedy"] == 0  # it chose otherwise: the reference is played
    assert out["reference_eval"]["success_rate"] == 1.0
    out = ev.evaluate_stage(FakeSession(), toy_stage(), {}, None, 1, ev.EvalSettings(episodes=4))
    assert out["greedy_eval"]["fallbacks"] >= 4  # every first state unseen


def play_as_program(policy, seeds, cap, goal="p_track"):
    """Independently of episode_eval: play each seed again as programfile's program runs -- stop where the
    policy has no action, and after an action that left the state unchanged."""
    session, preds = FakeSession(), toy_stage().program.state
    successes = actions = 0
    for seed in seeds:
        session.reset(seed)
        state = session.observe(preds)
        n = 0
        while n < cap and state[goal] != "1":
            action = policy.get("".join(state[b.name] for b in preds))
            if action is None:
                break
            session.execute(action)
            n += 1
            nxt = session.observe(preds)
            unchanged, state = nxt == state, nxt
            if unchanged:
                break
        successes += state[goal] == "1"
        actions += n
    return successes / len(seeds), actions / len(seeds)


@pytest.mark.parametrize(
    "greedy",
    [{"XX": SACCADE, "1X": SACCADE}, {"XX": SACCADE}, {"XX": SACCADE, "1X": TRACK}, {}, {"XX": TRACK}],
)
def test_program_eval_is_the_frozen_program_played_again(greedy):
    """``program_eval`` (read off the greedy episodes' prefixes) equals playing the frozen program anew; a
    policy that repeats an action its state does not leave, or has a hole, does worse as a program than
    under the evaluation's repeat-and-fallback chooser, never better."""
    out = ev.evaluate_stage(FakeSession(), toy_stage(), greedy, None, 1, ev.EvalSettings(episodes=4))
    seeds, _ = ev.achievable_seeds(FakeSession(), ev.eval_seeds(1), 4, 2000)
    prog = out["program_eval"]
    assert (prog["success_rate"], prog["mean_actions"]) == play_as_program(greedy, seeds, 4)
    assert prog["success_rate"] <= out["greedy_eval"]["success_rate"]
    if greedy == {"XX": SACCADE, "1X": SACCADE}:  # the second saccade leaves 1X as it was: stop
        assert prog["stopped_unchanged"] == 4 and prog["mean_actions"] == 2.0
    if greedy == {"XX": SACCADE}:  # no action at 1X: the program stops where the evaluation falls back
        assert prog["stopped_without_action"] == 4 and prog["success_rate"] == 0.0


def play_held(policy, held, seeds, cap, goal="p_track"):
    """Independently of episode_eval and backends.programs: play each seed as a learned program holding
    its states -- at each state its own action, then its alternatives in order, each until it has left
    the state unchanged its number of tries in a row; a changed state starts from the top; nothing left,
    or no action of its own there: stop."""
    session, preds = FakeSession(), toy_stage().program.state
    successes = actions = 0
    for seed in seeds:
        session.reset(seed)
        state = session.observe(preds)
        code = "".join(state[b.name] for b in preds)
        n, queue = 0, None
        while n < cap and state[goal] != "1":
            if queue is None:  # a state entered: its ranking from the top
                own = policy.get(code)
                queue = [] if own is None else [own] * held.repeat.get(code, 1) + [  # no action: stop
                    a for a, k in held.alternatives.get(code, ()) for _ in range(k)]
            if not queue:
                break
            session.execute(queue.pop(0))
            n += 1
            nxt = session.observe(preds)
            code2 = "".join(nxt[b.name] for b in preds)
            if code2 != code:
                queue = None
            state, code = nxt, code2
        successes += state[goal] == "1"
        actions += n
    return successes / len(seeds), actions / len(seeds)


HELD = [
    Persistence(),
    Persistence({"1X": 2}),
    Persistence({"1X": 2}, {"1X": ((TRACK, 1),)}),
    Persistence({}, {"1X": ((TRACK, 3),), "XX": ((TRACK, 1),)}),
]


@pytest.mark.parametrize("held", HELD)
@pytest.mark.parametrize("greedy", [{"XX": SACCADE, "1X": SACCADE}, {"XX": TRACK}, {"XX": SACCADE}])
def test_program_eval_holds_a_state_as_the_program_does(greedy, held):
    """With alternatives and repeats, ``program_eval`` equals playing the program anew by an independent
    rule, and the greedy policy that holds 1X with track after two stayed saccades succeeds where it
    repeats the saccade to its cap without them."""
    out = ev.evaluate_stage(FakeSession(), toy_stage(), greedy, None, 1, ev.EvalSettings(episodes=4),
                            held=held)
    seeds, _ = ev.achievable_seeds(FakeSession(), ev.eval_seeds(1), 4, 2000)
    prog = out["program_eval"]
    assert (prog["success_rate"], prog["mean_actions"]) == play_held(greedy, held, seeds, 4)
    assert prog["success_rate"] <= out["greedy_eval"]["success_rate"]
    if greedy == {"XX": SACCADE, "1X": SACCADE}:
        track_at_1x = "1X" in held.alternatives
        assert out["greedy_eval"]["success_rate"] == (1.0 if track_at_1x else 0.0)
        tries = held.repeat.get("1X", 1)  # the saccades 1X may stay before track: 1 + tries + 1 in all
        assert out["greedy_eval"]["mean_actions"] == (2.0 + tries if track_at_1x else 4.0)
        assert prog["stopped_unchanged"] == (0 if track_at_1x else 4)


@pytest.mark.parametrize("greedy", [{"XX": TRACK}, {"XX": SACCADE, "1X": TRACK}, {}])
def test_sharing_reference_episodes_changes_no_figure(greedy):
    def run(share: bool) -> dict:
        out = ev.evaluate_stage(FakeSession(), toy_stage(), greedy, None, 3,
                                ev.EvalSettings(episodes=5, share_reference=share))
        for v in out.values():
            for k in ("wall_seconds", "eval_wall_seconds", "shared_with_greedy"):
                v.pop(k, None)
        return out

    assert run(True) == run(False)


def test_random_draws_only_enabled_actions():
    class Sup:
        basis = types.SimpleNamespace(find=lambda a: a)

        @staticmethod
        def is_enabled(code, a):
            return a == TRACK or code != "XX"

    enabled = ev.Enabled(ACTIONS, ["p_saccade", "p_track"], Sup())
    ch = ev.RandomChooser(enabled, 0)
    assert {ch({"p_saccade": "X", "p_track": "X"})[0] for _ in range(50)} == {TRACK}
    assert {ch({"p_saccade": "1", "p_track": "-"})[0] for _ in range(200)} == set(ACTIONS)


def test_too_few_achievable_seeds_are_reported_not_invented():
    session = FakeSession()
    session.reset = lambda s: types.SimpleNamespace(achievable=False)  # type: ignore[method-assign]
    seeds, drawn = ev.achievable_seeds(session, ev.eval_seeds(0), 5, 30)
    assert seeds == [] and drawn == 30


# ----------------------------------------------------------------------------- the posture distribution
def test_posture_distribution_starts_uniform_and_peaks_where_track_converged():
    post = PostureDistribution(FakeSession().body.saccade_postures)
    n = len(post.postures)
    assert math.isclose(post.entropy_bits(), math.log2(n))
    for _ in range(5):
        post.observe(DIRECTION)
    assert post.peak_error_deg(DIRECTION) < 1e-9
    assert post.entropy_bits() < math.log2(n) / 2
    assert math.isclose(post.weights.sum(), 1.0)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(-1.2, 1.2), st.floats(-0.5, 1.1)), min_size=1, max_size=20))
def test_posture_weights_stay_a_distribution_and_entropy_never_exceeds_uniform(points):
    post = PostureDistribution(FakeSession().body.saccade_postures)
    for p in points:
        k = post.observe(p)
        d = np.linalg.norm(post.postures - np.asarray(p), axis=1)
        assert d[k] == d.min()
    assert math.isclose(post.weights.sum(), 1.0) and (post.weights > 0).all()
    assert post.entropy_bits() <= math.log2(len(post.postures)) + 1e-9


# ----------------------------------------------------------------------------- a stage run, stand-in train
@pytest.fixture
def stand_in(monkeypatch):
    return install_stand_in(monkeypatch)


def cfg(stage, out, **kw):
    return stage.StageConfig(robot="dexter", spec=str(STAGE1), out=str(out), episodes=6, seed=2,
                             eval_episodes=3, figures=False, **kw)


def test_a_stage_run_writes_its_directory_and_metrics(stand_in, tmp_path):
    out = tmp_path / "s1"
    m = stand_in.run_stage(cfg(stand_in, out))
    disk = json.loads((out / "metrics.json").read_text())
    assert disk["stage"] == 1 == m["stage"]
    for key in ("stage", "program", "episodes", "rewarded_episodes", "mmi_rewards", "safety_violations",
                "greedy_eval", "reference_eval", "random_eval", "policy", "policy_chain", "program_outcomes",
                "posture"):
        assert key in disk, key
    for key in ("greedy_eval", "reference_eval", "random_eval"):
        assert set(disk[key]) >= {"episodes", "success_rate", "mean_actions"}
    assert disk["program"] == "SaccadeTrack" and disk["episodes"] == 6
    eps = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert len(eps) == 6 and disk["rewarded_episodes"] == sum(e["rewarded"] for e in eps)
    assert disk["mmi_rewards"]["total"] == sum(e["reward"] for e in eps)
    assert disk["policy_chain"][0] == {"state": "XX", "action": TRACK, "next": "X1", "retried": 0}
    post = disk["posture"]
    assert post["learned_during_training"] and post["observations"] == sum(e["success"] for e in eps)
    assert post["peak_error_deg"] < 10 and post["entropy_bits_after"] < post["entropy_bits_before"]
    config = json.loads((out / "config.json").read_text())
    assert config["seed"] == 2 and config["learning"]["episodes"] == 6 and config["spec_sha256"]
    assert config["options"]["eval_episodes"] == 3 and config["options"]["spec"] == str(STAGE1)
    for f in ("program.json", "policy.dot", "episodes.png", "posture.png"):
        assert (out / f).is_file(), f
    assert (out / ".dedsctl-run").is_file()


def test_stage_run_directory_rules(stand_in, tmp_path):
    out = tmp_path / "s1"
    out.mkdir()
    (out / "mine.txt").write_text("a user's file")
    with pytest.raises(UserError, match="not a dedsctl learning run"):
        stand_in.run_stage(cfg(stand_in, out))
    assert (out / "mine.txt").read_text() == "a user's file"
    run = tmp_path / "run"
    stand_in.run_stage(cfg(stand_in, run))
    with pytest.raises(UserError, match="already holds a run"):
        stand_in.run_stage(cfg(stand_in, run))
    first = json.loads((run / ".dedsctl-run").read_text())["run_id"]
    stand_in.run_stage(cfg(stand_in, run, force=True))
    assert json.loads((run / ".dedsctl-run").read_text())["run_id"] != first


def test_a_program_of_the_stage_itself_or_unknown_is_refused(stand_in, tmp_path, monkeypatch):
    prog = toy_stage().program
    monkeypatch.setattr(stand_in, "resolve_program", lambda arg: prog)
    with pytest.raises(UserError, match="this stage's own program"):
        stand_in.prepare(cfg(stand_in, tmp_path / "x", programs=(("SaccadeTrack", "somewhere"),)))
    assert not (tmp_path / "x").exists()


def test_a_task_the_robot_cannot_supply_is_refused():
    from dedsctl.learning.stage import check_task

    with pytest.raises(UserError, match="learns in episodes"):
        check_task("dexter", "turn-ccw")
    with pytest.raises(UserError, match="needs an episodic robot"):
        check_task("quadruped", "mmi")


def test_the_policy_chain_sets_retries_aside_and_ends_at_the_goal_or_a_cycle():
    from dedsctl.learning.stage_summary import policy_chain as chain_of

    moves = [("XX", TRACK, "X-"), ("X-", SACCADE, "1-"), ("1-", SACCADE, "1-"), ("1-", SACCADE, "1-"),
             ("1-", SACCADE, "10"), ("10", TRACK, "11")]
    steps = [{"state": x, "action": a, "next": y} for x, a, y in moves]
    policy = {"XX": TRACK, "X-": SACCADE, "1-": SACCADE, "10": TRACK}
    chain = chain_of(policy, steps, "XX", 1)
    assert [(c["state"], c["next"], c["retried"]) for c in chain] == [
        ("XX", "X-", 0), ("X-", "1-", 0), ("1-", "10", 2), ("10", "11", 0)]
    cyc = chain_of({"XX": TRACK, "X-": TRACK}, [*steps[:1], {"state": "X-", "action": TRACK, "next": "XX"}],
                   "XX", 1)
    assert [c["state"] for c in cyc] == ["XX", "X-"]  # back to XX: a cycle ends it


# ----------------------------------------------------------------------------- one short physics stage
def test_a_short_physics_stage_one_run(tmp_path):
    """Real train(), real session: 1 training episode, 1 evaluation episode per policy, 1 action each."""
    from dedsctl.learning import stage

    out = tmp_path / "s1"
    m = stage.run_stage(stage.StageConfig(robot="dexter", spec=str(STAGE1), out=str(out), episodes=1, seed=0,
                                          eval_episodes=1, figures=False, learning={"cap": 1}))
    assert m["episodes"] == 1 and m["safety_violations"] == 0
    for k in ("greedy_eval", "reference_eval", "random_eval"):
        assert m[k]["episodes"] == 1 and m[k]["mean_actions"] <= 1 and m[k]["safety_violations"] == 0
    assert m["greedy_eval"]["seeds"] == m["reference_eval"]["seeds"] == m["random_eval"]["seeds"]
    assert m["posture"]["entropy_bits_before"] == pytest.approx(math.log2(117), abs=1e-3)
    eps = [json.loads(x) for x in (out / "episodes.jsonl").read_text().splitlines()]
    assert m["greedy_eval"]["seeds"][0] not in {e["seed"] for e in eps}
    from dedsctl.learning.programfile import read_program

    prog = read_program(out / "program.json")
    assert prog.name == "SaccadeTrack" and prog.goal == "p_track"


def test_policy_graph_draws_a_program_action_as_the_abstract_transition_icon(tmp_path):
    from dedsctl.learning.episode_figures import policy_graph

    steps = [{"state": ALL_X, "action": "SaccadeTrack", "next": "1XX"},
             {"state": ALL_X, "action": "SaccadeTrack", "next": "-XX"},
             {"state": "1XX", "action": "reach(left_arm)->left_arm", "next": "11X"}]
    policy = {ALL_X: "SaccadeTrack", "1XX": "reach(left_arm)->left_arm"}
    policy_graph(tmp_path / "p.svg", tmp_path / "p.dot", policy, steps, {"SaccadeTrack"}, "t", ALL_X)
    dot = (tmp_path / "p.dot").read_text()
    assert '"program-1" [label=<<B>SaccadeTrack</B>' in dot  # the program's box
    assert f'{ALL_X} -> "program-1"' in dot
    assert '"program-1" -> "-XX" [label="50%"]' in dot and '"program-1" -> "1XX"' in dot
    assert '"1XX" -> "11X"' in dot and "reach(left_arm)-&gt;left_arm" in dot


def test_the_background_gif_reports_back_through_its_pipe(tmp_path, monkeypatch):
    from dedsctl.learning import episode_figures as figs
    from dedsctl.learning.episode_pool import can_fork

    if not can_fork():
        pytest.skip("the GIF is rendered in a forked process only where os.fork exists")
    failed = figs.BackgroundGif(tmp_path, FakeSession, toy_stage(), {}, 5, None)  # FakeWorld cannot render
    assert [w.startswith("greedy.gif/camera.png not written:") for w in failed.wait()] == [True]

    def fake_gif(gif, png, session, stage, greedy, metrics, seed, chooser=None):
        gif.write_bytes(str(metrics["greedy_eval"]["seeds"]).encode())
        png.write_bytes(b"png")

    monkeypatch.setattr(figs, "greedy_gif", fake_gif)
    assert figs.BackgroundGif(tmp_path, FakeSession, toy_stage(), {}, 7, None).wait() == []
    assert (tmp_path / "greedy.gif").read_text() == "[7]" and (tmp_path / "camera.png").exists()
