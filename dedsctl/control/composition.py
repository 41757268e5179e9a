"""n-fold prioritized ("subject-to") composition of controllers (Hart et al. eq. 2).

``c_inf ◁ c_sup`` executes the inferior controller only in the nullspace of the
superior one::

    dtau = J_sup# ds_sup + (I - J_sup# J_sup) J_inf# ds_inf

For n controllers we use the recursive form (Siciliano & Slotine 1991): term k is
solved for the residual of its task after the increments of terms 1..k-1, through
its Jacobian restricted to the common nullspace of the superiors,
``dtau_k = (J_k N_{k-1})# (ds_k - J_k dtau_{<k})``, ``N_k = N_{k-1} - (J_k N_{k-1})# (J_k N_{k-1})``.
For two terms with exact pseudoinverses it equals eq. 2 except that the inferior
task is also corrected for the superior's side effect, which only helps it; the
superior's increment is untouched either way, because every inferior increment
lies in the superior's nullspace (``J_sup N = 0``).  The tests check that the
inferior term changes the superior potential only to second order.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from dedsctl.control.controller import TaskTerm
from dedsctl.control.pinv import damped_pinv, identity

Array = NDArray[np.float64]


def nullspace_projector(jac: Array, lam: float = 0.0) -> Array:
    """``I - J# J``: maps any increment to one that leaves ``J @ x`` unchanged."""
    jac = np.atleast_2d(jac)
    n = jac.shape[1]
    return np.eye(n) - damped_pinv(jac, lam) @ jac


def prioritized_increment(terms: Sequence[TaskTerm], lam: float = 1e-3, null_tol: float = 1e-9) -> Array:
    """Combine ``terms`` (primary first) into one reference increment by nullspace projection.

    The projector is updated with the *exact* pseudoinverse so that inferior terms are
    confined to the superiors' nullspace even when ``lam > 0`` damps the task solution.
    Every term but the last is solved through one SVD ``J_n = U S V^T`` that gives both
    its damped step ``V S (S^2 + lam^2)^-1 U^T r`` and the projector update
    ``J_n# J_n = V_r V_r^T`` (``V_r``: the singular vectors above ``pinv``'s cut-off,
    1e-8 of the largest); the last term needs no projector and is one linear solve.  These
    are the closed forms of :func:`~dedsctl.control.pinv.damped_pinv` and ``np.linalg.pinv``
    (the same numbers up to round-off) with one LAPACK call per term instead of two for
    every superior: the runtime composes every control tick.
    """
    if not terms:
        raise ValueError("no task terms to compose")
    n = np.atleast_2d(terms[0].jacobian).shape[1]
    dtau: Array | None = None  # None: zero, and proj None: the identity -- products with them skipped
    proj: Array | None = None
    last = len(terms) - 1
    lam2 = lam * lam
    for k, term in enumerate(terms):
        jac = np.atleast_2d(term.jacobian)
        if jac.shape[1] != n:
            raise ValueError(f"task Jacobian has {jac.shape[1]} columns, expected {n}")
        jn = jac if proj is None else jac @ proj
        if jn.size == 0 or np.abs(jn).max() < null_tol:
            continue  # no freedom left for this term
        residual = np.asarray(term.dsigma, dtype=float)
        if dtau is not None:
            residual = residual - jac @ dtau
        svd = None
        if lam == 0.0:
            step = damped_pinv(jn, 0.0) @ residual
        elif k == last:
            gram = jn @ jn.T
            gram.flat[:: jn.shape[0] + 1] += lam2  # + lam^2 I
            step = jn.T @ np.linalg.solve(gram, residual)
        else:
            svd = np.linalg.svd(jn, full_matrices=False)
            u, sv, vt = svd
            step = vt.T @ (sv / (sv * sv + lam2) * (u.T @ residual))
        if proj is not None:
            step = proj @ step
        dtau = step if dtau is None else dtau + step
        if k == last:
            break  # no inferior term needs the nullspace that is left
        if svd is None:
            range_proj = np.linalg.pinv(jn, rcond=1e-8) @ jn
        else:
            _, sv, vt = svd
            v = vt[sv > 1e-8 * sv[0]]
            range_proj = v.T @ v
        proj = (identity(n) if proj is None else proj) - range_proj
        proj = 0.5 * (proj + proj.T)  # keep it a symmetric projector against round-off
    return np.zeros(n) if dtau is None else dtau


def subordinate_freedom(jacobians: Sequence[Array], null_tol: float = 1e-9) -> list[bool]:
    """For each task (primary first): does any freedom remain in the superiors' common nullspace?

    The same test :func:`prioritized_increment` uses to skip a term: a task without
    freedom contributes nothing, so a law can know at activation that it will not move
    (a swing subordinate to a full-rank posture task, or to a swing of the same leg).
    """
    if not jacobians:
        return []
    n = np.atleast_2d(jacobians[0]).shape[1]
    proj = np.eye(n)
    out = []
    for jac in jacobians:
        jn = np.atleast_2d(jac) @ proj
        free = bool(np.max(np.abs(jn), initial=0.0) >= null_tol)
        out.append(free)
        if free:
            proj = proj - np.linalg.pinv(jn, rcond=1e-8) @ jn
            proj = 0.5 * (proj + proj.T)
    return out
