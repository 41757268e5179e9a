"""Harmonic-function path potential phi0 (Connolly & Grupen) for collision-free leg swing.

A harmonic function -- a solution of Laplace's equation with obstacles held at 1 and
the goal at 0 -- has no local minima in free space, so following its negative
gradient from any free cell reaches the goal without touching an obstacle; this is
the configuration-space motion controller phi0 of Huber & Grupen.

For a foot swing we solve it once on a normalised vertical plane: ``s`` in [0, 1]
runs from lift-off to touch-down, ``h`` in [0, 1] is height over the swing
clearance.  The ground (``h <= 0``) and a keep-out band of low height over the middle
of the stride (a foot must clear the ground, not scuff along it) are obstacles.  An
affine map (stride length, clearance height) carries the path to any actual swing
and maps obstacles to obstacles, so one relaxation serves every step.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def relax_laplace(
    obstacle: NDArray[np.bool_], goal: NDArray[np.bool_], iterations: int = 3000, omega: float = 1.9
) -> Array:
    """Red-black SOR relaxation of Laplace's equation: obstacles (and the grid border) 1, goal 0."""
    u = np.ones(obstacle.shape, dtype=float)
    u[goal] = 0.0
    fixed = obstacle | goal
    fixed = fixed.copy()
    fixed[0, :] = fixed[-1, :] = fixed[:, 0] = fixed[:, -1] = True
    ii, jj = np.indices(u.shape)
    masks = [((ii + jj) % 2 == k) & ~fixed for k in (0, 1)]
    for _ in range(iterations):
        for m in masks:
            avg = np.zeros_like(u)
            avg[1:-1, 1:-1] = 0.25 * (u[:-2, 1:-1] + u[2:, 1:-1] + u[1:-1, :-2] + u[1:-1, 2:])
            u[m] += omega * (avg[m] - u[m])
    return u


@dataclass(frozen=True)
class HarmonicPath:
    """The swing path from steepest descent on the relaxed grid, in normalised (s, h)."""

    ns: int = 41
    nh: int = 21
    keepout_height: float = 0.7  # fraction of the clearance the foot must exceed mid-stride
    keepout_span: tuple[float, float] = (0.15, 0.85)
    potential: Array = field(init=False, repr=False, compare=False)
    waypoints: Array = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        pot, way = _solve(self.ns, self.nh, self.keepout_height, self.keepout_span)
        object.__setattr__(self, "potential", pot)
        object.__setattr__(self, "waypoints", way)

    def grid_coords(self) -> tuple[Array, Array]:
        s = np.linspace(-0.1, 1.1, self.ns)
        h = np.linspace(-0.1, 1.1, self.nh)
        return s, h

    def scaled(self, start: Array, goal: Array, clearance: float) -> Array:
        """Map the normalised path to 3-D points from ``start`` to ``goal`` lifting by ``clearance``.

        ``start`` and ``goal`` are float 3-vectors (a swing re-plans every control tick).
        """
        pts = start + self.waypoints[:, 0:1] * (goal - start)
        pts[:, 2] += self.waypoints[:, 1] * clearance
        return pts

    def scaled_with_length(self, start: Array, goal: Array, clearance: float) -> tuple[Array, Array]:
        """:meth:`scaled` and the arc length at each of its points (0 at ``start``)."""
        pts = self.scaled(start, goal, clearance)
        d = pts[1:] - pts[:-1]
        arclen = np.zeros(len(pts))
        np.cumsum(np.sqrt((d * d).sum(axis=1)), out=arclen[1:])
        return pts, arclen


@lru_cache(maxsize=8)
def _solve(ns: int, nh: int, keep_h: float, span: tuple[float, float]) -> tuple[Array, Array]:
    s = np.linspace(-0.1, 1.1, ns)
    h = np.linspace(-0.1, 1.1, nh)
    S, H = np.meshgrid(s, h, indexing="ij")
    obstacle = H < -1e-9  # the ground
    obstacle |= (span[0] < S) & (span[1] > S) & (keep_h > H)
    i_start = int(np.argmin(np.abs(s - 0.0)))
    i_goal = int(np.argmin(np.abs(s - 1.0)))
    j0 = int(np.argmin(np.abs(h - 0.0)))
    goal = np.zeros_like(obstacle)
    goal[i_goal, j0] = True
    u = relax_laplace(obstacle, goal)
    # steepest descent over the 8-neighbourhood; a harmonic function has no local minima
    path = [(i_start, j0)]
    visited = {path[0]}
    cur = path[0]
    for _ in range(ns * nh):
        if cur == (i_goal, j0):
            break
        best, best_val = None, u[cur]
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                nb = (cur[0] + di, cur[1] + dj)
                free = (di or dj) and 0 <= nb[0] < ns and 0 <= nb[1] < nh and not obstacle[nb]
                if free and nb not in visited and u[nb] < best_val:
                    best, best_val = nb, u[nb]
        if best is None:
            raise RuntimeError("harmonic path: local minimum (relaxation not converged)")
        cur = best
        visited.add(cur)
        path.append(cur)
    else:
        raise RuntimeError("harmonic path did not reach the goal")
    way = np.array([[s[i], h[j]] for i, j in path])
    way[0] = (0.0, 0.0)
    way[-1] = (1.0, 0.0)
    return u, way
