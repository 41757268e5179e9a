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

    def run(jobs: int) -> dict:
        session = ShortSession(1)()
        try:
            out = ev.evaluate_stage(session, stage, greedy, None, 4,
                                    ev.EvalSettings(episodes=2, cap=2, jobs=jobs), opener=ShortSession(1))
        finally:
            session.close()
        for v in out.values():
            assert v["jobs"] == jobs
            for k in ("wall_seconds", "eval_wall_seconds", "jobs"):
                v.pop(k)
        return out

    serial, parallel = run(1), run(2)
    assert serial == parallel
    assert serial["greedy_eval"]["episodes"] == 2 and serial["reference_eval"]["shared_with_greedy"] == 0
