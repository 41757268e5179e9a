"""The per-tick fast paths give the numbers of the plain per-leg / per-term code, exactly.

The batched leg kinematics (:class:`LegSet`), the batched conditioning potential, the
composition's skipped identity products and the safety check that reads only the
predicates it needs are speed-ups of code that the physics tests already trust; these
tests hold them to *equality* with straightforward versions written here or in the
per-leg classes, because a seeded run must not change when only the speed changes.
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
from dedsctl.control.potentials import conditioning_values
from dedsctl.control.predicates import PredicateValue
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


point = st.floats(-0.35, 0.35, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 3), point, point, point), min_size=1, max_size=12))
def test_legset_ik_equals_the_single_leg_model_reachable_or_not(rs):
    legs = tuple(r[0] for r in rs)
    p = np.array([r[1:] for r in rs])
    q, ok = SET.ik(legs, p)
    single = [LEGS[i].ik(x) for i, x in zip(legs, p, strict=True)]
    assert np.array_equal(q, np.array([s[0] for s in single]))
    assert ok.tolist() == [s[1] for s in single]


@settings(max_examples=60, deadline=None)
@given(rows, st.floats(0.0, 2.0))
def test_conditioning_values_equal_leg_value_including_singular_and_limit_postures(rs, beta):
    legs = tuple(r[0] for r in rs)
    q = np.array([r[1:] for r in rs])
    q[0, 2] = 0.0  # a straight knee: manipulability 0 -> SINGULAR
    q[-1, 0] = LEGS[legs[-1]].upper[0]  # a joint at its limit: range factor 0 -> SINGULAR
    g = SET.rows(legs)
    got = conditioning_values(q, SET.jacobian(legs, q), g.lower, g.upper, beta)
    want = [
        ConditioningPotential(LEGS[i].jacobian, LEGS[i].lower, LEGS[i].upper, beta).leg_value(x)
        for i, x in zip(legs, q, strict=True)
    ]
    assert got.tolist() == want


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


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.lists(st.integers(1, 6), min_size=1, max_size=3), st.integers(3, 12))
def test_composition_skips_only_exact_products(seed, ms, n):
    rng = np.random.default_rng(seed)
    terms = [TaskTerm(rng.normal(size=(m, n)), rng.normal(size=m)) for m in ms]
    if len(terms) > 1:  # a term without freedom left in the middle is skipped by both
        terms.insert(1, TaskTerm(np.zeros((2, n)), rng.normal(size=2)))
    assert np.array_equal(prioritized_increment(terms), reference_increment(terms))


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


@settings(max_examples=60, deadline=None)
@given(rows)
def test_closed_form_manipulability_equals_the_determinant_form(rs):
    """|det J| = r * thigh * shank * |sin(knee)| for the yaw-pitch-knee leg (to round-off)."""
    legs = tuple(r[0] for r in rs)
    q = np.array([r[1:] for r in rs])
    jac = SET.jacobian(legs, q)
    det = np.linalg.det(jac @ np.swapaxes(jac, -1, -2))
    # compared squared: at a singularity the determinant's round-off (~1e-20) has a square root ~1e-10
    assert np.allclose(SET.manipulability(legs, q) ** 2, det, rtol=1e-9, atol=1e-18)
    q[0, 2] = 0.0  # a straight knee: singular
    g = SET.rows(legs)
    from dedsctl.control.potentials import SINGULAR, conditioning_from_manipulability

    got = conditioning_from_manipulability(SET.manipulability(legs, q), q, g.lower, g.upper, 1.0)
    want = conditioning_values(q, SET.jacobian(legs, q), g.lower, g.upper, 1.0)
    assert got[0] == SINGULAR
    ok = (got > SINGULAR) & (SET.manipulability(legs, q) > 1e-6)
    assert np.allclose(got[ok], want[ok], rtol=0.0, atol=1e-7)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=8, max_size=8))
def test_edge_distances_equal_the_vector_formula(xs):
    from dedsctl.control.geometry import edge_distances, triangle_margin

    p, tri = np.array(xs[:2]), np.array(xs[2:]).reshape(3, 2)
    a, b, c = tri
    area2 = np.cross(b - a, c - a)
    got = edge_distances(p, tri)
    if abs(area2) < 1e-12:
        assert np.all(got == -np.inf)
        return
    edges = ((a, b), (b, c), (c, a))
    want = [np.sign(area2) * np.cross(v - u, p - u) / np.linalg.norm(v - u) for u, v in edges]
    assert np.allclose(got, want, rtol=1e-12, atol=1e-15)
    assert triangle_margin(p, tri) == min(got)
