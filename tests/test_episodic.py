"""Episodic tabular Q(s, a) paid by the MMI, in a toy world without physics: the one-step update against
a hand computation and an independent replay, ε-greedy only over enabled actions, seeded runs, and the
optimal 2-step chain learned in 25 episodes."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace as NS

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dedsctl.errors import UserError
from dedsctl.learning.episodic import (
    EpisodicSettings,
    LearningStage,
    action_tries,
    choose,
    episode_seed,
    frozen_policy,
    greedy_policy,
    persistence,
    presentation_strata,
    q_update,
    ranked_policy,
    repeatable,
    spec_feedback,
    stuck_actions,
    train,
)
from dedsctl.spec import loads_spec
from dedsctl.synthesis import synthesize

TOY = """
name: toy
resources:
  r: [r]
laws:
  a: {input: {type: r, size: 1}, output: {type: r, size: 1}, feedback: indirect, effects: [p_b]}
  b: {input: {type: r, size: 1}, output: {type: r, size: 1}, feedback: direct, effects: [p_a]}
predicates:
  p_a: {law: a, input: [r], values: four}
  p_b: {law: b, input: [r], values: four}
concurrency: 1
"""
A, B = "a(r)->r", "b(r)->r"
C = "a(r)->r ◁ b(r)->r"  # a third action name (the composites of the toy spec are not needed here)


def toy_stage(supervisor=None) -> LearningStage:
    spec = loads_spec(TOY)
    preds = tuple(
        NS(name=p, law=d.law, inputs=tuple(d.input), program=None) for p, d in spec.predicates.items()
    )
    return LearningStage(
        1,
        "Toy",
        spec,
        Path("toy.yaml"),
        preds,
        (A, B),
        "p_b",
        supervisor or synthesize(spec),
        spec_feedback(spec),
    )


class ChainWorld:
    """a (indirect) prepares the object; b (direct) converges on it only after a: the 2-step chain a, b.
    b without a reads − (no reference); with ``trap`` it also loses the object for the episode."""

    programs: dict = {}

    def __init__(self, trap: bool = False) -> None:
        self.trap = trap

    def reset(self, seed: int, presentation=None):
        self.lost = False
        self.state = {"p_a": "X", "p_b": "X"}
        self.seeds = getattr(self, "seeds", []) + [seed]
        return NS(achievable=True)

    def observe(self, preds):
        return {p.name: self.state[p.name] for p in preds}

    def execute(self, action: str):
        law = action.split("(")[0]
        entity = None
        if law == "a":
            self.state["p_a"] = "1"
        elif self.state["p_a"] == "1" and not self.lost:
            self.state["p_b"], entity = "1", "obj"
        else:
            self.state["p_b"] = "-"
            self.lost = self.trap
        return {
            "converged": True,
            "controllers": [
                {"controller": action, "law": law, "input": ["r"], "bound": action, "entity": entity}
            ],
        }


def test_q_update_by_hand():
    q = {"X0": {A: 0.5}, "10": {A: 2.0, B: -1.0}}
    assert q_update(q, "X0", A, 1.0, "10", [A, B], False, 0.1, 0.8) == pytest.approx(
        0.5 + 0.1 * (1 + 1.6 - 0.5)
    )
    # terminal: no bootstrap
    assert q_update(q, "10", B, 3.0, "11", [A], True, 0.1, 0.8) == pytest.approx(-1.0 + 0.1 * (3.0 + 1.0))
    # only actions enabled at s' count (Q(10, b) is now -0.6, Q(10, a) = 2 is not enabled)
    assert q_update(q, "XX", B, 0.0, "10", [B], False, 0.5, 0.8) == pytest.approx(0.5 * 0.8 * -0.6)
    # an unvisited next state reads 0
    assert q_update(q, "X1", A, 2.0, "--", [A, B], False, 0.1, 0.8) == pytest.approx(0.2)


def replay(episodes, alpha, gamma, stage, mode="backward"):
    """An independent Q-learner over the recorded transitions (the test's own implementation): each
    episode's steps in order, then (``backward``) the same steps once more, last first, or
    (``experience``) every episode so far once more, oldest first, each last first."""
    q: dict[str, dict[str, float]] = {}

    def update(ep, k):
        st_, n = ep.steps[k], len(ep.steps)
        terminal = k == n - 1 and (ep.rewarded or ep.success)
        nxt = [c.name for c in stage.supervisor.enabled(st_["next"]) if c.name in stage.actions]
        best = 0.0 if terminal else max((q.get(st_["next"], {}).get(b, 0.0) for b in nxt), default=0.0)
        old = q.setdefault(st_["state"], {}).get(st_["action"], 0.0)
        q[st_["state"]][st_["action"]] = old + alpha * (st_["reward"] + gamma * best - old)

    for i, ep in enumerate(episodes):
        for k in range(len(ep.steps)):
            update(ep, k)
        for old in {"backward": [ep], "experience": episodes[: i + 1]}.get(mode, []):
            for k in reversed(range(len(old.steps))):
                update(old, k)
    return q


@pytest.mark.parametrize("mode", ["backward", "none", "experience"])
def test_train_matches_an_independent_replay_and_pays_the_chain(mode):
    stage = toy_stage()
    res = train(ChainWorld(), stage, EpisodicSettings(episodes=25, cap=20, replay=mode), seed=7)
    want = replay(res.episodes, 0.1, 0.8, stage, mode)
    for s, row in want.items():
        for a, v in row.items():
            assert res.q[s][a] == pytest.approx(v)
    for ep in res.episodes:
        assert ep.rewarded and ep.success and ep.reward == 1.0 and ep.steps[-1]["entity"] == "obj"
        assert ep.steps[-1]["action"] == B and ep.steps[-1]["next"] == "11"
        assert all(s["reward"] == 0.0 for s in ep.steps[:-1])
    assert res.goal_outcomes == {"-": 0, "0": 0, "1": 25}


def test_backward_replay_carries_one_episode_s_reward_to_its_first_action():
    """One paid episode, a forced first (only a is enabled at XX), then a until b is drawn: on-line only
    Q(1X, b) learns; replayed last first, Q(XX, a) gets α γ max Q(1X) from the same episode."""
    stage = toy_stage()
    stage = replace(stage, supervisor=OnlyA(stage.supervisor))
    on = train(ChainWorld(), stage, EpisodicSettings(episodes=1, replay="none"), seed=2)
    back = train(ChainWorld(), stage, EpisodicSettings(episodes=1, replay="backward"), seed=2)
    steps = [s["action"] for s in on.episodes[0].steps]
    assert steps == [s["action"] for s in back.episodes[0].steps] and steps[0] == A and steps[-1] == B
    assert on.q["XX"][A] == 0.0 and on.q["1X"][B] == pytest.approx(0.1)
    assert back.q["1X"][B] == pytest.approx(0.1 + 0.1 * (1 - 0.1))
    assert back.q["XX"][A] == pytest.approx(0.1 * 0.8 * back.q["1X"][B])
    assert "XX" not in on.greedy and back.greedy["XX"] == A  # the flat state has no policy


@pytest.mark.parametrize("seed", range(10))
def test_q_learns_the_optimal_two_step_chain_in_25_episodes(seed):
    """b first loses the object (a trap): only the chain a, b is ever paid, and 25 episodes find it."""
    res = train(ChainWorld(trap=True), toy_stage(), EpisodicSettings(episodes=25), seed=seed)
    assert res.greedy["XX"] == A and res.greedy["1X"] == B
    # and the greedy chain is 2 actions long in the world
    world, preds = ChainWorld(), toy_stage().predicates
    world.reset(0)
    for _ in range(2):
        code = "".join(world.observe(preds).values())
        world.execute(res.greedy[code])
    assert world.state["p_b"] == "1"
    assert res.q["1X"][B] > res.q["XX"][A] > res.q["XX"].get(B, 0.0) == 0.0


@pytest.mark.parametrize("seed", range(3))
def test_without_the_trap_the_shorter_chain_wins_given_time(seed):
    """b, a, b is paid too (γ² against γ for a, b): α = 0.1 needs more than 25 episodes to tell them apart
    (an early lock-in can prefer the longer chain), but Q converges to the shorter one."""
    res = train(ChainWorld(), toy_stage(), EpisodicSettings(episodes=600), seed=seed)
    assert res.greedy["XX"] == A and res.greedy["1X"] == B
    assert res.q["XX"][A] == pytest.approx(0.8, abs=0.05) and res.q["1X"][B] == pytest.approx(1.0, abs=0.01)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 80), st.floats(0.0, 1.0))
def test_the_presentation_schedule_puts_one_uniform_in_each_stratum(seed, n, p):
    """Each episode's uniform lies in [0, 1), one in each [j/n, (j+1)/n); so a decision u < p holds in
    ⌊pn⌋ or ⌈pn⌉ of the n episodes -- counted here against the strata directly."""
    u = presentation_strata(seed, n)
    assert u == presentation_strata(seed, n) and len(u) == n
    assert all(0.0 <= x < 1.0 for x in u)
    assert sorted(int(x * n) for x in u) == list(range(n))
    below = sum(x < p for x in u)
    assert int(np.floor(p * n)) <= below <= int(np.ceil(p * n))


def test_the_presentation_schedule_is_uniform_per_episode_across_seeds():
    """Over many runs an episode's uniform is spread evenly (each episode is distributed as when it
    decides alone), and the presenting episodes are not always the same ones."""
    n, runs = 25, 4000
    u = np.array([presentation_strata(s, n) for s in range(runs)])
    for k in (0, 12, 24):
        counts = np.histogram(u[:, k], bins=10, range=(0.0, 1.0))[0]
        assert counts.min() > 0.8 * runs / 10 and counts.max() < 1.2 * runs / 10
    shown = u < 0.25
    assert set(shown.sum(axis=1)) <= {6, 7}
    assert 0.2 < shown[:, 0].mean() < 0.3 and len({tuple(r) for r in shown[:50]}) == 50


class Presented(ChainWorld):
    """Records what each reset was given; the object is there when the schedule says so (u < 0.3) or,
    deciding alone, in a third of the seeds."""

    def reset(self, seed: int, presentation=None):
        self.given = getattr(self, "given", []) + [presentation]
        out = super().reset(seed)
        out.achievable = presentation < 0.3 if presentation is not None else seed % 3 == 0
        return out


def test_training_hands_each_reset_its_episode_s_uniform_and_records_it():
    w = Presented()
    res = train(w, toy_stage(), EpisodicSettings(episodes=20), seed=5)
    assert w.given == presentation_strata(5, 20) == [e.presentation_u for e in res.episodes]
    assert sum(e.achievable for e in res.episodes) == 6  # 0.3 · 20: exactly, where alone it varies
    alone = Presented()
    res = train(alone, toy_stage(), EpisodicSettings(episodes=20, presentations="independent"), seed=5)
    assert alone.given == [None] * 20 and all(e.presentation_u is None for e in res.episodes)
    assert [e.achievable for e in res.episodes] == [e.seed % 3 == 0 for e in res.episodes]


def test_runs_are_seeded_and_episodes_get_their_own_seeds():
    w1, w2 = ChainWorld(), ChainWorld()
    r1 = train(w1, toy_stage(), EpisodicSettings(episodes=5), seed=3)
    r2 = train(w2, toy_stage(), EpisodicSettings(episodes=5), seed=3)
    assert [e.steps for e in r1.episodes] == [e.steps for e in r2.episodes] and r1.q == r2.q
    assert w1.seeds == [e.seed for e in r1.episodes] == [episode_seed(3, k) for k in range(5)]
    assert len(set(w1.seeds)) == 5 and episode_seed(3, 0) != episode_seed(4, 0)


class OnlyA:
    """A supervisor that enables only a at XX (and everything elsewhere): a fake, to watch the chooser."""

    def __init__(self, real):
        self.real = real

    def enabled(self, code):
        got = self.real.enabled(code)
        return [c for c in got if c.name == A] if code == "XX" else got

    def is_admissible(self, code):
        return self.real.is_admissible(code)


def test_epsilon_greedy_picks_only_enabled_actions_in_training():
    stage = toy_stage()
    stage = replace(stage, supervisor=OnlyA(stage.supervisor))
    res = train(ChainWorld(), stage, EpisodicSettings(episodes=25, epsilon=1.0), seed=1)
    firsts = [ep.steps[0] for ep in res.episodes]
    assert all(s["action"] == A for s in firsts) and set(res.q["XX"]) == {A}


@settings(max_examples=200, deadline=None)
@given(
    st.dictionaries(st.sampled_from("abcdef"), st.floats(-10, 10), min_size=0, max_size=6),
    st.lists(st.sampled_from("abcdef"), min_size=1, max_size=6, unique=True),
    st.floats(0, 1),
    st.integers(0, 2**32 - 1),
)
def test_choose_only_returns_enabled_actions(row, enabled, epsilon, seed):
    q = {"s": dict(row)}
    a, how = choose(q, "s", enabled, epsilon, np.random.default_rng(seed))
    assert a in enabled
    if how == "greedy":
        assert q["s"][a] == max(q["s"][b] for b in enabled)


def test_choose_passes_over_actions_that_stayed_unless_every_one_did():
    q = {"s": {A: 2.0, B: 1.0}}
    rng = np.random.default_rng(0)
    assert choose(q, "s", [A, B], 0.0, rng, stayed={A}) == (B, "greedy")
    assert choose(q, "s", [A, B], 0.0, rng, stayed={A, B}) == (A, "greedy")  # all stayed: argmax again
    assert choose(q, "s", [A, B], 0.0, rng, stayed=set()) == (A, "greedy")
    explored = {choose(q, "s", [A, B], 1.0, rng, stayed={A})[0] for _ in range(50)}
    assert explored == {A, B}  # the ε branch stays uniform over every enabled action


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.sampled_from("abcdef"), min_size=1, max_size=6, unique=True),
    st.dictionaries(st.sampled_from("abcdef"), st.integers(0, 5), max_size=6),
    st.integers(0, 2**32 - 1),
)
def test_a_least_tried_epsilon_step_takes_an_enabled_action_taken_least_often(enabled, tries, seed):
    """Brute force apart: the fewest tries among the enabled actions (absent = 0), and the ε step's pick
    has exactly that many."""
    a, how = choose({}, "s", enabled, 1.0, np.random.default_rng(seed), tries=tries)
    fewest = min(tries.get(b, 0) for b in enabled)
    assert how == "explore" and a in enabled and tries.get(a, 0) == fewest


def test_least_tried_exploration_keeps_the_rate_and_draws_uniform_exploration_by_default():
    """``epsilon_draw: uniform`` draws exactly what the paper's ε-greedy drew (the same Generator calls), and
    ``least-tried`` changes which action an ε step takes, not how many steps explore."""
    q = {"s": {A: 1.0, B: 0.0}}
    plain = [choose(q, "s", [A, B], 0.2, np.random.default_rng(s)) for s in range(400)]
    least = [choose(q, "s", [A, B], 0.2, np.random.default_rng(s), tries={A: 7, B: 3}) for s in range(400)]
    assert [how for _, how in plain] == [how for _, how in least]  # the same ε draws
    assert {a for a, how in least if how == "explore"} == {B}
    assert {a for a, how in plain if how == "explore"} == {A, B}
    default = EpisodicSettings()
    assert default.epsilon_draw == "uniform"
    same = [train(ChainWorld(), toy_stage(), EpisodicSettings(episodes=6, epsilon_draw=e), seed=4).episodes
            for e in ("uniform", "uniform")]
    assert [[st_["action"] for st_ in r.steps] for r in same[0]] == [[st_["action"] for st_ in r.steps]
                                                                    for r in same[1]]


def test_least_tried_exploration_balances_the_tries_a_state_gets():
    """ChainWorld trained with every step exploring (ε = 1): least-tried never lets an action of a state
    fall more than one try behind another there, while uniform ε does (so the check can fail)."""
    def spread(draw: str) -> int:
        res = train(ChainWorld(), toy_stage(), EpisodicSettings(episodes=8, epsilon=1.0, epsilon_draw=draw),
                    seed=1)
        counts: dict[str, dict[str, int]] = {}
        for rec in res.episodes:
            for st_ in rec.steps:
                row = counts.setdefault(st_["state"], {a: 0 for a in toy_stage().enabled(st_["state"])})
                row[st_["action"]] += 1
        return max(max(r.values()) - min(r.values()) for r in counts.values())

    assert spread("least-tried") <= 1 < spread("uniform")


def test_an_unknown_exploration_is_refused():
    with pytest.raises(UserError, match="epsilon_draw is one of uniform, least-tried"):
        EpisodicSettings(epsilon_draw="boltzmann")


def test_greedy_policy_breaks_ties_by_row_order_and_has_no_action_where_the_value_is_flat():
    q = {"XX": {A: 0.0, B: 0.0}, "1X": {A: 0.1, B: 0.3}, "10": {A: 0.2, B: 0.2}, "11": {}}
    assert greedy_policy(q) == {"1X": B, "10": A}


def test_the_frozen_policy_passes_over_a_stuck_action():
    """b at X- kept the value it bootstrapped from itself; it never left X-, so the program takes a.  Where
    only stuck actions have value (1-, 0-) the argmax stays: "stuck" is counted over episodes the state
    code cannot tell apart, and an empty row would stop the program where its reward may still be one
    action away.  A stuck action of value is not traded for an unstuck one of value 0 (0-)."""
    q = {"X-": {A: 0.3, B: 0.5}, "1-": {A: 0.1, B: 0.4}, "10": {A: 0.2, B: 0.6}, "0-": {A: 0.0, B: 0.2},
         "11": {A: 0.0, B: 0.0}}
    stays = {"X-": {B}, "1-": {A, B}, "0-": {B}, "11": {A}}
    assert greedy_policy(q, stays) == {"X-": A, "1-": B, "10": B, "0-": B}
    assert greedy_policy(q) == {"X-": B, "1-": B, "10": B, "0-": B}


def test_the_frozen_policy_ranks_valued_actions_by_a_lower_bound():
    """Stage 1 of seed 495 at 1X: track ◁ saccade paid its one try (Q 0.570), track three of six (Q 0.508).
    The bound 0.25 · 1/√n takes track; by Q alone the one lucky try wins.  A clear difference is kept (10:
    0.9 from one try against 0.3 from twenty), equal tries rank by Q, and ties still go by row order."""
    q = {"1X": {A: 0.570, B: 0.508}, "10": {A: 0.9, B: 0.3}, "11": {A: 0.2, B: 0.2}, "0-": {A: 0.0, B: 0.1}}
    tries = {("1X", A): 1, ("1X", B): 6, ("10", A): 1, ("10", B): 20, ("11", A): 3, ("11", B): 3,
             ("0-", A): 40, ("0-", B): 1}
    assert greedy_policy(q, None, tries, 0.25) == {"1X": B, "10": A, "11": A, "0-": B}
    assert greedy_policy(q, None, tries, 0.0) == {"1X": A, "10": A, "11": A, "0-": B}
    assert greedy_policy(q) == greedy_policy(q, None, tries, 0.0)
    # the span scales the bound with the stage's rewards: Q of a stage paying 2 is twice as wide
    q2 = {s: {a: 2 * v for a, v in row.items()} for s, row in q.items()}
    assert greedy_policy(q2, None, tries, 0.25, span=2.0) == greedy_policy(q, None, tries, 0.25)


_rows = st.dictionaries(st.sampled_from("abcde"), st.tuples(st.floats(0, 3), st.integers(1, 60)), min_size=1)


@given(_rows, st.just(0.0) | st.floats(0.01, 2), st.floats(0.5, 3))
@settings(max_examples=300, deadline=None)
def test_the_lower_bound_costs_at_most_c_span_of_value_and_never_takes_a_dominated_action(row, c, span):
    q = {"s": {a: v for a, (v, _) in row.items()}}
    tries = {("s", a): n for a, (_, n) in row.items()}
    got = greedy_policy(q, None, tries, c, span).get("s")
    valued = {a: (v, n) for a, (v, n) in row.items() if v > 0}
    if not valued:
        assert got is None
        return
    v_got, n_got = valued[got]
    assert v_got >= max(v for v, _ in valued.values()) - c * span - 1e-12
    for a, (v, n) in valued.items():  # c > 0: none as valuable and better tried, or vice versa
        assert c == 0 or not (v >= v_got and n >= n_got and (v > v_got or n > n_got)), (a, got)
    # brute force, written apart: the largest v − c·span/√n, then v, then n, then the first in row order
    scores = [(v - c * span / n**0.5, v, n, -i, a) for i, (a, (v, n)) in enumerate(valued.items())]
    assert got == max(scores)[-1]


@given(_rows, st.floats(0, 2), st.floats(0.5, 3), st.sets(st.sampled_from("abcde")))
@settings(max_examples=200, deadline=None)
def test_a_ranking_orders_the_valued_actions_and_starts_with_the_greedy_one(row, c, span, stuck):
    """Brute force, written apart: the candidates are the valued actions not stuck (all valued ones where
    every one is), in decreasing (bound, Q, tries), equal keys in row order; its head is greedy_policy's."""
    q = {"s": {a: v for a, (v, _) in row.items()}}
    tries = {("s", a): n for a, (_, n) in row.items()}
    got = ranked_policy(q, {"s": stuck}, tries, c, span).get("s")
    assert greedy_policy(q, {"s": stuck}, tries, c, span).get("s") == (got[0] if got else None)
    valued = [(a, v, n) for a, (v, n) in row.items() if v > 0]
    kept = [x for x in valued if x[0] not in stuck] or valued
    keyed = sorted(((v - c * span / n**0.5, v, n, -i, a) for i, (a, v, n) in enumerate(kept)), reverse=True)
    assert (got or []) == [k[-1] for k in keyed]


def test_persistence_gives_every_ranked_action_its_tries_in_a_row():
    """The first action's tries are repeatable()'s; each alternative's follow the same Laplace rule, and a
    stuck one (it left in at most 1/cap of its tries) gets one try; a one-action ranking has none."""
    def step(s, a, y):
        return {"state": s, "action": a, "next": y}

    steps = [step("X0-", A, "X0-")] * 3 + [step("X0-", A, "X1-")]  # A: left 1 of 4 -> ⌈6/2⌉ = 3
    steps += [step("X0-", B, "X1-")]  # B: 1 of 1 -> ⌈3/2⌉ = 2
    steps += [step("X0-", C, "X0-")] * 30  # C: stuck -> 1
    held = persistence({"X0-": [A, B, C], "10-": [B]}, [NS(steps=steps)], cap=20)
    assert held.repeat == {"X0-": 3, "10-": 2}
    assert held.alternatives == {"X0-": ((B, 2), (C, 1))}


def test_a_ranked_choice_moves_down_its_ranking_and_starts_again_in_a_new_state():
    from dedsctl.backends.programs import Persistence, RankedChoice

    ch = RankedChoice({"s": A, "t": B}.get, Persistence({"s": 2}, {"s": ((B, 1), (C, 2))}))
    taken = []
    for _ in range(6):
        taken.append(ch.choose("s"))
        ch.stayed()
    assert taken == [A, A, B, C, C, None]
    assert ch.choose("t") == B  # a changed state: its own action
    assert ch.choose("s") == A  # and back: the top again
    ch.stayed()
    ch.stayed()
    assert ch.choose("s") == B
    ch.restart()
    assert ch.choose("s") == A
    assert RankedChoice({}.get, Persistence()).choose("s") is None


def test_frozen_policy_reads_tries_stuck_actions_and_the_span_off_the_episodes():
    def step(s, a, y, r=0.0):
        return {"state": s, "action": a, "next": y, "reward": r}

    eps = [NS(steps=[step("XX", A, "1X"), step("1X", A, "11", 2.0)]),
           NS(steps=[step("XX", B, "1X"), step("1X", B, "1X"), step("1X", B, "11", 2.0)])]
    assert action_tries(eps) == {("XX", A): (1, 1), ("1X", A): (1, 1), ("XX", B): (1, 1), ("1X", B): (2, 1)}
    q = {"XX": {A: 1.0, B: 1.1}, "1X": {A: 1.6, B: 1.5}}
    # 1X: B's second try is worth 2 · 0.25 · (1 − 1/√2) ≈ 0.146 > 0.1; XX: equal tries, Q decides
    assert frozen_policy(q, eps, EpisodicSettings()) == {"XX": B, "1X": B}
    assert frozen_policy(q, eps, EpisodicSettings(lcb_c=0.0)) == {"XX": B, "1X": A}


def test_repeatable_states_are_the_policy_states_whose_action_is_not_stuck():
    """A frozen program takes its action again after it left the state unchanged only where that action
    left the state in more than 1/cap of its tries (it may leave on a later try), up to ⌈(n + 2) / (k + 1)⌉
    tries in a row for n tries of which k left (Laplace's rate); a stuck one is not repeated."""
    def step(s, a, y):
        return {"state": s, "action": a, "next": y}

    steps = [step("1X", A, "1X")] * 3 + [step("1X", A, "11")]  # leaves in 1 of 4: not stuck at cap 20
    steps += [step("0-", B, "0-")] * 21 + [step("0-", B, "1-")]  # 1 of 22: stuck
    steps += [step("X-", A, "0-")]  # always leaves
    eps = [NS(steps=steps)]
    policy = {"1X": A, "0-": B, "X-": A, "XX": B}  # XX: never tried from there (not stuck either)
    assert repeatable(policy, eps, cap=20) == {"1X": 3, "X-": 2, "XX": 2}  # ⌈6/2⌉, ⌈3/2⌉, ⌈2/1⌉
    assert repeatable(policy, eps, cap=4) == {"X-": 2, "XX": 2}  # 1 of 4 ≤ 1/4: stuck at a cap of 4
    assert repeatable({"0-": A}, eps, cap=20) == {"0-": 2}  # A was never tried at 0-
    two_of_eleven = [NS(steps=[step("10-", B, "10-")] * 9 + [step("10-", B, "111")] * 2)]
    assert repeatable({"10-": B}, two_of_eleven, cap=20) == {"10-": 5}  # ⌈13 / 3⌉


@settings(max_examples=60, deadline=None)
@given(st.lists(st.booleans(), min_size=1, max_size=40), st.integers(2, 30))
def test_a_repeat_bound_is_at_least_two_and_within_the_cap(left, cap):
    """Whatever the tries, a repeatable state's bound b satisfies 2 ≤ b ≤ cap and is the mean number of
    tries to leave at Laplace's rate, rounded up (or the cap)."""
    steps = [{"state": "1X", "action": A, "next": "11" if x else "1X"} for x in left]
    bound = repeatable({"1X": A}, [NS(steps=steps)], cap)
    if sum(left) * cap <= len(left):
        assert bound == {}
    else:
        b, n, k = bound["1X"], len(left), sum(left)
        assert 2 <= b <= cap
        assert b == cap or b * (k + 1) >= n + 2 > (b - 1) * (k + 1)


class Flaky(ChainWorld):
    """The cue exists in about half the episodes (from the episode's seed); without it b at 1- holds (1-
    again), and a at 1- always does (p_a is 1 already): both never-leaving, but a's value bootstraps."""

    def reset(self, seed: int, presentation=None):
        out = super().reset(seed)
        self.cue = seed % 2 == 0
        return out

    def execute(self, action: str):
        law, entity = action.split("(")[0], None
        if law == "a":
            self.state["p_a"] = "1"
        elif self.state["p_a"] == "1" and self.cue:
            self.state["p_b"], entity = "1", "obj"
        else:
            self.state["p_b"] = "-"
        ctl = {"controller": action, "law": law, "input": ["r"], "bound": action, "entity": entity}
        return {"converged": True, "controllers": [ctl]}


def greedy_repeats_of_a_stayed_action(records, enabled) -> int:
    """Greedy steps that took an action which had already left that state unchanged in the same episode,
    while some enabled action had not (counted from the records alone)."""
    n = 0
    for rec in records:
        stayed: dict[str, set[str]] = {}
        for step in rec.steps:
            seen = stayed.get(step["state"], set())
            if step["chosen_by"] == "greedy" and step["action"] in seen and not set(enabled) <= seen:
                n += 1
            if step["next"] == step["state"]:
                stayed.setdefault(step["state"], set()).add(step["action"])
    return n


def test_skip_stayed_never_repeats_a_greedy_action_that_left_its_state_unchanged():
    """Flaky: a at 1- always stays, b at 1- stays without the cue.  With ``skip_stayed`` (opt-in) no
    greedy step repeats an action that stayed in the same episode while another had not; without it
    greedy steps do (so the count can fail)."""
    on = off = 0
    for seed in range(6):
        on += greedy_repeats_of_a_stayed_action(
            train(Flaky(), toy_stage(), EpisodicSettings(episodes=12, skip_stayed=True), seed=seed).episodes,
            [A, B])
        off += greedy_repeats_of_a_stayed_action(
            train(Flaky(), toy_stage(), EpisodicSettings(episodes=12, skip_stayed=False), seed=seed).episodes,
            [A, B])
    assert on == 0 and off > 0


def test_stuck_actions_are_those_that_leave_in_at_most_one_try_in_cap():
    def step(s, a, y):
        return {"state": s, "action": a, "next": y}

    steps = [step("X-", B, "X-"), step("X-", A, "1-"), step("1-", B, "11"), step("X-", B, "X-"),
             step("1-", A, "1-"), step("1-", A, "X-")]
    assert stuck_actions([NS(steps=steps)], cap=20) == {"X-": {B}}
    # 22 stays and 1 leave in 23 tries: 1/23 ≤ 1/20, as good as never leaving in a 20-action episode
    many = [step("0-", A, "0-")] * 22 + [step("0-", A, "1-")]
    many += [step("0-", B, "0-")] * 18 + [step("0-", B, "1-")] * 2
    assert stuck_actions([NS(steps=many)], cap=20) == {"0-": {A}}
    assert stuck_actions([NS(steps=many)], cap=5) == {"0-": {A, B}}  # 2 of 20 leave: ≤ 1/5
    livelocks = 0
    for seed in range(40):  # replay: backward -- experience replay livelocks less often (2 of 40 seeds)
        ranked_by_q = EpisodicSettings(episodes=25, replay="backward", lcb_c=0.0)  # the filter alone
        res = train(Flaky(), toy_stage(), ranked_by_q, seed=seed)
        stuck = stuck_actions(res.episodes, 20)
        assert res.greedy == greedy_policy(res.q, stuck)
        for s, a in res.greedy.items():  # a stuck choice only where every valued action is stuck
            if a in stuck.get(s, set()):
                assert all(b in stuck[s] for b, v in res.q[s].items() if v > 0)
        plain = greedy_policy(res.q)
        if plain.get("1-") == A:  # argmax Q would repeat a at 1- to the cap
            livelocks += 1
            b_left = B not in stuck.get("1-", set()) and res.q["1-"].get(B, 0.0) > 0
            assert res.greedy["1-"] == (B if b_left else A)
    assert livelocks >= 4  # 8 of these 40 seeds


@pytest.mark.parametrize(
    "kw",
    [
        {"alpha": 1.5},
        {"gamma": float("nan")},
        {"epsilon": True},
        {"episodes": 0},
        {"cap": 2.5},
        {"catalog_scope": "forever"},
        {"replay": "twice"},
        {"untried_goal": "yes"},
        {"lcb_c": -0.1},
        {"lcb_c": float("inf")},
        {"lcb_c": True},
        {"presentations": "sometimes"},
    ],
)
def test_settings_are_checked(kw):
    with pytest.raises(UserError):
        EpisodicSettings(**kw)


class Unsafe(OnlyA):
    """A supervisor that excludes X- (as a safety constraint would) and enables everything elsewhere."""

    def enabled(self, code):
        return [] if code == "X-" else self.real.enabled(code)

    def is_admissible(self, code):
        return code != "X-"


def test_a_next_state_outside_the_supervisor_is_a_counted_violation_that_ends_the_episode():
    stage = toy_stage()
    stage = replace(stage, supervisor=Unsafe(stage.supervisor))
    res = train(ChainWorld(), stage, EpisodicSettings(episodes=25), seed=2)
    for ep in res.episodes:
        bad = [s for s in ep.steps if s["next"] == "X-"]
        assert ep.safety_violations == len(bad) == sum(s["safety_violation"] for s in ep.steps)
        if bad:  # b first: X-, where nothing is enabled: the episode ends there, unrewarded
            assert ep.steps[-1]["next"] == "X-" and not ep.rewarded
    assert 0 < sum(e.safety_violations for e in res.episodes) < 25


def model_fixpoint(episodes, gamma, stage):
    """The test's own Dyna fixpoint: counts from the recorded steps, then the Bellman update swept by plain
    dict loops until nothing moves (no numpy, no TransitionModel)."""
    counts: dict[tuple[str, str], dict[tuple[str, bool], list[float]]] = {}
    for ep in episodes:
        n = len(ep.steps)
        for k, st_ in enumerate(ep.steps):
            end = k == n - 1 and (ep.rewarded or ep.success)
            row = counts.setdefault((st_["state"], st_["action"]), {})
            cell = row.setdefault((st_["next"], end), [0, 0.0])
            cell[0] += 1
            cell[1] += st_["reward"]
    q = {pair: 0.0 for pair in counts}

    def v(s):
        enabled = [c.name for c in stage.supervisor.enabled(s) if c.name in stage.actions]
        return max((q[(s, a)] for a in enabled if (s, a) in q), default=0.0)

    for _ in range(10_000):
        new = {}
        for pair, outcomes in counts.items():
            total = sum(c for c, _ in outcomes.values())
            new[pair] = sum(c / total * (rs / c + (0.0 if end else gamma * v(y)))
                            for (y, end), (c, rs) in outcomes.items())
        moved = max(abs(new[p] - q[p]) for p in q)
        q = new
        if moved < 1e-13:
            break
    return q


@pytest.mark.parametrize("seed", range(5))
def test_model_replay_is_the_fixpoint_of_the_update_on_the_counts(seed):
    stage = toy_stage()
    res = train(ChainWorld(), stage, EpisodicSettings(episodes=25, replay="model"), seed=seed)
    want = model_fixpoint(res.episodes, 0.8, stage)
    for (s, a), v in want.items():
        assert res.q[s][a] == pytest.approx(v, abs=1e-9)


def model_run(seed):
    """One model-replay run of the toy without the trap, checked; returns the (state, action) pairs tried.

    Without the trap (b, a, b is paid too) on-line Q needs hundreds of episodes to prefer a, b; on the
    model, any pair tried once has its exact value, so 25 episodes rank every tried action rightly: the
    deterministic toy's values are γ^k for a reward k + 1 actions away.  b at X- leaves the state unchanged:
    it is worth γ V(X-), below a there, however often it was chosen first."""
    res = train(ChainWorld(), toy_stage(), EpisodicSettings(episodes=25, replay="model"), seed=seed)
    want = {("XX", A): 0.8, ("XX", B): 0.64, ("1X", B): 1.0, ("X-", A): 0.8, ("X-", B): 0.64, ("1-", B): 1.0}
    tried = {(s["state"], s["action"]) for e in res.episodes for s in e.steps}
    for pair, v in want.items():
        if pair in tried:
            assert res.q[pair[0]][pair[1]] == pytest.approx(v)
    if ("XX", A) in tried:
        assert res.greedy["XX"] == A
    if ("X-", A) in tried:
        assert res.greedy["X-"] == A
    assert all(e.success for e in res.episodes)
    return tried


@pytest.mark.parametrize("seed", range(10))
def test_model_replay_tells_the_shorter_chain_and_never_trusts_a_self_loop(seed):
    model_run(seed)


def test_model_replay_ranks_the_start_in_most_seeds():
    """Over ten seeds a at XX is tried (and then greedy) in at least eight: ε = 0.2 can miss it only if b
    came first and no exploration draw at XX picked a in 24 episodes (0.9^24 ≈ 8 %)."""
    assert sum(("XX", A) in model_run(s) for s in range(10)) >= 8


class GambleWorld:
    """b at the start is a gamble -- with probability ``p`` the object arrives by itself (a handed ball)
    and b converges on it, else nothing changes (a self-loop) -- while a, then b, is a sure 2-step chain.
    With γ = 0.8 and p = 0.15: Q*(XX, a) = 0.8 > Q*(XX, b) = 0.15 + 0.85 · 0.8 · 0.8 ≈ 0.69."""

    programs: dict = {}

    def __init__(self, p: float) -> None:
        self.p = p

    def reset(self, seed: int, presentation=None):
        self.rng = np.random.default_rng(seed)
        self.state = {"p_a": "X", "p_b": "X"}
        return NS(achievable=True)

    def observe(self, preds):
        return {p.name: self.state[p.name] for p in preds}

    def execute(self, action: str):
        law, entity = action.split("(")[0], None
        if law == "a":
            self.state["p_a"] = "1"
        elif self.state["p_a"] == "1" or self.rng.random() < self.p:
            self.state["p_b"], entity = "1", "obj"
        return {
            "converged": True,
            "controllers": [
                {"controller": action, "law": law, "input": ["r"], "bound": action, "entity": entity}
            ],
        }


def test_experience_replay_prefers_the_sure_chain_to_a_one_step_gamble():
    """Stage 2's trap in miniature (seed 460 learned to wait with grab at X0- for a handed ball): replaying
    only the last episode leaves the 2-step chain's value about α behind the gamble's direct payments in
    some seeds; replaying every episode so far finds the better action at the start in all 20 seeds.  With
    ``skip_stayed`` (opt-in: the gamble that stayed is not retried greedily within an episode) both
    replays find it; the contrast is the replay's alone, with it off (the default)."""
    def first_action(mode: str, seed: int, skip: bool) -> str:
        settings = EpisodicSettings(episodes=25, replay=mode, skip_stayed=skip)
        return train(GambleWorld(0.15), toy_stage(), settings, seed=seed).greedy["XX"]

    picks = {mode: [first_action(mode, s, False) for s in range(20)] for mode in ("experience", "backward")}
    assert picks["experience"] == [A] * 20
    assert B in picks["backward"]  # the former default is allowed to fail here, and does
    assert [first_action("experience", s, True) for s in range(20)] == [A] * 20


@pytest.mark.parametrize("seed", range(5))
def test_untried_first_exploits_a_state_only_after_trying_each_of_its_actions(seed):
    """With ``untried_first`` a greedy step never picks by value while an enabled action of its state is
    untried (ε steps stay uniform); without it the first greedy steps at XX repeat whatever paid first."""
    stage = toy_stage()
    res = train(ChainWorld(trap=True), stage, EpisodicSettings(episodes=25, untried_first=True), seed=seed)
    tried: dict[str, set[str]] = {}
    untried_steps = 0
    for ep in res.episodes:
        for st_ in ep.steps:
            enabled = set(stage.enabled(st_["state"]))
            done = tried.setdefault(st_["state"], set())
            if st_["chosen_by"] == "greedy":
                assert enabled <= done, (st_, done)
            if st_["chosen_by"] == "untried":
                assert st_["action"] not in done
                untried_steps += 1
            done.add(st_["action"])
    assert untried_steps >= 1
    assert res.greedy["XX"] == A and res.greedy["1X"] == B  # it still learns the chain
    with pytest.raises(UserError, match="untried_first"):
        EpisodicSettings(untried_first=1)


class InViewWorld(ChainWorld):
    """a (indirect) brings the stimulus into view half the time: the goal p_b then reads 0 (``10``), and b
    converges on it from there; otherwise a leaves ``1-``.  b elsewhere finds nothing (−).  Stage 1's rare
    state ``10`` in miniature: the goal descends there and one action earns the reward."""

    def reset(self, seed: int, presentation=None):
        self.rng = np.random.default_rng(seed)
        return super().reset(seed)

    def execute(self, action: str):
        law, entity = action.split("(")[0], None
        if law == "a":
            self.state["p_a"] = "1"
            self.state["p_b"] = "0" if self.rng.random() < 0.5 else "-"
        elif self.state["p_b"] == "0":
            self.state["p_b"], entity = "1", "obj"
        else:
            self.state["p_b"] = "-"
        return {"converged": True,
                "controllers": [{"controller": action, "law": law, "input": ["r"], "bound": action,
                                 "entity": entity}]}


def test_untried_goal_tries_each_action_once_only_where_the_goal_reads_0():
    """With ``untried_goal`` (the default) a greedy step in a state whose goal predicate reads 0 takes an
    action never tried there while one is left, and nowhere else does; switched off, no step is chosen so.
    (An ε step may try an action first: some seeds need no untried step, so they are counted over five.)"""
    stage = toy_stage()
    untried_steps = 0
    for seed in range(5):
        res = train(InViewWorld(), stage, EpisodicSettings(episodes=25), seed=seed)
        tried: dict[str, set[str]] = {}
        for ep in res.episodes:
            for st_ in ep.steps:
                code, done = st_["state"], tried.setdefault(st_["state"], set())
                if code[1] == "0":
                    if st_["chosen_by"] == "greedy":
                        assert set(stage.enabled(code)) <= done, (seed, st_, done)
                    untried_steps += st_["chosen_by"] == "untried"
                else:
                    assert st_["chosen_by"] != "untried", (seed, st_)
                done.add(st_["action"])
        assert res.greedy["10"] == B
        off = train(InViewWorld(), stage, EpisodicSettings(episodes=25, untried_goal=False), seed=seed)
        assert all(st_["chosen_by"] != "untried" for ep in off.episodes for st_ in ep.steps)
    assert untried_steps >= 1
