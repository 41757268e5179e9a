"""The saccade's empirical model Pr(θ_head | u = u₀): a non-parametric distribution over head postures.

Stage 1 of the paper (Fig. 4b): the distribution starts uniform over the head's pan/tilt range and,
episode by episode, gathers mass where track converged on the stimulus -- so the saccade, which
draws its reference posture from it, learns where the experimenter presents things.  The grid is
the body's (``law_settings.saccade_grid`` cells over the head's joint range); an observation adds
one count to the nearest cell; the uniform prior carries ``prior_mass`` counts in all.  Entropy in
bits; the peak is the most probable cell's centre.

A learned program keeps the model: stage 1 writes it into SACCADETRACK's program.json
(:func:`posture_model`), and a later stage that uses the program draws its saccades from it
(:func:`carried_posture`; ``posture: carried``, the default, or ``uniform``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dedsctl.backends.programs import PostureModel, Program
from dedsctl.errors import UserError

Array = NDArray[np.float64]


@dataclass
class PostureDistribution:
    postures: Array  # (N, 2) cell centres (pan, tilt) in rad
    prior_mass: float = 1.0  # counts of the uniform prior, spread over every cell
    counts: Array = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        self.postures = np.asarray(self.postures, dtype=float)
        if self.counts is None:
            self.counts = np.zeros(len(self.postures))

    @property
    def weights(self) -> Array:
        w = self.prior_mass / len(self.postures) + self.counts
        return np.asarray(w / w.sum())

    def observe(self, posture: Sequence[float]) -> int:
        """Count ``posture`` (pan, tilt) in its nearest cell; returns the cell's index."""
        d = np.linalg.norm(self.postures - np.asarray(posture, dtype=float)[:2], axis=1)
        k = int(np.argmin(d))
        self.counts[k] += 1.0
        return k

    def entropy_bits(self) -> float:
        w = self.weights
        return float(-(w * np.log2(w)).sum())

    def peak(self) -> Array:
        return np.asarray(self.postures[int(np.argmax(self.weights))])

    def peak_error_deg(self, direction: Sequence[float]) -> float:
        """Joint-space distance (deg) from the peak cell's centre to ``direction`` (pan, tilt)."""
        return math.degrees(float(np.linalg.norm(self.peak() - np.asarray(direction, dtype=float))))

    def grid_shape(self) -> tuple[int, int]:
        pans = np.unique(np.round(self.postures[:, 0], 9))
        tilts = np.unique(np.round(self.postures[:, 1], 9))
        return len(pans), len(tilts)

    def summary(self, direction: Sequence[float] | None, before_bits: float) -> dict[str, Any]:
        nx, ny = self.grid_shape()
        return {
            "grid": [nx, ny],
            "pan_range": [float(self.postures[:, 0].min()), float(self.postures[:, 0].max())],
            "tilt_range": [float(self.postures[:, 1].min()), float(self.postures[:, 1].max())],
            "prior": f"uniform, {self.prior_mass:g} count(s) over {len(self.postures)} cells",
            "observations": int(self.counts.sum()),
            "peak": [round(float(v), 4) for v in self.peak()],
            "presentation_direction": None if direction is None else [float(v) for v in direction],
            "peak_error_deg": None if direction is None else round(self.peak_error_deg(direction), 2),
            "entropy_bits_before": round(before_bits, 4),
            "entropy_bits_after": round(self.entropy_bits(), 4),
            "weights": [round(float(v), 6) for v in self.weights],
        }


def posture_model(dist: PostureDistribution) -> PostureModel:
    """The distribution as the model a learned program carries (program.json ``posture``)."""
    return PostureModel(tuple((float(p), float(t)) for p, t in dist.postures),
                        tuple(float(w) for w in dist.weights))


def carried_posture(programs: Mapping[str, Program], postures: Array) -> tuple[str, Array] | None:
    """The saccade model the session's learned programs carry, on the body's grid ``postures``: the
    program's name and the weights (None: no program carries one, so the saccade stays uniform).

    Stage 1 learns Pr(θ_head | u = u₀) beside SACCADETRACK; the robot keeps that model when the program
    becomes an action of a later stage, as it keeps the policy ("reapply SACCADETRACK … without
    re-learning"), rather than guessing uniformly again.  Two programs carrying different models, or a
    model on another grid than this body's, is a UserError (the run could not say which one it used)."""
    found: dict[str, PostureModel] = {p.name: p.posture for p in programs.values() if p.posture is not None}
    if not found:
        return None
    name, model = sorted(found.items())[0]
    if any(m != model for m in found.values()):
        raise UserError(f"programs {', '.join(sorted(found))} carry different saccade posture models")
    grid = np.asarray(model.postures, dtype=float)
    if grid.shape != np.shape(postures) or not np.allclose(grid, postures, atol=1e-9):
        raise UserError(f"program {name}: its saccade posture grid ({len(grid)} cells) is not this robot's "
                        f"saccade grid ({len(postures)} cells)")
    return name, np.asarray(model.weights, dtype=float)
