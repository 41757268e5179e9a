"""Damped least-squares pseudoinverse.

Controllers map task-space increments to motor increments through ``J#``.  Near a
singularity (a straight knee, a leg at the edge of its workspace) the plain
Moore-Penrose inverse produces unbounded joint increments; the damped form
``J^T (J J^T + lambda^2 I)^-1`` (Nakamura & Hanafusa; Wampler) trades a small tracking
error for bounded motion.  ``lam = 0`` gives the exact pseudoinverse, which the
nullspace tests use.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def damped_pinv(jac: Array, lam: float = 1e-3) -> Array:
    """Return ``J^T (J J^T + lam^2 I)^-1`` (the exact pseudoinverse when ``lam == 0``)."""
    jac = np.atleast_2d(np.asarray(jac, dtype=float))
    if lam == 0.0:
        return np.linalg.pinv(jac, rcond=1e-10)
    eye = identity(jac.shape[0])
    return jac.T @ np.linalg.solve(jac @ jac.T + (lam * lam) * eye, eye)


@lru_cache(maxsize=32)
def identity(m: int) -> Array:
    """An identity matrix shared between calls (read-only: the controllers call this every tick)."""
    eye = np.eye(m)
    eye.flags.writeable = False
    return eye
