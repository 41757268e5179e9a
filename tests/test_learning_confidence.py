"""Optimism to explore, pessimism to exploit: lower confidence bounds, weighted transfer, the plateau.

The physics records behind these options: all-out optimism tries each of several hundred
(state, action) pairs about once, so the model's best cycle rests on single tries, often
lucky ones (a greedy rate of 0.47 rad/step on the model for a gait that turns 0.39); a
transferred model's single observations, re-priced for the new task, are believed the same
way (the frozen turn-cw policy rested on a one-observation self-loop).  The lock world of
``tests/learning_fake.py`` gets a lucky pair for this: a self-loop at the start state whose
first try turns +0.6 rad and every later one −0.2.
"""

from __future__ import annotations

import pytest
from learning_fake import (
    LOCK_ACTIONS,
    LOCK_ENTER,
    LOCK_KEY,
    LOCK_LUCKY,
    LOCK_RING,
    LOCK_START,
    LockBackend,
    LockSupervisor,
)

from dedsctl.learning import ActionSpace, Learner, LearnerConfig, TransitionModel, get_task
from dedsctl.learning.metrics import summarize
from dedsctl.learning.value_iteration import confidence_term, value_iteration

STEPS, UNTIL, DECAY = 300, 250, 150


def _config(seed: int = 0, **extra) -> LearnerConfig:
    return LearnerConfig.model_validate(
        {"steps": STEPS, "seed": seed, "schedule": {"decay_steps": DECAY, "explore_until": UNTIL}, **extra}
    )


def _supported_ring_and_a_lucky_loop(tries: int = 20) -> TransitionModel:
    """The ring walked ``tries`` times (+0.4 rad a step) and the start's lucky loop tried once (+0.6)."""
    m = TransitionModel(LockSupervisor.predicates)
    for _ in range(tries):
        m.record(LOCK_START, LOCK_ENTER, LOCK_RING[0], -0.05)
        for i, s in enumerate(LOCK_RING):
            m.record(s, LOCK_KEY[s], LOCK_RING[(i + 1) % 4], 0.4)
    m.record(LOCK_START, LOCK_LUCKY, LOCK_START, 0.6)
    return m


def _learner(model: TransitionModel, **extra) -> Learner:
    lr = Learner(LockBackend(0), ActionSpace(LockSupervisor()), get_task("turn-ccw"), _config(**extra), model)
    lr.start_state = LOCK_START
    lr.plan()
    return lr


def test_confidence_term_is_a_bound_that_shrinks_with_tries():
    assert confidence_term(0.0, 0.0, 1) == 0.0
    assert confidence_term(0.5, 0.0, 4) == pytest.approx(0.25)
    assert confidence_term(0.0, 0.5, 4) == pytest.approx(-0.25)
    assert confidence_term(0.0, 0.5, 0.25) == pytest.approx(-1.0)  # a weighted, transferred single try


@pytest.mark.parametrize("lcb_c", [0.0, 0.5])
def test_pessimism_does_not_rest_on_a_one_sample_lucky_pair(lcb_c):
    """On the means the greedy and the frozen policy take the loop tried once; under the bound, the ring."""
    lr = _learner(_supported_ring_and_a_lucky_loop(), lcb_c=lcb_c)
    lucky_is_best_on_the_means = lcb_c == 0.0
    assert (lr.greedy_action(LOCK_START) == LOCK_LUCKY) == lucky_is_best_on_the_means
    action, _ = lr.choose(LOCK_START, 0.0, evaluating=True)  # freezes the evaluation policy
    assert (action == LOCK_LUCKY) == lucky_is_best_on_the_means
    if lcb_c:
        assert action == LOCK_ENTER and all(lr.frozen_policy[s] == LOCK_KEY[s] for s in LOCK_RING)
        # the pessimistic values are the Bellman fixed point on r̄ − β/√n
        beta = lr.penalty()
        vi = value_iteration(lr.model, 0.9, is_terminal=lr._terminal, allowed=lr.actions.names, penalty=beta)
        assert lr.planner.v[LOCK_START] == pytest.approx(vi.v[LOCK_START], abs=1e-6)
        # with support, the lucky loop wins again: the bound is about evidence, not about the loop
        lr2 = _learner(_supported_ring_and_a_lucky_loop(), lcb_c=lcb_c)
        for _ in range(40):
            lr2.model.record(LOCK_START, LOCK_LUCKY, LOCK_START, 0.6)
        lr2.plan()
        assert lr2.greedy_action(LOCK_START) == LOCK_LUCKY


def test_pessimism_never_prefers_an_untried_action_to_every_tried_one():
    """Under the bound every tried pair may be worth < 0 = q_init; a greedy step still takes a tried one."""
    m = TransitionModel(LockSupervisor.predicates)
    m.record(LOCK_START, "a1", LOCK_START, 0.05)
    m.record(LOCK_START, LOCK_ENTER, LOCK_RING[0], -0.05)
    lr = _learner(m, lcb_c=2.0)
    assert lr.model.q(LOCK_START, "a1") < 0.0
    assert lr.greedy_action(LOCK_START) in ("a1", LOCK_ENTER)
    assert lr.exploit_names(LOCK_START) == sorted(["a1", LOCK_ENTER], key=LOCK_ACTIONS.index)


def _lock_run(seed: int, lucky: bool = False, **extra) -> tuple[Learner, dict]:
    cfg = _config(seed, **extra)
    actions = ActionSpace(LockSupervisor())
    lr = Learner(LockBackend(seed, lucky=lucky), actions, get_task("turn-ccw"), cfg)
    lr.run()
    s = summarize(lr.records, lr.model, actions, lr.policy(), lr.start_state, cfg.window,
                  gait_rate=cfg.gait_rate, gait_confirm=cfg.gait_confirm)
    return lr, s


#: Measured: 57-108 steps with and without the bound (optimism finds the ring; the bound only exploits).
LOCK_BOUND = 200


@pytest.mark.parametrize("lucky", [False, True])
@pytest.mark.parametrize("seed", [0, 1])
def test_pessimistic_exploitation_still_finds_the_best_cycle_behind_the_deceptive_loop(seed, lucky):
    lr, s = _lock_run(seed, lucky, lcb_c=1.0)
    assert s["gait_found"] and s["steps_to_gait"] <= LOCK_BOUND, s["steps_to_gait"]
    assert s["eval_rad_per_step"] >= 0.30 and s["safety_violations"] == 0
    assert s["policy_to_best_ratio"] >= 0.95
    assert all(lr.frozen_policy[x] == LOCK_KEY[x] for x in LOCK_RING)
    if lucky:  # the lucky loop was tried, and the frozen policy does not take it
        assert lr.model.count(LOCK_START, LOCK_LUCKY) >= 1 and lr.frozen_policy[LOCK_START] == LOCK_ENTER


def test_transferred_observations_count_for_less_in_the_bounds():
    source = _supported_ring_and_a_lucky_loop(tries=4)
    model = TransitionModel(LockSupervisor.predicates).with_counts_of(source)
    for x, a, y, _ in model.triples():
        model.set_reward_sum(x, a, y, source.mean_reward(x, a, y))
    lr = _learner(model, lcb_c=0.5, transfer_weight=0.25)
    sup = lr.support()
    assert sup is not None and sup[(LOCK_START, LOCK_LUCKY)] == pytest.approx(0.25)
    assert sup[(LOCK_RING[0], LOCK_KEY[LOCK_RING[0]])] == pytest.approx(1.0)
    # own tries count fully: one own try of the ring's first pair adds 1, not 0.25
    lr.own_tries[(LOCK_RING[0], LOCK_KEY[LOCK_RING[0]])] = 1
    lr.model.record(LOCK_RING[0], LOCK_KEY[LOCK_RING[0]], LOCK_RING[1], 0.4)
    assert lr.support()[(LOCK_RING[0], LOCK_KEY[LOCK_RING[0]])] == pytest.approx(1 + 0.25 * 4)
    # weight 1, or nothing transferred: the counts themselves
    assert _learner(model, lcb_c=0.5).support() is None
    fresh = Learner(LockBackend(0), ActionSpace(LockSupervisor()), get_task("turn-ccw"),
                    _config(transfer_weight=0.25))
    fresh.run(until=20)
    assert fresh.support() is None


def test_a_transferred_single_observation_is_not_what_the_frozen_policy_rests_on():
    """The recorded turn-cw transfer failure, in small: the loop seen once in the source run."""
    source = _supported_ring_and_a_lucky_loop(tries=3)
    model = TransitionModel(LockSupervisor.predicates).with_counts_of(source)
    for x, a, y, _ in model.triples():
        model.set_reward_sum(x, a, y, source.mean_reward(x, a, y))
    trusting = _learner(model, lcb_c=0.5)  # a transferred try counts as an own one: 3 vs 1 is too close
    weighted = _learner(model, lcb_c=0.5, transfer_weight=0.25)
    assert trusting.choose(LOCK_START, 0.0, evaluating=True)[0] == LOCK_LUCKY
    assert weighted.choose(LOCK_START, 0.0, evaluating=True)[0] == LOCK_ENTER


def test_plateau_ends_all_out_optimism_early_and_records_it():
    lr, _ = _lock_run(0, optimism_end="plateau", optimism_patience=30)
    end = lr.optimism_ended_at
    assert end is not None and end < DECAY
    assert all(r["explored"] for r in lr.records[:end])
    assert all(r["epsilon"] == lr.config.schedule.floor for r in lr.records[end:UNTIL])
    assert any(not r["explored"] for r in lr.records[end:UNTIL])
    # the step at which it ended round-trips through the checkpoint
    again = Learner(LockBackend(0), lr.actions, lr.task, lr.config)
    again.load_state_dict(lr.state_dict())
    assert again.optimism_ended_at == end
    # the default keeps every step of the decay optimistic
    lr_decay, _ = _lock_run(0)
    assert lr_decay.optimism_ended_at is None
    assert all(r["explored"] for r in lr_decay.records[:DECAY])


def test_a_short_plateau_is_allowed_to_miss_the_lock_and_says_so():
    """The lock pays nothing until its fourth state: a patience shorter than that walk stops too soon.

    This is the plateau rule's known weakness (a deceptive world shows no rise while the
    walk to the best cycle is under way); a miss must count as all the run's steps.
    """
    lr, s = _lock_run(0, lucky=True, optimism_end="plateau", optimism_patience=30)
    assert lr.optimism_ended_at is not None and lr.optimism_ended_at < 60  # measured: 34
    assert not s["gait_found"] and s["steps_to_gait"] == STEPS
