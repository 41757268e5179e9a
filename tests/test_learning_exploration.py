"""Exploration and planning on fake worlds: the stale self-loop, the deceptive lock, steps_to_gait.

The recorded quadruped failure: the greedy policy repeated a slow self-loop while the
run's own model knew a fast cycle.  On-line Q-learning evaluates the loop it keeps
taking and leaves the rarely taken cycle underestimated; planning on p̂ fixes that
mechanism.  The lock world (tests/learning_fake.py) adds the exploration half: a
self-loop that pays best in the start state, and a ring of four states that only one
action in eight advances, so the best cycle is never seen by random actions.
"""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from learning_fake import LOCK_KEY, LOCK_RING, LOCK_START, LockBackend, LockSupervisor

from dedsctl.errors import UserError
from dedsctl.learning import ActionSpace, Learner, LearnerConfig, TransitionModel, get_task, value_iteration
from dedsctl.learning import run as runmod
from dedsctl.learning.metrics import greedy_rate_on_model, steps_to_gait, summarize
from dedsctl.learning.planning import Planner
from dedsctl.learning.value_iteration import Optimism

RING = ["A", "B", "C", "D"]


def _td(m: TransitionModel, x: str, a: str, y: str, r: float) -> None:
    """The paper's update on one observed transition (next value: max over what was tried in y)."""
    nxt = max([*m.tried(y).values(), 0.0])
    m.update(x, a, y, r, nxt, 0.2, 0.9, None, True)


def _stale_model() -> TransitionModel:
    """60 self-loops at A (+0.05 rad), then two laps of the ring A→B→C→D→A (+0.2 rad each)."""
    m = TransitionModel(("p",))
    for _ in range(60):
        _td(m, "A", "loop", "A", 0.05)
    for _ in range(2):
        for i, s in enumerate(RING):
            _td(m, s, "go", RING[(i + 1) % 4], 0.2)
    return m


def test_on_line_values_lag_the_model_and_planning_fixes_it():
    m = _stale_model()
    # Q-learning alone: the loop it kept taking is valued above the cycle it has seen twice.
    assert m.q("A", "loop") > m.q("A", "go")
    never = lambda _s: False  # noqa: E731
    allowed = {"A": ["go", "loop"], "B": ["go"], "C": ["go"], "D": ["go"]}
    planner = Planner("vi", 0.9, never, lambda s: allowed.get(s, []))
    planner.update(m, None, None)
    m.assign_q3(planner.exploitation_q3(m))
    assert m.q("A", "go") > m.q("A", "loop")
    # the planned values are the Bellman fixed point on p̂: V(A) = 0.2 / (1 − γ)
    assert planner.v["A"] == pytest.approx(2.0, abs=1e-6)
    rate = greedy_rate_on_model(m, {s: "go" for s in RING}, "A", lambda _s: True)
    assert rate == pytest.approx(0.2, abs=1e-9)


def test_prioritized_sweeping_reaches_the_fixed_point_of_value_iteration():
    m = _stale_model()
    never = lambda _s: False  # noqa: E731
    names = lambda s: ["go", "loop"] if s == "A" else ["go"]  # noqa: E731
    sweep = Planner("sweep", 0.9, never, names, budget=10_000)
    sweep.update(m, None, None)  # the first update is a full value iteration
    _td(m, "A", "loop", "A", 0.05)
    for _ in range(3):  # then only sweeps from the changed state
        sweep.update(m, "A", None)
    vi = value_iteration(m, 0.9, is_terminal=never, allowed=names)
    for s in RING:
        assert sweep.v[s] == pytest.approx(vi.v[s], abs=1e-3)


def test_optimism_values_unknown_pairs_and_bonus_in_closed_form():
    m = TransitionModel(("p",))
    for _ in range(4):
        m.record("A", "stay", "A", 0.1)
    names = lambda s: ["stay", "new"]  # noqa: E731
    # "new" untried: A is worth the unknown value; without optimism only the known loop counts
    vi = value_iteration(m, 0.5, allowed=names, optimism=Optimism(unknown_value=3.0))
    assert vi.v["A"] == pytest.approx(3.0)
    assert value_iteration(m, 0.5, allowed=names).v["A"] == pytest.approx(0.1 / 0.5)
    # a bonus β/√n on the known loop: V = (0.1 + 0.4/2) / (1 − 0.5) when nothing is unknown
    vi = value_iteration(m, 0.5, allowed=lambda s: ["stay"], optimism=Optimism(unknown_value=0.0, bonus=0.4))
    assert vi.v["A"] == pytest.approx((0.1 + 0.2) / 0.5)


@given(
    st.lists(
        st.tuples(st.sampled_from("ABC"), st.sampled_from("xy"), st.sampled_from("ABC"), st.floats(-1, 1)),
        min_size=1,
        max_size=30,
    )
)
@settings(max_examples=40, deadline=None)
def test_planned_greedy_policy_is_optimal_on_the_model(obs):
    """After planning, acting greedily on Q is value iteration's optimal policy on the same model."""
    m = TransitionModel(("p",))
    for x, a, y, r in obs:
        m.record(x, a, y, r)
    never = lambda _s: False  # noqa: E731
    tried = lambda s: sorted(a for xx, a in m.pairs() if xx == s)  # noqa: E731
    planner = Planner("vi", 0.9, never, tried)
    planner.update(m, None, None)
    m.assign_q3(planner.exploitation_q3(m))
    vi = value_iteration(m, 0.9, is_terminal=never, allowed=tried)
    for s in m.states():
        if tried(s):
            assert max(m.q(s, a) for a in tried(s)) == pytest.approx(vi.v[s], abs=1e-6)


# --------------------------------------------------------------------------- the lock world
STEPS, UNTIL = 300, 250


def _lock_run(explore: str, plan: str, seed: int, **extra) -> tuple[Learner, dict]:
    cfg = LearnerConfig.model_validate(
        {
            "steps": STEPS,
            "seed": seed,
            "explore": explore,
            "plan": plan,
            "schedule": {"decay_steps": 150, "explore_until": UNTIL},
            **extra,
        }
    )
    actions = ActionSpace(LockSupervisor())
    lr = Learner(LockBackend(seed), actions, get_task("turn-ccw"), cfg)
    lr.run()
    s = summarize(
        lr.records,
        lr.model,
        actions,
        lr.policy(),
        lr.start_state,
        cfg.window,
        gait_rate=cfg.gait_rate,
        gait_confirm=cfg.gait_confirm,
    )
    return lr, s


#: Optimism tries each of the 40 pairs once, walking the ring as far as it knows it: the best cycle
#: is in the model well within this many steps (≈ 60–120 measured).
LOCK_BOUND = 200


@pytest.mark.parametrize(("explore", "plan"), [("rmax", "vi"), ("ucb", "vi"), ("ucb", "sweep")])
@pytest.mark.parametrize("seed", [0, 1])
def test_optimism_finds_the_best_cycle_behind_the_deceptive_loop(explore, plan, seed):
    lr, s = _lock_run(explore, plan, seed)
    assert s["gait_found"] and s["steps_to_gait"] <= LOCK_BOUND, s["steps_to_gait"]
    assert s["eval_rad_per_step"] >= 0.30 and s["safety_violations"] == 0
    assert s["policy_to_best_ratio"] >= 0.95
    assert all(lr.frozen_policy[x] == LOCK_KEY[x] for x in LOCK_RING)


def test_optimism_through_decay_off_mixes_greedy_steps_into_the_decay():
    lr, _ = _lock_run("ucb", "vi", 0, optimism_through_decay=False)
    decay = lr.records[: lr.config.schedule.decay_steps]
    greedy = sum(not r["explored"] for r in decay)
    assert 0 < greedy < len(decay)
    lr_on, _ = _lock_run("ucb", "vi", 0)
    assert all(r["explored"] for r in lr_on.records[: lr_on.config.schedule.decay_steps])


@pytest.mark.parametrize("plan", ["none", "vi"])
def test_paper_egreedy_is_allowed_to_miss_the_lock_and_is_counted_honestly(plan):
    """ε-greedy completes the ring with probability ≈ 8^-4 per try: it may fail here, and does.

    What must hold either way: a miss counts as all the run's steps, never as "no figure".
    """
    lr, s = _lock_run("egreedy", plan, 0)
    assert s["safety_violations"] == 0
    if not s["gait_found"]:
        assert s["steps_to_gait"] == STEPS
        assert s["eval_rad_per_step"] < 0.30 or any(
            r["greedy_rate"] is None or r["greedy_rate"] < s["gait_rate"] for r in lr.records[-1:]
        )
    # it does learn the start state's loop (the deceptive local optimum) or better
    assert lr.frozen_policy[LOCK_START] in ("a0", "a1")


# --------------------------------------------------------------------------- steps_to_gait
def _recs(rates):
    return [{"greedy_rate": g} for g in rates]


def test_steps_to_gait_is_the_first_step_after_which_the_rate_stays():
    rates = [None, 0.1, 0.33, 0.2, 0.33, 0.34, 0.35]
    assert steps_to_gait(_recs(rates), 0.31, 0.324, 0.30) == (5, True)
    # not confirmed by the evaluation, or never reached: all steps
    assert steps_to_gait(_recs(rates), 0.29, 0.324, 0.30) == (7, False)
    assert steps_to_gait(_recs([0.1, 0.2]), 0.31, 0.324, 0.30) == (2, False)
    assert steps_to_gait(_recs(rates), None, 0.324, 0.30) == (7, False)


def test_optimism_without_a_planner_is_a_user_error_and_plan_every_alone_means_vi():
    with pytest.raises(UserError, match="explore=rmax values actions by planning"):
        runmod.learner_config({"explore": "rmax", "plan": "none"})
    assert runmod.learner_config({"plan_every": 5}).plan == "vi"
    assert runmod.learner_config({"explore": "egreedy", "plan": "none"}).plan == "none"
