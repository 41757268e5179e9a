"""Value iteration and policy analysis against closed forms on toy chains."""

from __future__ import annotations

import pytest

from dedsctl.learning import TransitionModel, value_iteration
from dedsctl.learning.analysis import central_cycle, policy_chain


def _observe(m: TransitionModel, x: str, a: str, y: str, r: float, n: int = 1) -> None:
    for _ in range(n):
        m.record(x, a, y, r)


def test_deterministic_chain_closed_form():
    """s0 → s1 → … → s4 (goal, terminal), reward 1 on entering the goal: V(s_k) = γ^(3−k)."""
    m = TransitionModel(("p",))
    n, gamma = 5, 0.8
    for k in range(n - 1):
        _observe(m, f"s{k}", "go", f"s{k + 1}", 1.0 if k == n - 2 else 0.0)
    vi = value_iteration(m, gamma, is_terminal=lambda s: s == f"s{n - 1}")
    assert vi.converged
    for k in range(n - 1):
        assert vi.v[f"s{k}"] == pytest.approx(gamma ** (n - 2 - k))
    assert vi.v[f"s{n - 1}"] == 0.0


def test_stochastic_stay_or_move_closed_form():
    """a: stay (p = 3/4, r = 0) or reach the goal (1/4, r = 1): V = (1−q) / (1 − γ q)."""
    m = TransitionModel(("p",))
    _observe(m, "s", "a", "s", 0.0, 3)
    _observe(m, "s", "a", "g", 1.0, 1)
    gamma, q = 0.9, 0.75
    vi = value_iteration(m, gamma, is_terminal=lambda s: s == "g")
    assert vi.v["s"] == pytest.approx((1 - q) / (1 - gamma * q))
    assert vi.q3[("s", "a", "g")] == pytest.approx(1.0)
    assert vi.q3[("s", "a", "s")] == pytest.approx(gamma * vi.v["s"])


def test_cycle_beats_self_loop_and_policy_rates():
    """Two-state cycle with reward 1 per step vs a self loop with 0.5: V = 1/(1−γ)."""
    m = TransitionModel(("p",))
    _observe(m, "A", "go", "B", 1.0)
    _observe(m, "B", "go", "A", 1.0)
    _observe(m, "A", "stay", "A", 0.5)
    gamma = 0.9
    vi = value_iteration(m, gamma)
    assert vi.policy == {"A": "go", "B": "go"}
    assert vi.v["A"] == pytest.approx(1 / (1 - gamma))
    assert policy_chain(m, vi.policy, "A").rate == pytest.approx(1.0)
    assert policy_chain(m, {"A": "stay", "B": "go"}, "A").rate == pytest.approx(0.5)
    cyc = central_cycle(m, vi.policy, "A")
    assert cyc is not None and sorted(cyc.states) == ["A", "B"] and cyc.min_probability == 1.0


def test_allowed_restricts_actions_and_unknown_mass():
    m = TransitionModel(("p",))
    _observe(m, "A", "bad", "A", 5.0)
    _observe(m, "A", "go", "B", 1.0)
    vi = value_iteration(m, 0.5, allowed=lambda s: ["go"])
    assert vi.policy == {"A": "go"}
    ch = policy_chain(m, vi.policy, "A")  # B has no tried action: absorbing, reported
    assert ch.unknown_mass > 0.99 and ch.rate == pytest.approx(0.0, abs=1e-3)


def test_ring_rate_is_p_times_yaw():
    """The toy ring: L moves with p = 0.9 and +0.4 rad, else stays: rate 0.36 rad/step."""
    m = TransitionModel(("a", "b"))
    ring = ["01", "10", "11"]
    for i, s in enumerate(ring):
        _observe(m, s, "L", ring[(i + 1) % 3], 0.4, 9)
        _observe(m, s, "L", s, 0.0, 1)
        _observe(m, s, "R", ring[(i - 1) % 3], -0.4, 1)
    vi = value_iteration(m, 0.99)
    assert set(vi.policy.values()) == {"L"}
    assert policy_chain(m, vi.policy, "01").rate == pytest.approx(0.36, abs=1e-3)
    cyc = central_cycle(m, vi.policy, "01")
    assert cyc is not None and len(cyc.states) == 3 and cyc.min_probability == pytest.approx(0.9)
