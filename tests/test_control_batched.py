"""The per-tick fast paths give the numbers of the plain per-leg / per-term code.

The batched leg kinematics (:class:`LegSet`), the leg kinematics and conditioning
potential on Python floats, the composition through one SVD per term, the convergence
monitor's slope on floats and the safety check that reads only the predicates it needs
are speed-ups of code that the physics tests already trust.  ``LegSet`` is held to
*equality* with the single-leg model; the float and SVD forms are the same formulas in
another order (or closed forms of the same matrices), so they are held to agreement at
round-off (relative 1e-12 or tighter than any tolerance the controllers have): a
seeded run may move by floating-point noise, never by more (docs/robot.md measures it).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from dedsctl.control import ConditioningPotential, LegModel, TaskTerm
from dedsctl.control.composition import prioritized_increment
from dedsctl.control.kinematics import LegSet
from dedsctl.control.pinv import damped_pinv
from dedsctl.control.potentials import SINGULAR, conditioning_value, manipulability
from dedsctl.control.predicates import ConvergenceMonitor, PredicateValue
from dedsctl.control.runtime import Runtime

LEGS = [
    LegModel((0.07, 0.0, 0.0), 0.0, 0.025, 0.10, 0.15, (-1.35, -0.8, 0.2), (1.35, 1.4, 2.8)),
    LegModel((0.0, 0.07, 0.01), math.pi / 2, 0.02, 0.11, 0.14, (-1.2, -0.7, 0.1), (1.3, 1.5, 2.7)),
    LegModel((-0.07, 0.0, 0.0), math.pi, 0.03, 0.09, 0.16, (-1.4, -0.9, 0.3), (1.1, 1.3, 2.9)),
    LegModel((0.0, -0.07, -0.01), -math.pi / 2, 0.025, 0.10, 0.15, (-1.0, -0.8, 0.2), (1.35, 1.4, 2.8)),
]
SET = LegSet(LEGS)
angle = st.floats(-3.5, 3.5, allow_nan=False)
rows = st.lists(st.tuples(st.integers(0, 3), angle, angle, angle), min_size=1, max_size=12)


@settings(max_examples=60, deadline=None)
@given(rows)
def test_legset_fk_jacobian_equal_the_single_leg_model(rs):
    legs = tuple(r[0] for r in rs)
    q = np.array([r[1:] for r in rs])
    assert np.array_equal(SET.fk(legs, q), np.array([LEGS[i].fk(x) for i, x in zip(legs, q, strict=True)]))
    jac = np.array([LEGS[i].jacobian(x) for i, x in zip(legs, q, strict=True)])
    assert np.array_equal(SET.jacobian(legs, q), jac)


def test_float_ik_equals_the_numpy_ik_reachable_or_not():
    """2,000 seeded points around each leg, most reachable, some beyond the reach or the limits."""
    rng = np.random.default_rng(7)
    reachable = 0
    for leg in LEGS:
        for p in np.asarray(leg.hip) + rng.uniform(-0.2, 0.2, size=(500, 3)):
            q, ok = leg.ik(p)
            *qf, okf = leg.ik_floats(*p.tolist())
            assert okf == ok
            np.testing.assert_allclose(qf, q, rtol=0.0, atol=1e-12)
            reachable += ok
    assert 200 < reachable < 1800  # both branches are exercised


@settings(max_examples=100, deadline=None)
@given(rows)
def test_closed_form_manipulability_equals_sqrt_det_jjt(rs):
    for i, *q in rs:
        with np.errstate(divide="ignore", invalid="ignore"):  # LAPACK's det of an exactly singular J
            want = manipulability(LEGS[i].jacobian(q))  # sqrt of a determinant: round-off ~1e-10 near 0
        assert math.isclose(LEGS[i].manipulability(q[1], q[2]), want, rel_tol=1e-9, abs_tol=1e-9)


@settings(max_examples=100, deadline=None)
@given(rows, st.floats(0.0, 2.0))
def test_float_conditioning_value_equals_leg_value(rs, beta):
    for i, *q in rs:
        leg = LEGS[i]
        want = ConditioningPotential(leg.jacobian, leg.lower, leg.upper, beta).leg_value(q)
        got = conditioning_value(leg.manipulability(q[1], q[2]), q, leg.lower, leg.upper, beta)
        if want == SINGULAR or got == SINGULAR:  # a limit (range factor 0) or a singular posture
            assert got == SINGULAR
            assert want == SINGULAR or abs(math.sin(q[2])) < 1e-6  # numpy's det may read 1e-30, not 0
        else:
            assert math.isclose(got, want, rel_tol=1e-9, abs_tol=1e-9)


def test_float_conditioning_value_is_singular_at_a_straight_knee_and_at_a_limit():
    leg = LEGS[0]
    assert conditioning_value(leg.manipulability(0.3, 0.0), (0.1, 0.3, 0.0), leg.lower, leg.upper) == SINGULAR
    q = (leg.upper[0], 0.3, 1.0)
    assert conditioning_value(leg.manipulability(0.3, 1.0), q, leg.lower, leg.upper) == SINGULAR


def reference_increment(terms, lam=1e-3, null_tol=1e-9):
    """The composition written out plainly: zero start, identity projector, every product taken."""
    n = terms[0].jacobian.shape[1]
    dtau, proj = np.zeros(n), np.eye(n)
    for term in terms:
        jn = term.jacobian @ proj
        if np.max(np.abs(jn), initial=0.0) < null_tol:
            continue
        dtau = dtau + proj @ (damped_pinv(jn, lam) @ (term.dsigma - term.jacobian @ dtau))
        proj = proj - np.linalg.pinv(jn, rcond=1e-8) @ jn
        proj = 0.5 * (proj + proj.T)
    return dtau


@settings(max_examples=60, deadline=None)
@given(
    st.integers(0, 10_000),
    st.lists(st.integers(1, 6), min_size=1, max_size=3),
    st.integers(3, 12),
    st.sampled_from([1e-3, 0.0]),
)
def test_composition_equals_the_plain_form(seed, ms, n, lam):
    rng = np.random.default_rng(seed)
    terms = [TaskTerm(rng.normal(size=(m, n)), rng.normal(size=m)) for m in ms]
    if len(terms) > 1:  # a term without freedom left in the middle is skipped by both
        terms.insert(1, TaskTerm(np.zeros((2, n)), rng.normal(size=2)))
    tol = 1e-9
    if len(terms) > 2:  # a rank-deficient superior: the SVD cut-off must drop what pinv drops
        jac = terms[0].jacobian
        terms[0] = TaskTerm(np.vstack([jac, jac[:1]]), np.append(terms[0].dsigma, terms[0].dsigma[0]))
        # its damped system J J^T + lam^2 I has an eigenvalue lam^2: round-off grows by 1/lam^2
        tol = 1e-6
    want = reference_increment(terms, lam)
    np.testing.assert_allclose(prioritized_increment(terms, lam), want, rtol=tol, atol=tol)


def test_composition_of_the_quadruped_pattern_keeps_the_superior_exact():
    """A 3-row swing primary on one leg's columns, a 12-row block-diagonal posture inferior."""
    rng = np.random.default_rng(3)
    blocks = [LEGS[i].jacobian(rng.uniform([-0.5, 0.0, 0.8], [0.5, 0.6, 1.6])) for i in range(4)]
    posture = np.zeros((12, 12))
    for i, b in enumerate(blocks):
        posture[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = b
    swing = np.zeros((3, 12))
    swing[:, 3:6] = blocks[1]
    terms = [TaskTerm(swing, rng.normal(size=3) * 1e-3), TaskTerm(posture, rng.normal(size=12) * 1e-3)]
    got = prioritized_increment(terms)
    np.testing.assert_allclose(got, reference_increment(terms), rtol=1e-10, atol=1e-15)
    np.testing.assert_allclose(swing @ got, swing @ prioritized_increment(terms[:1]), rtol=0, atol=1e-15)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-5.0, 5.0, allow_nan=False), min_size=4, max_size=30))
def test_monitor_slope_on_floats_equals_the_least_squares_fit(phis):
    mon = ConvergenceMonitor(-1e-4, window=10.0)
    ts = [0.0125 * k for k in range(len(phis))]
    for t, p in zip(ts, phis, strict=True):
        mon.add(t, p)
    got = mon.phidot()
    if ts[-1] < 0.8 * mon.window:
        assert got is None
        return
    want = np.polyfit(ts, phis, 1)[0]
    assert math.isclose(got, want, rel_tol=1e-9, abs_tol=1e-9)


def test_safety_check_evaluates_only_the_predicates_it_reads():
    asked: list[tuple[str, tuple[str, ...]]] = []

    class Body:
        def observe(self, predicates, state):
            asked.extend(predicates)
            one, zero = PredicateValue.CONVERGED, PredicateValue.DESCENDING
            return [one if law == "a" else zero for law, _ in predicates]

    preds = (("a", ("x",)), ("b", ("y",)), ("a", ("z",)))
    world = SimpleNamespace(time_step=0.01, control_every=1)
    rt = Runtime(world, Body(), preds, safety_inputs=(0, 1))  # type: ignore[arg-type]
    assert rt.observe_safety(None) == "10X"  # type: ignore[arg-type]
    assert asked == [preds[0], preds[1]]
    asked.clear()
    rt.safety_inputs = None
    assert rt.observe_safety(None) == "101"  # type: ignore[arg-type]
    assert asked == list(preds)


def numpy_edge_distances(point, triangle):
    """The support-margin geometry on numpy 2-vectors (the former implementation), for comparison."""
    p = np.asarray(point, dtype=float)[..., :2]
    a, b, c = np.asarray(triangle, dtype=float)[..., :2]
    area2 = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    if abs(area2) < 1e-12:
        return np.full(3, -np.inf)
    orient = 1.0 if area2 > 0 else -1.0
    out = np.empty(3)
    for k, (u, v) in enumerate(((a, b), (b, c), (c, a))):
        e = v - u
        cross = e[0] * (p[1] - u[1]) - e[1] * (p[0] - u[0])
        out[k] = orient * cross / np.hypot(e[0], e[1])
    return out


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=9, max_size=12))
def test_float_support_margins_equal_the_numpy_geometry(xs):
    """The margins on Python floats are the numbers of the numpy version up to round-off (3-D points too)."""
    from dedsctl.control.geometry import edge_distances, triangle_margin

    dim = 3 if len(xs) == 12 else 2
    p, tri = np.array(xs[:dim]), np.array(xs[dim : dim + 3 * dim]).reshape(3, dim)
    want = numpy_edge_distances(p, tri)
    np.testing.assert_allclose(edge_distances(p, tri), want, rtol=1e-12, atol=1e-15)
    assert math.isclose(triangle_margin(p, list(tri)), float(np.min(want)), rel_tol=1e-12, abs_tol=1e-15)


def test_deactivate_judges_by_the_state_the_last_terms_answered():
    """A law that leaves something behind (Dexter's arm reference, its hand) decides at deactivate from the
    snapshot its last terms were computed from -- not from the one the final tick produced after them."""
    seen: dict[str, list[int]] = {"term": [], "deactivate": []}

    class Law:
        engaged = True

        def jacobian(self, state, cmd):
            return np.eye(1)

        def activate(self, state, cmd):
            pass

        def term(self, state, cmd, dt):
            seen["term"].append(state.k)
            return TaskTerm(np.eye(1), np.zeros(1))

        def converged(self, t, state, cmd):
            return PredicateValue.CONVERGED if state.k >= 4 else PredicateValue.DESCENDING

        def deactivate(self, state, cmd):
            seen["deactivate"].append(state.k)

    class World:
        time_step, control_every, n = 0.01, 1, 0

        def snapshot(self):  # each snapshot carries the tick count k: states are told apart by it
            return SimpleNamespace(k=self.n, com=(0.0, 0.0, 0.1), tilt=0.0)

        def apply_joint_references(self, q):
            pass

        def step(self, k):
            self.n += k

        def at_rest(self):
            return False

    class Body:
        lower, upper = np.array([-1.0]), np.array([1.0])

        def bind(self, c, settings):
            return Law()

        def regulate(self, state, cmd, laws):
            pass

        def fell(self, state):
            return False

        def observe(self, predicates, state):
            return [PredicateValue.CONVERGED for _ in predicates]

    rt = Runtime(World(), Body(), (("a", ("x",)),))  # type: ignore[arg-type]
    rt.command = SimpleNamespace(q_ref=np.zeros(1))  # type: ignore[assignment]
    out = rt.execute(SimpleNamespace(controllers=["a"]))
    assert out.converged and seen["term"] == [0, 1, 2, 3]
    assert seen["deactivate"] == [3]  # the snapshot the last terms answered, not the final tick's 4
