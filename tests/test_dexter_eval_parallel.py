"""Dexter's evaluation episodes are pure functions of their seed: history-free, previewable, and the
same played in worker processes as in this one (short execution settings: a few hundred physics steps)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pybullet", reason="Dexter episodes run in PyBullet")

from dedsctl.backends.episodes import Stage  # noqa: E402
from dedsctl.backends.programs import load_programs  # noqa: E402
from dedsctl.learning import episode_eval as ev  # noqa: E402
from dedsctl.robots.dexter.session import DEXTER_EXECUTION, DexterSession  # noqa: E402
from dedsctl.robots.dexter.settings import load_settings  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DEXTER = ROOT / "robots" / "dexter"
SHORT = dataclasses.replace(DEXTER_EXECUTION, timeout=0.1, settle=0.05, observe_window=0.03,
                            conv_window=0.05, min_time=0.05, reset_settle=0.05)
NAMES = {1: "SaccadeTrack", 2: "ReachGrab", 3: "VisualInspect"}


@dataclasses.dataclass(frozen=True)
class ShortSession:
    """A picklable opener of a Dexter stage session with the short settings (what a worker opens)."""

    stage: int

    def __call__(self) -> DexterSession:
        return DexterSession(load_settings(DEXTER / "robot.yaml"), self.stage,
                             load_programs(DEXTER / "programs.yaml"), execution=SHORT)


@pytest.mark.parametrize("number", [1, 2, 3])
def test_preview_is_what_reset_presents(number):
    session = ShortSession(number)()
    try:
        assert session.preview(5) is None  # not before a reset has shown the draw comes first
        session.reset(0)
        for seed in (1, 2, 3, 4, 1_000_000_007):
            shown = session.preview(seed)
            got = session.reset(seed)
            assert (shown.mode, shown.achievable) == (got.mode, got.achievable)
            assert np.array_equal(shown.point, got.point) and np.array_equal(shown.rpy, got.rpy)
    finally:
        session.close()


def test_a_forked_episode_does_not_depend_on_the_episodes_before_it():
    from dedsctl.learning.episode_pool import ForkedEpisodes, can_fork

    if not can_fork():
        pytest.skip("episodes are forked from an unstepped session only where os.fork exists")
    prog = load_programs(DEXTER / "programs.yaml")["ReachGrab"]
    ctx = ev.EvalContext(Stage(2, prog), {}, ev.Enabled(prog.actions, [b.name for b in prog.state]), 0, 2)
    fresh, used = ForkedEpisodes(ShortSession(2), ctx), ForkedEpisodes(ShortSession(2), ctx)
    try:
        used.play("random", 1, 11)  # another episode first
        a, b = fresh.play("random", 0, 12), used.play("random", 0, 12)
        assert a.measured and dataclasses.replace(a, wall=0.0) == dataclasses.replace(b, wall=0.0)
        # in one session, teleporting back leaves traces of the episode before: hence the forks
        in_place = ShortSession(2)()
        ev.play_task(in_place, ctx, "random", 1, 11)
        c = ev.play_task(in_place, ctx, "random", 0, 12)
        in_place.close()
        assert c.trace == a.trace and np.allclose(c.measured, a.measured, atol=1e-3)
    finally:
        fresh.close()
        used.close()


def test_parallel_evaluation_gives_the_serial_figures():
    prog = load_programs(DEXTER / "programs.yaml")["SaccadeTrack"]
    stage = Stage(1, prog)
    greedy = {"XX": "saccade(head)->head", "1-": "track(motion)->head"}  # not the reference: it is played

    session = ShortSession(1)()  # draws the achievable seeds; the episodes are played in forks

    def run(jobs: int, early: bool = False) -> dict:
        settings = ev.EvalSettings(episodes=2, cap=2, jobs=jobs)
        pending = ev.start_evaluation(session, stage, None, 4, settings, opener=ShortSession(1))
        if early:  # the reference and random episodes may start before the greedy policy is known
            assert pending.start_fixed()
        out = pending.finish(greedy)
        for v in out.values():
            assert v["jobs"] == jobs
            for k in ("wall_seconds", "eval_wall_seconds", "jobs"):
                v.pop(k, None)  # program_eval plays no episode of its own: it has no wall_seconds
        return out

    try:
        serial, parallel, early = run(1), run(2), run(2, early=True)
    finally:
        session.close()
    assert serial == parallel == early
    assert serial["greedy_eval"]["episodes"] == 2 and serial["reference_eval"]["shared_with_greedy"] == 0


def test_an_action_in_a_world_at_rest_ends_early_with_the_outcome_of_waiting():
    """Stage 1 without a cue: track holds the head and nothing moves, so the action ends after
    conv_window at rest instead of the timeout -- with the same predicates and posture."""
    settings, programs = load_settings(DEXTER / "robot.yaml"), load_programs(DEXTER / "programs.yaml")
    preds = programs["SaccadeTrack"].state
    got = {}
    for wait in (False, True):
        session = DexterSession(settings, 1, programs)
        if wait:
            session.world.at_rest = lambda: False  # type: ignore[method-assign]
        try:
            assert next(s for s in range(50) if session.reset(s).mode == "absent") is not None
            r = session.execute("track(motion)->head")
            got[wait] = (r, session.observe(preds), session.world.snapshot().q)
        finally:
            session.close()
    (early, p_early, q_early), (full, p_full, q_full) = got[False], got[True]
    assert early["quiescent"] and not full["quiescent"] and not full["converged"]
    timeout_steps = round(DEXTER_EXECUTION.timeout / settings.time_step)
    assert early["sim_steps"] < full["sim_steps"] and full["sim_steps"] >= timeout_steps
    assert p_early == p_full == {"p_saccade": "X", "p_track": "-"}
    assert np.allclose(q_early, q_full, atol=1e-3)


def test_a_waved_cue_keeps_the_world_from_rest():
    session = ShortSession(1)()
    try:
        assert next(s for s in range(50) if session.reset(s).mode == "waved") is not None
        session.world.step(4)
        assert not session.world.at_rest()  # the experimenter waves: not idle, the ball moves
    finally:
        session.close()


def test_training_starts_on_an_unstepped_session_whatever_the_evaluation_jobs(tmp_path, monkeypatch):
    """With ``eval_jobs`` > 1 the reference and random episodes start beside training, and their
    seeds are drawn first.  Drawing them on the training session reset it (a never-reset session
    cannot preview), and that reset's traces changed the training episodes with --jobs; they are
    drawn on a session of their own, so training's first reset is the session's first."""
    from dedsctl.learning import stage as stage_mod
    from dedsctl.learning.episode_pool import can_fork

    if not can_fork():
        pytest.skip("the evaluation starts beside training only where os.fork exists")
    opened = stage_mod.open_session
    resets: list[int] = []

    sessions: list[object] = []

    def counting_session(*args, **kwargs):
        session = opened(*args, **kwargs)
        sessions.append(session)
        if len(sessions) > 1:  # not the training session (run_stage opens that one first)
            return session
        reset = session.reset

        def counted(seed):
            resets.append(seed)
            return reset(seed)

        session.reset = counted
        return session

    class Entered(Exception):
        pass

    def entered(session, *args, **kwargs):
        raise Entered(len(resets))

    monkeypatch.setattr(stage_mod, "open_session", counting_session)
    monkeypatch.setattr(stage_mod, "train", entered)
    cfg = stage_mod.StageConfig(robot="dexter", spec=str(ROOT / "specs" / "dexter-stage2.yaml"),
                                out=str(tmp_path / "run"), episodes=2, eval_episodes=2, figures=False,
                                eval_jobs=2)
    with pytest.raises(Entered) as got:
        stage_mod.run_stage(cfg)
    assert got.value.args == (0,) and len(sessions) > 1  # the seeds were drawn on another session


@pytest.mark.parametrize("number", [1, 2, 3])
def test_a_scheduled_uniform_decides_whether_the_experimenter_presents_and_nothing_else(number):
    """``presentation`` replaces the one uniform a stage's presentation decision draws; every other draw
    of the episode is the one the seed alone gives (so evaluation, which passes none, is unchanged)."""
    session = ShortSession(number)()
    try:
        exp, world = session.experimenter, session.world
        p = {1: exp.cfg["stage1"]["present"], 2: exp.cfg["stage2"]["graspable"],
             3: exp.cfg["stage3"]["close"]}[number]
        shown = {1: ("waved",), 2: ("handed", "table"), 3: ("close",)}[number]
        for seed in range(12):
            alone = exp.draw(np.random.default_rng(seed), world)
            below = exp.draw(np.random.default_rng(seed), world, presentation=0.999 * p)
            above = exp.draw(np.random.default_rng(seed), world, presentation=p)
            assert below.mode in shown and above.mode not in shown
            same = below if alone.mode in shown else above  # the uniform agreed with the seed's own
            assert same.mode == alone.mode and np.array_equal(same.point, alone.point)
            assert np.array_equal(same.rpy, alone.rpy) and same.achievable == alone.achievable
        got = session.reset(3, presentation=0.0)
        assert got.mode in shown
    finally:
        session.close()
