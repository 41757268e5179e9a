"""The PyBullet quadruped: model, laws, predicates, turning, supervised vs unsupervised execution."""

from __future__ import annotations

import random
from dataclasses import dataclass

import numpy as np
import pybullet as pb
import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from dedsctl.backends.base import Backend
from dedsctl.backends.gaits import load_gait, load_gaits, run_gait
from dedsctl.backends.pybullet import make_backend
from dedsctl.backends.robots import find_robot, load_robot
from dedsctl.cli import main
from dedsctl.errors import UserError
from dedsctl.spec import load_spec, loads_spec
from dedsctl.synthesis import synthesize

TRI = {1: (1, 2, 3), 2: (0, 2, 3), 3: (0, 1, 3), 4: (0, 1, 2)}


@dataclass(frozen=True)
class Ctl:
    law: str
    input: tuple
    output: tuple
    predicate: str | None
    name: str


@dataclass(frozen=True)
class Comp:
    controllers: tuple
    name: str


def contact(p: int, leg: int) -> Ctl:
    return Ctl("contact", tuple(f"leg{i}" for i in TRI[p]), (f"leg{leg}",), f"p{p}", f"contact_p{p}_leg{leg}")


COND = Ctl("conditioning", ("leg0", "leg1", "leg2", "leg3"), ("yaw",), "p5", "conditioning")


def comp(*cs: Ctl) -> Comp:
    return Comp(tuple(cs), " <| ".join(c.name for c in reversed(cs)))


@pytest.fixture(scope="module")
def sup(quadruped_path):
    return synthesize(load_spec(quadruped_path))


def robot_copy(tmp_path, name: str, **replace: str) -> str:
    """The quadruped's description in ``tmp_path/name``, its files referenced absolutely, with edits."""
    here = find_robot("quadruped").parent
    bot = tmp_path / name
    bot.mkdir()
    text = (here / "robot.yaml").read_text()
    for rel in ("quadruped.urdf", "__init__.py", "gaits.yaml", "../../specs/quadruped.yaml"):
        text = text.replace(f": {rel}", f": {(here / rel).resolve()}")
    for old, new in replace.items():
        assert old in text
        text = text.replace(old, new)
    (bot / "robot.yaml").write_text(text)
    return str(bot)


def test_protocol_and_fk_matches_pybullet():
    be = make_backend(seed=3)
    try:
        assert isinstance(be, Backend)
        assert be.predicates == ("p1", "p2", "p3", "p4", "p5")
        state = be.snapshot()
        for i, foot in enumerate(be.body.feet):
            assert np.allclose(state.link_in_base(foot), be.body.foot_ref(i, be.runtime.command), atol=2e-3)
        obs = be.observe()
        assert obs.body_height > 0.1 and obs.tilt < 0.05
    finally:
        be.close()


def independent_state(be) -> str:
    """Predicates p1..p4 recomputed from raw PyBullet queries with barycentric coordinates."""
    w, c = be.world, be.world.client
    masses, pts = [], []
    pos, _ = pb.getBasePositionAndOrientation(w.body, physicsClientId=c)
    masses.append(pb.getDynamicsInfo(w.body, -1, physicsClientId=c)[0])
    pts.append(pos)
    for j in range(pb.getNumJoints(w.body, physicsClientId=c)):
        masses.append(pb.getDynamicsInfo(w.body, j, physicsClientId=c)[0])
        pts.append(pb.getLinkState(w.body, j, physicsClientId=c)[0])
    com = (np.array(masses)[:, None] * np.array(pts)).sum(0) / sum(masses)
    names = [
        pb.getJointInfo(w.body, j, physicsClientId=c)[12].decode()
        for j in range(pb.getNumJoints(w.body, physicsClientId=c))
    ]
    foot_ids = [names.index(f"leg{i}_foot") for i in range(4)]
    feet = [np.array(pb.getLinkState(w.body, f, physicsClientId=c)[4]) for f in foot_ids]
    touching = [
        f[2] - 0.012 <= 0.0015
        or sum(cp[9] for cp in pb.getContactPoints(w.body, w.plane, linkIndexA=fid, physicsClientId=c)) >= 0.3
        for f, fid in zip(feet, foot_ids, strict=True)
    ]
    out = ""
    for p in (1, 2, 3, 4):
        a, b, c = (feet[i][:2] for i in TRI[p])
        m = np.array([[b[0] - a[0], c[0] - a[0]], [b[1] - a[1], c[1] - a[1]]])
        u, v = np.linalg.solve(m, com[:2] - a)
        inside = u > 0 and v > 0 and u + v < 1
        # distance to the nearest edge
        d = min(
            abs((y - x)[0] * (com[1] - x[1]) - (y - x)[1] * (com[0] - x[0])) / np.linalg.norm(y - x)
            for x, y in ((a, b), (b, c), (c, a))
        )
        out += "1" if all(touching[i] for i in TRI[p]) and inside and d >= 0.012 else "0"
    return out


def test_predicates_agree_with_independent_geometry():
    rng = random.Random(5)
    be = make_backend(seed=1)
    try:
        seen = []
        for _ in range(8):
            state = be.observe().state
            assert state[:4] == independent_state(be)
            seen.append(state[:4])
            acts = [comp(contact(p, leg)) for p in TRI for leg in TRI[p]]
            be.execute(rng.choice(acts))
        # the comparison covered both values of every tripod predicate, not one easy state
        assert len(set(seen)) >= 3 and sum({s[k] for s in seen} == {"0", "1"} for k in range(4)) >= 2, seen
    finally:
        be.close()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_leg_swings_and_body_stays_up_on_stable_complement(seed):
    """At 11001 tripod {1,2,3} (p1) is stable, so leg 0 may swing; the body must stay up."""
    be = make_backend(seed=seed)
    try:
        before = be.observe()
        assert before.state[0] == "1"
        heights = []
        foot = be.body.feet[0]
        with be.observing(lambda s: heights.append((s.com[2], s.links[foot][2]))):
            r = be.execute(comp(contact(2, 0)))
        h = np.array(heights)
        assert h[:, 1].max() > be.body.s.foot_radius + 0.025  # the foot really lifted
        assert h[:, 0].min() > before.body_height - 0.015  # the body stayed up
        assert r.converged and not r.fell
        assert r.next_state[1] == "1"  # leg 0 placed: tripod {0,2,3} (p2) holds
        assert r.diagnostics["margins"]["p2"] > 0.03
    finally:
        be.close()


@pytest.mark.parametrize("seed", [0, 4])
def test_conditioning_converges_and_asserts_p5(seed):
    be = make_backend(seed=seed)
    try:
        be.execute(comp(contact(2, 0)))  # unbalance the hip yaws
        r = be.execute(comp(COND))
        assert r.converged
        assert r.next_state[4] == "1"
        again = be.execute(comp(COND))  # already at the optimum: nothing left to turn
        assert abs(again.yaw_change) < 0.03
    finally:
        be.close()


def _drifted(state0, body, tripod, dist: float):
    """``state0`` with the COM moved ``dist`` m towards the nearest edge of ``tripod`` (< 0: away)."""
    from dataclasses import replace

    from dedsctl.control.geometry import edge_distances

    feet = [state0.links[body.feet[i]][:2] for i in tripod]
    k = int(np.argmin(edge_distances(state0.com, feet)))
    a, b = feet[k], feet[(k + 1) % 3]
    inward = np.array([-(b - a)[1], (b - a)[0]]) / np.linalg.norm(b - a)
    if np.dot(inward, np.mean(feet, axis=0) - a) < 0:
        inward = -inward
    com = state0.com.copy()
    com[:2] -= inward * dist
    return replace(state0, com=com)


@settings(max_examples=6, deadline=None)
@given(speed=st.floats(0.03, 0.2), away=st.booleans())
def test_support_guard_stops_the_turn_before_the_margin_goes(guard_backend, speed, away):
    """Conditioning subject to the stance: with the COM drifting towards an edge of the protected
    tripod at ``speed``, the yaw reference stops before the margin reaches ``stability_margin +
    guard_band``; drifting away never stops it.  (World states are the measured stance with the
    COM moved; the law only reads them.)"""
    be, state0 = guard_backend
    body, s = be.body, be.body.s
    cmd = be.body.new_command(be.body.initial_configuration(np.random.default_rng(0)))
    law = body.bind(COND, be.runtime.settings)
    law.activate(state0, cmd)
    assert law.protected, "the initial stance 11001 has two stable tripods"
    weakest = min(law.protected, key=lambda t: body.support_margin(t, state0))
    law.protected = [weakest]  # one tripod, so "away" is away from every protected edge
    cmd.yaw_ref += 0.3  # off the anchors' optimum: phi2 pulls the reference back
    limit = s.stability_margin + s.conditioning.guard_band
    d0 = body.support_margin(weakest, state0) - (limit + 0.006)  # start 6 mm above the limit
    dt = body.tick
    moved_below = total = 0.0
    for n in range(100):
        # away: 10 mm inwards at most, so the COM does not run on to the opposite edges
        shift = -min(speed * n * dt, 0.01) if away else speed * n * dt
        state = _drifted(state0, body, weakest, d0 + shift)
        y = cmd.yaw_ref
        law.term(state, cmd, dt)
        total += abs(cmd.yaw_ref - y)
        if body.support_margin(weakest, state) < limit:
            moved_below += abs(cmd.yaw_ref - y)
    if away:
        assert law.blocked == 0.0 and total > 0.2
    else:
        assert law.blocked != 0.0 and moved_below == 0.0
        assert total > 0.0  # it did turn while the margin was still wide


@pytest.fixture(scope="module")
def guard_backend():
    be = make_backend(seed=0)
    try:
        yield be, be.snapshot()
    finally:
        be.close()


def test_hand_written_sequence_turns_counter_clockwise(sup):
    """Place leg 0 (contact on tripod {0,2,3}), then condition: the body turns CCW."""
    be = make_backend(seed=0)
    try:
        y0 = be.observe().yaw
        states = [be.observe().state]
        for a in (comp(contact(2, 0)), comp(COND)):
            r = be.execute(a)
            states.append(r.next_state)
            assert not r.fell
        turned = be.observe().yaw - y0
        assert turned > 0.08, turned
        assert all(sup.is_admissible(s) for s in states)
    finally:
        be.close()


def test_random_supervised_actions_are_safe(sup):
    """100 random supervisor-enabled actions: every observed state admissible, no fall."""
    rng = random.Random(0)
    be = make_backend(seed=0)
    try:
        violations = 0
        max_tilt = 0.0
        state = be.observe().state
        for _ in range(100):
            enabled = sup.enabled(state)
            assert enabled, state
            r = be.execute(rng.choice(enabled))
            violations += (not sup.is_admissible(r.next_state)) or r.fell
            max_tilt = max(max_tilt, r.diagnostics["max_tilt"])
            state = r.next_state
        assert violations == 0
        assert max_tilt < 0.5 * be.body.s.fall_tilt  # supervised swings stay far from the fall threshold
    finally:
        be.close()


def test_random_unsupervised_actions_fall(sup):
    """Random actions among all 1885 composites (as ``--no-supervisor``) really make the robot fall.

    A fall is measured from the body pose and the contacts -- tilt beyond ``fall_tilt`` or a
    non-foot link on the ground -- not inferred from the predicates.
    """
    rng = random.Random(1)
    be = make_backend(seed=1)
    try:
        everything = list(sup.composites())
        falls = 0
        for _ in range(30):
            r = be.execute(rng.choice(everything))
            if r.fell:
                falls += 1
                assert r.diagnostics["max_tilt"] > be.body.s.fall_tilt or be.snapshot().other_contact
                break
        assert falls > 0
    finally:
        be.close()


def test_supervised_contact_only_actions_do_not_yaw(sup):
    """Planted feet do not slip: contact composites without conditioning leave the yaw alone."""
    rng = random.Random(3)
    be = make_backend(seed=3)
    try:
        state = be.observe().state
        yaws = []
        for _ in range(30):
            contacts = [a for a in sup.enabled(state) if all(c.law == "contact" for c in a.controllers)]
            r = be.execute(rng.choice(contacts))
            yaws.append(abs(r.yaw_change))
            state = r.next_state
        assert max(yaws) < 0.03, max(yaws)
    finally:
        be.close()


def test_default_gait_turns_at_the_papers_rate_with_no_violation(sup):
    """gait:turn-ccw with the default controllers: >= 0.33 rad per transition over 24, all safe.

    The default contact controller re-evaluates its foothold while the body turns under it
    (``retarget_footholds``) and conditioning is subject to the support guard.
    """
    g = load_gait("turn-ccw")
    be = make_backend(seed=2)
    try:
        assert be.body.s.retarget_footholds
        run = run_gait(be, sup, g, cycles=6)
        assert run.stopped is None, run.stopped
        assert run.cycle_actions == 24
        assert run.rad_per_step >= 0.33, [round(r.yaw_change, 3) for r in run.results]
        assert run.violations(sup) == 0
        assert run.off_cycle(g) == 0  # the observed states follow the written cycle
        assert all(r.diagnostics["max_tilt"] < 0.15 for r in run.results)
    finally:
        be.close()


@pytest.mark.parametrize(
    ("gait", "sign", "retarget", "per_cycle"),
    [("turn-cw", -1.0, True, 1.2), ("turn-ccw", 1.0, False, 0.9)],
)
def test_hand_written_gait_turns_cycle_after_cycle(sup, gait, sign, retarget, per_cycle):
    """The gait of robots/quadruped/gaits.yaml, two cycles: each turns by > per_cycle rad, all safe.

    ``retarget`` False: the foothold chosen once at lift-off (the former default) still turns.
    """
    g = load_gait(gait)
    be = make_backend(seed=0, settings={"retarget_footholds": retarget})
    try:
        run = run_gait(be, sup, g, cycles=2)
        assert run.stopped is None, run.stopped
        assert len(run.cycle_yaws) == 2
        assert all(sign * y > per_cycle for y in run.cycle_yaws), run.cycle_yaws
        assert run.violations(sup) == 0
        assert run.off_cycle(g) == 0
        assert all(r.diagnostics["max_tilt"] < 0.15 for r in run.results)
    finally:
        be.close()


def test_gait_file_errors(tmp_path):
    bot = robot_copy(
        tmp_path, "bot", **{f"gaits: {(find_robot('quadruped').parent / 'gaits.yaml').resolve()}\n": ""}
    )
    assert load_gaits(bot) == {}
    bot2 = robot_copy(tmp_path, "bot2")
    text = (tmp_path / "bot2" / "robot.yaml").read_text()
    (tmp_path / "bot2" / "robot.yaml").write_text(
        text.replace(str(find_robot("quadruped").parent / "gaits.yaml"), "gaits.yaml")
    )
    (tmp_path / "bot2" / "gaits.yaml").write_text(
        "g:\n  cycle:\n    - {state: '11000', action: a, next: '01100'}\n"
        "    - {state: '00110', action: b, next: '11000'}\n"
    )
    with pytest.raises(UserError, match="leads to 01100"):
        load_gaits(bot2)
    with pytest.raises(UserError, match="unknown gait"):
        load_gait("moonwalk")


def test_robot_lookup_and_user_errors(tmp_path, monkeypatch, quadruped_path):
    assert find_robot("quadruped").name == "robot.yaml"
    with pytest.raises(UserError, match="unknown robot"):
        load_robot("no_such_robot")
    bad = robot_copy(tmp_path, "badbot", leg2_knee="leg2_elbow")
    with pytest.raises(UserError, match="leg2_elbow") as err:
        load_robot(bad)
    assert "robot.yaml:13:49:" in str(err.value)  # file:line:col of the offending joint name
    typo = robot_copy(tmp_path, "typobot", **{"  swing_speed:": "  swing_sped:"})
    with pytest.raises(UserError, match="unknown key 'swing_sped' in settings"):
        load_robot(typo)
    kind = robot_copy(tmp_path, "kindbot", **{"kind: yaw_conditioning": "kind: yaw_conditioningg"})
    with pytest.raises(UserError, match="unknown kind 'yaw_conditioningg'"):
        load_robot(kind)
    text = (
        quadruped_path.read_text()
        .replace("conditioning:   # phi2", "grasp:   # phi2")
        .replace("law: conditioning", "law: grasp")
    )
    with pytest.raises(UserError, match="no implementation"):
        make_backend(spec=loads_spec(text))
    runner = CliRunner()
    res = runner.invoke(main, ["simulate", "--robot", "no_such_robot", "--steps", "1"])
    assert res.exit_code == 2 and "unknown robot" in res.output and "Traceback" not in res.output
    monkeypatch.setenv("DEDSCTL_ROBOT_PATH", str(tmp_path))
    res = runner.invoke(main, ["simulate", "--robot", "badbot", "--steps", "1"])
    assert res.exit_code == 2 and "leg2_elbow" in res.output


def test_cli_simulate_json(tmp_path):
    import json

    gif = tmp_path / "run.gif"
    res = CliRunner().invoke(main, ["simulate", "--steps", "3", "--seed", "2", "--json", "--gif", str(gif)])
    assert res.exit_code == 0, res.output
    rows = [json.loads(line) for line in res.output.splitlines() if line.startswith("{")]
    assert len(rows) == 4 and rows[-1]["summary"]
    for row in rows[:-1]:
        for key in (
            "state",
            "action",
            "next_state",
            "yaw_change",
            "body_height",
            "safety_violation",
            "sim_steps",
        ):
            assert key in row
        assert len(row["next_state"]) == 5
    assert gif.stat().st_size > 1000


def test_cli_simulate_gait_policy():
    import json

    res = CliRunner().invoke(main, ["simulate", "--policy", "gait:turn-ccw", "--steps", "2", "--json"])
    assert res.exit_code == 0, res.output
    rows = [json.loads(line) for line in res.output.splitlines() if line.startswith("{")]
    assert [r["chosen_by"] for r in rows[:-1]] == ["policy", "policy"]
    assert rows[1]["yaw_change"] > 0.1 and rows[-1]["safety_violations"] == 0
    res = CliRunner().invoke(main, ["simulate", "--policy", "gait:moonwalk", "--steps", "1"])
    assert res.exit_code == 2 and "unknown gait" in res.output


def test_per_tick_kinematics_and_phi2_agree_with_the_per_leg_numpy_code():
    """The quadruped's per-tick forms (feet and Jacobians once per tick, phi2 on floats) give the
    numbers of the per-leg numpy model: equal for the kinematics, round-off for phi2."""
    from dedsctl.control import ConditioningPotential

    robot = load_robot("quadruped")
    body = robot.body_class()(robot)
    rng = np.random.default_rng(5)
    beta, unreachable = body.s.conditioning.beta, body.s.conditioning.unreachable
    for _ in range(40):
        q_ref = rng.uniform(body.lower, body.upper)
        feet, jac = body.at_references(q_ref)
        for i, leg in enumerate(body.legs):
            assert np.array_equal(feet[i], leg.fk(q_ref[body.slices[i]]))
            assert np.array_equal(jac[i], leg.jacobian(q_ref[body.slices[i]]))
        legs = sorted(rng.choice(4, size=int(rng.integers(1, 5)), replace=False).tolist())
        rel = [(feet[i] + rng.normal(0.0, 0.02, 3)).tolist() for i in legs]
        psis = rng.uniform(-0.5, 0.5, 3).tolist()
        want = []
        for psi in psis:
            total = 0.0
            for i, p in zip(legs, rel, strict=True):
                q, ok = body.legs[i].ik(_rotz(psi) @ np.asarray(p))
                leg = body.legs[i]
                phi2 = ConditioningPotential(leg.jacobian, leg.lower, leg.upper, beta)
                total += phi2.leg_value(q) if ok else unreachable
            want.append(total)
        np.testing.assert_allclose(body.phi2_sums(legs, rel, psis), want, rtol=1e-9, atol=1e-9)


def _rotz(psi: float) -> np.ndarray:
    """rot(psi).T: a world offset seen from a body turned by psi."""
    c, s = np.cos(psi), np.sin(psi)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
