"""The Q update, p̂, the exploration schedule and tasks, against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from learning_fake import ToyBackend
from pydantic import ValidationError

from dedsctl.backends.base import StepResult
from dedsctl.errors import UserError
from dedsctl.learning import EpsilonSchedule, LinearTask, TransitionModel, get_task, register_task, task_names

ACTS = ["L", "R", "H"]


def test_q_update_and_p_hat_by_hand():
    m = TransitionModel(("a", "b"))
    alpha, gamma = 0.5, 0.9
    # 1) 01 -L-> 10, r = 0.4, nothing known about 10: target 0.4 -> Q3 = 0.2, p̂ = 1
    nv = m.max_q("10", ACTS)
    assert nv == 0.0
    td = m.update("01", "L", "10", 0.4, nv, alpha, gamma)
    assert td == pytest.approx(0.4)
    assert m.q3("01", "L", "10") == pytest.approx(0.2)
    assert m.p_hat("01", "L") == {"10": 1.0}
    assert m.q("01", "L") == pytest.approx(0.2)
    # 2) 01 -L-> 01 (slip), r = 0: max_b Q(01, b) = 0.2 (L) -> Q3 = 0.5 * 0.9 * 0.2 = 0.09
    nv = m.max_q("01", ACTS)
    assert nv == pytest.approx(0.2)
    m.update("01", "L", "01", 0.0, nv, alpha, gamma)
    assert m.q3("01", "L", "01") == pytest.approx(0.09)
    assert m.p_hat("01", "L") == {"10": 0.5, "01": 0.5}
    assert m.q("01", "L") == pytest.approx(0.5 * 0.2 + 0.5 * 0.09)
    # 3) 01 -L-> 10 again, r = 0.4, target 0.4 + 0.9 * 0 -> Q3 = 0.2 + 0.5 (0.4 - 0.2) = 0.3; p̂ = 2/3, 1/3
    m.update("01", "L", "10", 0.4, m.max_q("10", ACTS), alpha, gamma)
    assert m.q3("01", "L", "10") == pytest.approx(0.3)
    assert m.p_hat("01", "L")["10"] == pytest.approx(2 / 3)
    assert m.q("01", "L") == pytest.approx(2 / 3 * 0.3 + 1 / 3 * 0.09)
    assert m.count("01", "L") == 3 and m.count("01", "L", "10") == 2
    assert m.mean_reward("01", "L", "10") == pytest.approx(0.4)
    # 4) negative value: R known bad, so max prefers untried (q_init = 0) over it
    q01 = 2 / 3 * 0.3 + 1 / 3 * 0.09
    m.update("10", "R", "01", -0.4, m.max_q("01", ACTS), alpha, gamma)
    assert m.q("10", "R") == pytest.approx(0.5 * (-0.4 + 0.9 * q01))
    assert m.max_q("10", ACTS) == 0.0
    assert m.max_q("10", ["R"]) == pytest.approx(m.q("10", "R"))
    assert m.max_q("00", []) == 0.0


def test_visit_count_step_size():
    """max(α, 1/n): the first observation sets the value to the target, later ones average, then α."""
    m = TransitionModel(("a", "b"))
    targets = [1.0, 0.0, 0.5, 1.0, 1.0, 0.0, 1.0]
    expect = 0.0
    for n, r in enumerate(targets, start=1):
        m.update("01", "L", "10", r, 0.0, 0.2, 0.9, min_visit_rate=True)
        expect += max(0.2, 1.0 / n) * (r - expect)
        assert m.q3("01", "L", "10") == pytest.approx(expect)
    # n ≤ 5: the running mean of the targets
    m2 = TransitionModel(("a", "b"))
    for r in targets[:5]:
        m2.update("01", "L", "10", r, 0.0, 0.2, 0.9, min_visit_rate=True)
    assert m2.q3("01", "L", "10") == pytest.approx(sum(targets[:5]) / 5)
    m.update("01", "R", "11", 0.7, 0.0, 0.2, 0.9, min_visit_rate=True)
    assert m.q3("01", "R", "11") == pytest.approx(0.7)


def test_greedy_breaks_ties_at_random_and_prefers_best():
    m = TransitionModel(("a", "b"))
    rng = np.random.default_rng(0)
    picks = {m.greedy("01", ACTS, rng) for _ in range(100)}
    assert picks == set(ACTS)
    m.update("01", "R", "11", 1.0, 0.0, 1.0, 0.9)
    assert {m.greedy("01", ACTS, rng) for _ in range(20)} == {"R"}


def test_model_round_trips_and_transfers_counts():
    m = TransitionModel(("a", "b"))
    m.update("01", "L", "10", 0.4, 0.0, 0.5, 0.9, {"yaw_change": 0.4, "body_height": 0.1})
    m.update("01", "L", "01", 0.0, 0.1, 0.5, 0.9, {"yaw_change": 0.0})
    m2 = TransitionModel.from_dict(m.to_dict())
    assert m2.to_dict() == m.to_dict()
    assert m2.q("01", "L") == pytest.approx(m.q("01", "L"))
    t = TransitionModel(("a", "b")).with_counts_of(m)
    assert t.p_hat("01", "L") == m.p_hat("01", "L")
    assert t.q3("01", "L", "10") == 0.0 and t.mean_reward("01", "L", "10") == 0.0
    assert t.mean_measurements("01", "L", "10")["yaw_change"] == pytest.approx(0.4)


def test_epsilon_schedule():
    assert EpsilonSchedule().decay_steps == 300  # the measured default (docs/results.md, issue 9)
    s = EpsilonSchedule(decay_steps=500)
    assert s.epsilon(0) == 1.0
    assert s.epsilon(500) == pytest.approx(0.1)
    assert s.epsilon(250) == pytest.approx(math.sqrt(0.1))  # geometric: halfway in log space
    assert s.epsilon(999) == pytest.approx(0.1)
    assert s.epsilon(1000) == 0.0 and s.in_evaluation(1000) and not s.in_evaluation(999)
    lin = EpsilonSchedule(kind="linear", decay_steps=100, floor=0.2, explore_until=None)
    assert lin.epsilon(50) == pytest.approx(0.6)
    assert lin.epsilon(10**6) == pytest.approx(0.2)
    with pytest.raises(ValidationError):
        EpsilonSchedule(start=0.1, floor=0.5)
    with pytest.raises(ValidationError):
        EpsilonSchedule(start=1.5)


def _step(dyaw: float) -> StepResult:
    return StepResult(state="01", action="L", next_state="10", yaw_change=dyaw, body_height=0.12, tilt=0.0,
                      converged=True, fell=False, sim_steps=1, wall_time=0.0)


def test_tasks_signs_and_registry():
    assert get_task("turn-ccw").reward(_step(0.3)) == pytest.approx(0.3)
    assert get_task("turn-cw").reward(_step(0.3)) == pytest.approx(-0.3)
    assert get_task("turn-cw").reward_from_measurements({"yaw_change": 0.2}) == pytest.approx(-0.2)
    with pytest.raises(UserError, match="unknown task 'walk'.*turn-ccw"):
        get_task("walk")
    register_task(LinearTask("test-stand-tall", "reward = body height", {"body_height": 1.0}), replace=True)
    assert "test-stand-tall" in task_names()
    assert get_task("test-stand-tall").reward(_step(0.0)) == pytest.approx(0.12)
    f = get_task("learning_fake:abs_yaw")
    assert f.reward(_step(-0.5)) == pytest.approx(0.5)
    with pytest.raises(UserError, match="cannot load task"):
        get_task("no_such_module_xyz:f")


def test_toy_backend_is_a_backend():
    """It has the protocol's members *and* keeps its contract: observed states chain, falls are judged."""
    from learning_fake import RING, FakeComposite

    from dedsctl.backends.base import Backend, Observation, StepResult, judge_step

    be = ToyBackend(seed=1, hold_falls=True)
    assert isinstance(be, Backend)
    obs = be.reset(seed=1)
    assert isinstance(obs, Observation) and obs.state in RING and be.predicates == ("a", "b")
    for name in ("L", "L", "R", "H"):
        before = be.observe()
        res = be.execute(FakeComposite(name))
        assert isinstance(res, StepResult) and res.state == before.state and res.action == name
        assert be.observe().state == res.next_state  # the next action starts where this one ended
        assert be.observe().yaw == pytest.approx(before.yaw + res.yaw_change)
        verdict = judge_step(res, lambda s: s in RING, reset_on_violation=True)
        assert verdict.fell == (name == "H") and verdict.violation == verdict.reset == (name == "H")
    be.close()
    assert be.closed
