"""Planar support geometry: the COM projection against a support triangle.

A tripod stance is statically stable when the ground projection of the centre of
mass lies inside the triangle of the three contacts.  The *margin* -- the signed
distance from the point to the nearest edge, positive inside -- is the quantity the
contact predicates threshold, because a point just inside an edge tips over at the
slightest disturbance.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def edge_distances(point: ArrayLike, triangle: Sequence[ArrayLike]) -> Array:
    """Signed distances of ``point`` to the three edges (positive = inside), any vertex order.

    A degenerate triangle (collinear vertices) gives ``-inf`` distances: nothing is inside.
    """
    return np.array(_edge_distances(point, triangle))


def _edge_distances(point: ArrayLike, triangle: Sequence[ArrayLike]) -> tuple[float, float, float]:
    """:func:`edge_distances` on Python floats: the safety check and the support guard ask for
    several margins every control tick, and numpy's per-call overhead on 2-vectors was their cost."""
    px, py = float(point[0]), float(point[1])  # type: ignore[index]
    (ax, ay), (bx, by), (cx, cy) = ((float(v[0]), float(v[1])) for v in triangle)  # type: ignore[index]
    area2 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    if abs(area2) < 1e-12:
        return (-np.inf, -np.inf, -np.inf)
    orient = 1.0 if area2 > 0 else -1.0
    out = []
    for ux, uy, vx, vy in ((ax, ay, bx, by), (bx, by, cx, cy), (cx, cy, ax, ay)):
        ex, ey = vx - ux, vy - uy
        cross = ex * (py - uy) - ey * (px - ux)
        out.append(orient * cross / math.hypot(ex, ey))
    return (out[0], out[1], out[2])


def triangle_margin(point: ArrayLike, triangle: Sequence[ArrayLike]) -> float:
    """Signed distance from ``point`` to the triangle boundary: > 0 inside, < 0 outside."""
    return min(_edge_distances(point, triangle))
