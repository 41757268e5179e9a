"""Dexter's settings, read once from ``robots/dexter/robot.yaml`` through the shared robot description.

Everything the PyBullet world, the sensors and the laws of the humanoid need that is a number or a
file lives in the robot description, not in code.  The shared schema (dedsctl/backends/robotfile.py)
holds the models and where they stand, the resources on their joints and links, the law kinds, the
physics and execution settings; Dexter's own ``settings:`` (home postures, the head's geometry, the
camera pair, what each visual feature responds to, the experimenter, the laws' gains) are validated by
:class:`DexterSettingsModel`.  This module turns both into typed settings; a bad value is a one-line
user error at its ``file:line:col``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, with_config

from dedsctl.backends.robotfile import PYBULLET_DATA, resolve_model_path  # noqa: F401 (re-exported)
from dedsctl.control.runtime import ExecutionSettings
from dedsctl.control.vision import Intrinsics, PanTiltHead
from dedsctl.errors import Position, UserError
from dedsctl.spec.yamlpos import load_yaml


@dataclass(frozen=True)
class BodySpec:
    """One body of the world: its model file, base position and heading, fixed or free."""

    urdf: str  # a path, or "pybullet_data:<relative path>"
    base: tuple[float, float, float]
    yaw: float = 0.0
    free: bool = False

    def resolve(self, here: Path) -> str:
        return str(resolve_model_path(self.urdf, here))


@dataclass(frozen=True)
class Feature:
    """A visual feature: which entities carry it and how large (and how fast) a blob must be."""

    name: str
    entities: tuple[str, ...]
    min_area: float  # px at the analytic resolution
    min_motion: float = 0.0  # m the entity moved within the world's motion window (motion)
    min_facing: float = -1.0  # cos(normal, ray to the camera) a disc-shaped entity must reach


@dataclass(frozen=True)
class Resource:
    """A spec resource bound to joints (and named links) of one body."""

    body: str  # "robot" for the head model itself
    joints: tuple[str, ...]
    links: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class DexterSettings:
    path: Path  # the robot.yaml
    head_urdf: Path
    resources: dict[str, Resource]
    laws: dict[str, str]
    bodies: dict[str, BodySpec]
    time_step: float
    control_every: int
    arm_home: tuple[float, ...]
    finger_open: float
    finger_position_gain: float
    head_home: tuple[float, float]
    friction: float
    ball_rolling_friction: float
    head: PanTiltHead
    render: tuple[int, int]
    near: float
    far: float
    pixel_noise: float
    motion_window: float
    features: dict[str, Feature]
    raw: dict[str, Any] = field(default_factory=dict, repr=False)  # settings: as a mapping (dumped model)
    solver_iterations: int = 100
    execution: ExecutionSettings = field(default_factory=ExecutionSettings)


@with_config(ConfigDict(extra="forbid"))
@dataclass(frozen=True)
class LawSettings:
    """The laws' gains, rates and tolerances (``robot.yaml`` ``law_settings``; docs/dexter.md)."""

    saccade_gain: float = 6.0  # 1/s
    head_rate: float = 2.0  # rad/s
    saccade_tol: float = 0.03  # rad
    saccade_grid: tuple[int, int] = (13, 9)  # pan × tilt cells of Pr(θ_head | u = u0)
    track_gain: float = 10.0  # 1/s on the pixel error
    track_rate: float = 900.0  # px/s
    track_tol: float = 25.0  # px (640×480, 3.4°) from each image centre
    track_holds_head: bool = True  # no cue: track keeps the head (saccade ◁ track is track; docs/dexter.md)
    reach_feature: str = "saturated"  # the Cartesian stream reach takes its target from
    approach: float = 0.10  # m above the target the hand passes first
    waypoint_tol: float = 0.02  # m
    hand_speed: float = 0.25  # m/s
    orient_gain: float = 3.0  # 1/s on the grasp-orientation error
    reach_tol: float = 0.03  # m
    arm_windup: float = 0.05  # rad: an arm reference this far ahead of the measured joints is blocked
    workspace: tuple[float, float, float, float] = (0.0, 0.30, 0.783, 0.78)  # shoulder x, y, z; radius (m)
    f_ref: float = 5.0  # N per fingertip
    grab_gain: float = 18.0  # 1/s on the force error
    force_rate: float = 120.0  # N/s
    finger_stiffness: float = 1000.0  # N/m, the force Jacobian -K
    grab_tol: float = 1.5  # N
    contact_force: float = 0.2  # N for a fingertip to be in contact
    near_floor: float = 0.40  # m along the gaze: where φ_cond stops improving
    cond_speed: float = 0.15  # m/s
    cond_tol: float = 0.05  # relative, over the floor



class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


Range = tuple[float, float]
Probability = Annotated[float, Field(ge=0.0, le=1.0)]


class WorldModel(_Strict):
    """Home postures, servos and the head's geometry (``settings.world``)."""

    arm_home: tuple[float, float, float, float, float, float, float]
    finger_open: float = Field(gt=0)
    finger_position_gain: float = Field(gt=0)
    head_home: tuple[float, float]
    ball_rolling_friction: float = Field(ge=0)
    neck: tuple[float, float, float]
    tilt_offset: float
    eyes: tuple[float, float]
    baseline: float = Field(gt=0)


class CameraModel(_Strict):
    """The analytic camera pair and the rendered one (``settings.camera``)."""

    width: int = Field(gt=0)
    height: int = Field(gt=0)
    fov_y_deg: float = Field(gt=0, lt=180)
    render: tuple[int, int]
    near: float = Field(gt=0)
    far: float = Field(gt=0)
    pixel_noise: float = Field(ge=0)
    motion_window: float = Field(gt=0)


class FeatureModel(_Strict):
    entities: list[str] = Field(min_length=1)
    min_area: float = Field(ge=0)
    min_motion: float = Field(0.0, ge=0)
    min_facing: float = Field(-1.0, ge=-1.0, le=1.0)


class Stage1Model(_Strict):
    present: Probability
    direction: tuple[float, float]
    spread: float = Field(ge=0)
    distance: Range
    amplitude: float = Field(ge=0)
    frequency: float = Field(ge=0)


class Stage2Model(_Strict):
    graspable: Probability
    handed: Probability
    table: tuple[Range, Range]
    hand: tuple[Range, Range, Range]


class Stage3Model(_Strict):
    close: Probability
    close_distance: float = Field(gt=0)
    table: tuple[Range, Range]


class ExperimenterModel(_Strict):
    """The scripted experimenter of §VI (``settings.experimenter``; experimenter.py)."""

    park: tuple[float, float, float]
    stage1: Stage1Model
    stage2: Stage2Model
    stage3: Stage3Model
    release_force: float = Field(gt=0)


class DexterSettingsModel(_Strict):
    """``settings:`` of Dexter's robot.yaml (the Body's settings_model)."""

    world: WorldModel
    camera: CameraModel
    features: dict[str, FeatureModel] = Field(min_length=1)
    experimenter: ExperimenterModel
    law_settings: LawSettings = Field(default_factory=LawSettings)


ENTITIES = ("ball", "patch", "window")  # what sensors.py can see
MODELS = ("left_arm", "right_arm", "ball", "table", "window")  # what world.py handles by name


def load_settings(path: Path) -> DexterSettings:
    """Dexter's ``robot.yaml`` through the shared robot description; a bad entry is a positioned UserError."""
    from dedsctl.backends.robots import load_robot

    desc = load_robot(str(path))
    f, model = desc.file, desc.settings
    located = load_yaml(desc.path)

    def at(*key: str | int) -> Position:
        value = (*key, "__value__")
        return located.position(value if value in located.positions else key)

    for name in MODELS:
        if name not in f.models:
            raise UserError(f"models lacks '{name}' (Dexter's world needs {', '.join(MODELS)})", at("models"))
    for fname, feat in model.features.items():
        for i, ent in enumerate(feat.entities):
            if ent not in ENTITIES:
                raise UserError(
                    f"feature '{fname}' names entity '{ent}' (entities: {', '.join(ENTITIES)})",
                    at("settings", "features", fname, "entities", i),
                )
    resources = {
        name: Resource(r.model or "robot", tuple(r.joints), dict(r.links)) for name, r in f.resources.items()
    }
    bodies = {
        name: BodySpec(m.urdf, tuple(m.base), m.yaw, m.free)  # type: ignore[arg-type]
        for name, m in f.models.items()
    }
    w, cam = model.world, model.camera
    intr = Intrinsics(cam.width, cam.height, float(np.deg2rad(cam.fov_y_deg)))
    head = PanTiltHead(w.neck, w.tilt_offset, w.eyes, w.baseline, intr)
    features = {
        name: Feature(name, tuple(ft.entities), ft.min_area, ft.min_motion, ft.min_facing)
        for name, ft in model.features.items()
    }
    return DexterSettings(
        path=desc.path,
        head_urdf=desc.urdf.path,
        resources=resources,
        laws={law: b.kind for law, b in f.laws.items()},
        bodies=bodies,
        time_step=f.physics.time_step,
        control_every=f.physics.control_every,
        arm_home=w.arm_home,
        finger_open=w.finger_open,
        finger_position_gain=w.finger_position_gain,
        head_home=w.head_home,
        friction=f.physics.friction,
        ball_rolling_friction=w.ball_rolling_friction,
        head=head,
        render=cam.render,
        near=cam.near,
        far=cam.far,
        pixel_noise=cam.pixel_noise,
        motion_window=cam.motion_window,
        features=features,
        raw=model.model_dump(),
        solver_iterations=f.physics.solver_iterations,
        execution=ExecutionSettings(**f.execution.model_dump()),
    )
