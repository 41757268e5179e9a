"""The saccade's posture model: learned in stage 1, carried by the learned program into later stages."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dedsctl.backends.programs import PostureModel, Program
from dedsctl.errors import UserError
from dedsctl.learning.episodic import EpisodicSettings
from dedsctl.learning.posture import PostureDistribution, carried_posture, posture_model

GRID = np.array([(p, t) for p in (-0.2, 0.0, 0.2) for t in (0.1, 0.3)])


def program(name: str, posture: PostureModel | None) -> Program:
    return Program(name, "p_track", ("track(motion)->head",), (), posture=posture)


def test_the_learned_distribution_is_what_the_program_carries():
    dist = PostureDistribution(GRID)
    for _ in range(4):
        dist.observe((0.01, 0.29))
    model = posture_model(dist)
    name, weights = carried_posture({"SaccadeTrack": program("SaccadeTrack", model),
                                     "ReachGrab": program("ReachGrab", None)}, GRID)
    assert name == "SaccadeTrack"
    assert np.allclose(weights, dist.weights) and int(np.argmax(weights)) == 3  # the (0.0, 0.3) cell
    assert carried_posture({"ReachGrab": program("ReachGrab", None)}, GRID) is None  # uniform then


def test_a_model_on_another_grid_or_two_models_are_refused():
    model = posture_model(PostureDistribution(GRID))
    with pytest.raises(UserError, match="not this robot's saccade grid"):
        carried_posture({"SaccadeTrack": program("SaccadeTrack", model)}, GRID[:-1])
    other = dataclasses.replace(model, weights=(1.0, 0, 0, 0, 0, 0))
    with pytest.raises(UserError, match="different saccade posture models"):
        carried_posture({"A": program("A", model), "B": program("B", other)}, GRID)


def test_the_setting_is_checked():
    assert EpisodicSettings().posture == "carried"
    assert EpisodicSettings(posture="uniform").posture == "uniform"
    with pytest.raises(UserError, match="posture is one of carried, uniform"):
        EpisodicSettings(posture="learned")
