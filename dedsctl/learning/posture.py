"""The saccade's empirical model Pr(θ_head | u = u₀): a non-parametric distribution over head postures.

Stage 1 of the paper (Fig. 4b): the distribution starts uniform over the head's pan/tilt range and,
episode by episode, gathers mass where track converged on the stimulus -- so the saccade, which
draws its reference posture from it, learns where the experimenter presents things.  The grid is
the body's (``law_settings.saccade_grid`` cells over the head's joint range); an observation adds
one count to the nearest cell; the uniform prior carries ``prior_mass`` counts in all.  Entropy in
bits; the peak is the most probable cell's centre.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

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
