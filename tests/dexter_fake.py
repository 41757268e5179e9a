"""A Dexter stage without physics, for the evaluation, stage-run and curriculum tests.

``FakeSession`` plays stage 1 (p_saccade, p_track): the experimenter presents in the episodes whose
seed is not a multiple of 3; a track-containing action makes p_track 1 if something is presented
(else −), a saccade makes p_saccade 1 and turns the head to ``DIRECTION`` when something is
presented.  ``fake_train`` is a stand-in for mmi's ``train()`` with its documented signature and
records: it plays ``settings.episodes`` episodes of a fixed two-rule policy and pays 1 where track
converges (what the MMI pays a first track of an entity), calling ``on_episode`` before each reset.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import numpy as np

from dedsctl.backends.programs import Persistence

DIRECTION = (0.8, -0.1)
TRACK = "track(motion)->head"
SACCADE = "saccade(head)->head"


class FakeWorld:
    def __init__(self) -> None:
        self.tick_hooks: list[Any] = []
        self.q = np.zeros(11)

    def snapshot(self) -> Any:
        q = self.q.copy()
        return SimpleNamespace(q=q, blobs={}, fingerprint=lambda: tuple(float(v) for v in q))


class FakeBody:
    def __init__(self) -> None:
        pans = np.linspace(-1.2, 1.2, 13)
        tilts = np.linspace(-0.5, 1.1, 9)
        self.saccade_postures = np.array([(p, t) for p in pans for t in tilts])
        self.saccade_weights = np.full(len(self.saccade_postures), 1 / len(self.saccade_postures))
        self.cols = {"head": np.array([0, 1])}
        self.law_settings = SimpleNamespace(reach_feature="saturated")

    def select_blob(self, state: Any, feature: str) -> Any:
        return None

    def diagnostics(self, predicates: Any, state: Any) -> dict[str, Any]:
        return {}


class FakeSession:
    def __init__(self, *args: Any, **kw: Any) -> None:
        self.world = FakeWorld()
        self.body = FakeBody()
        self.settings = SimpleNamespace(raw={"experimenter": {"stage1": {"direction": list(DIRECTION)}}})
        self.programs: dict[str, Any] = {}
        self.sim_steps = 0
        self.resets: list[int] = []
        self.state = {"p_saccade": "X", "p_track": "X"}
        self.present = False
        self.closed = False

    def preview(self, seed: int) -> Any:
        return None  # a fake cannot tell what a reset will present without running it

    def reset(self, seed: int, presentation: float | None = None) -> Any:
        self.resets.append(seed)
        self.present = seed % 3 != 0 if presentation is None else presentation < 2 / 3
        self.state = {"p_saccade": "X", "p_track": "X"}
        self.world.q[:2] = 0.0
        return SimpleNamespace(achievable=self.present, mode="waved" if self.present else "absent")

    def observe(self, predicates: Any) -> dict[str, str]:
        return {b.name: self.state[b.name] for b in predicates}

    def execute(self, action: str) -> dict[str, Any]:
        self.sim_steps += 10
        if "saccade" in action:
            self.state["p_saccade"] = "1"
            if self.present:
                self.world.q[:2] = DIRECTION
        if "track" in action:  # track turns the head onto what is presented
            self.state["p_track"] = "1" if self.present else "-"
            if self.present:
                self.world.q[:2] = DIRECTION
        return {"converged": True, "sim_steps": 10}

    def close(self) -> None:
        self.closed = True


@dataclass
class Record:
    episode: int
    seed: int
    achievable: bool
    actions: int
    reward: float
    rewarded: bool
    success: bool
    safety_violations: int
    steps: list[dict[str, Any]] = field(default_factory=list)


def fake_train(session: Any, stage: Any, settings: Any, seed: int, on_episode: Any = None) -> Any:
    policy = {"XX": TRACK, "X-": SACCADE, "1-": TRACK}
    preds = stage.predicates
    records = []
    for ep in range(settings.episodes):
        s = seed * 1000 + ep
        p = session.reset(s)
        state = session.observe(preds)
        steps = []
        while len(steps) < settings.cap and state["p_track"] != "1":
            code = "".join(state[b.name] for b in preds)
            action = policy.get(code, TRACK)
            session.execute(action)
            nxt = session.observe(preds)
            reward = 1.0 if nxt["p_track"] == "1" else 0.0
            steps.append({"state": code, "action": action, "next": "".join(nxt[b.name] for b in preds),
                          "reward": reward, "entity": "ball" if reward else None})
            state = nxt
        rec = Record(ep, s, p.achievable, len(steps), sum(x["reward"] for x in steps),
                     any(x["reward"] for x in steps), state["p_track"] == "1", 0, steps)
        records.append(rec)
        if on_episode is not None:
            on_episode(rec)
    finals = [("1" if r.success else "-") for r in records]
    return SimpleNamespace(q={}, greedy=policy, episodes=records, program_outcomes={},
                           goal_outcomes={v: finals.count(v) for v in "-01"}, persistence=Persistence())


def install_stand_in(monkeypatch: Any) -> Any:
    """mmi's train() and program writer replaced by the stand-in (no physics); returns the stage module."""
    import json

    from dedsctl.learning import stage

    monkeypatch.setattr(stage, "open_session", lambda *a: FakeSession())
    monkeypatch.setattr(stage, "train", fake_train)
    monkeypatch.setattr(stage, "write_program", lambda path, stage, result, posture=None, held=None:
                        path.write_text(json.dumps({"policy": result.greedy})))
    return stage
