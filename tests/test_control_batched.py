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
    """The margins on Python floats are the numbers of the numpy version, exactly (3-D points too)."""
    from dedsctl.control.geometry import edge_distances, triangle_margin

    dim = 3 if len(xs) == 12 else 2
    p, tri = np.array(xs[:dim]), np.array(xs[dim : dim + 3 * dim]).reshape(3, dim)
    want = numpy_edge_distances(p, tri)
    assert edge_distances(p, tri).tolist() == want.tolist()
    assert triangle_margin(p, list(tri)) == float(np.min(want))
