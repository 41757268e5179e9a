"""Dexter's world settings, read once from ``robots/dexter/robot.yaml`` (``world``, ``camera``, ``features``).

Everything the PyBullet world, the sensors and the laws of the humanoid need that is a number or a
file lives in the robot description, not in code: the bodies and where they stand, the home
postures, the camera pair, and what each visual feature responds to.  This module only turns that
mapping into typed, validated settings; a bad value is a one-line user error.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from dedsctl.control.vision import Intrinsics, PanTiltHead
from dedsctl.errors import Position, UserError
from dedsctl.spec.yamlpos import load_yaml

PYBULLET_DATA = "pybullet_data:"


@dataclass(frozen=True)
class BodySpec:
    """One body of the world: its model file, base position and heading, fixed or free."""

    urdf: str  # a path, or "pybullet_data:<relative path>"
    base: tuple[float, float, float]
    yaw: float = 0.0
    free: bool = False

    def resolve(self, here: Path) -> str:
        if self.urdf.startswith(PYBULLET_DATA):
            import pybullet_data

            return str(Path(pybullet_data.getDataPath()) / self.urdf[len(PYBULLET_DATA) :])
        return str((here / self.urdf).resolve())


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
    raw: dict[str, Any] = field(default_factory=dict, repr=False)


def _floats(v: Any, n: int, what: str, pos: Position) -> tuple[float, ...]:
    try:
        out = tuple(float(x) for x in v)
    except (TypeError, ValueError):
        raise UserError(f"{what} must be a list of {n} numbers", pos) from None
    if len(out) != n:
        raise UserError(f"{what} must have {n} numbers, got {len(out)}", pos)
    return out


def load_settings(path: Path) -> DexterSettings:
    """Parse Dexter's ``robot.yaml``; every missing or malformed entry is a UserError naming the file."""
    pos = Position(str(path))
    try:
        data = load_yaml(path).data  # bounded, positioned errors
    except (OSError, yaml.YAMLError) as err:
        raise UserError(f"cannot read robot description: {err}", pos) from None
    try:
        w, cam, feats = data["world"], data["camera"], data["features"]
        resources = {
            str(name): Resource(
                str(r.get("body", "robot")),
                tuple(str(j) for j in r["joints"]),
                {str(k): str(v) for k, v in (r.get("links") or {}).items()},
            )
            for name, r in data["resources"].items()
        }
        bodies = {
            str(name): BodySpec(
                str(b["urdf"]),
                _floats(b["base"], 3, f"body {name} base", pos),
                float(b.get("yaw", 0.0)),
                bool(b.get("free", False)),
            )
            for name, b in w["bodies"].items()
        }
        intr = Intrinsics(int(cam["width"]), int(cam["height"]), float(np.deg2rad(cam["fov_y_deg"])))
        eyes = _floats(w["eyes"], 2, "world.eyes", pos)
        head = PanTiltHead(
            _floats(w["neck"], 3, "world.neck", pos),
            float(w["tilt_offset"]),
            (eyes[0], eyes[1]),  # type: ignore[arg-type]
            float(w["baseline"]),
            intr,
        )
        features = {
            str(name): Feature(
                str(name),
                tuple(str(e) for e in f["entities"]),
                float(f["min_area"]),
                float(f.get("min_motion", 0.0)),
                float(f.get("min_facing", -1.0)),
            )
            for name, f in feats.items()
        }
        render = _floats(cam["render"], 2, "camera.render", pos)
        settings = DexterSettings(
            path=Path(path),
            head_urdf=(Path(path).parent / str(data["urdf"])).resolve(),
            resources=resources,
            laws={str(k): str(v) for k, v in data["laws"].items()},
            bodies=bodies,
            time_step=float(w["time_step"]),
            control_every=int(w["control_every"]),
            arm_home=_floats(w["arm_home"], 7, "world.arm_home", pos),
            finger_open=float(w["finger_open"]),
            finger_position_gain=float(w["finger_position_gain"]),
            head_home=_floats(w["head_home"], 2, "world.head_home", pos),  # type: ignore[arg-type]
            friction=float(w["friction"]),
            ball_rolling_friction=float(w["ball_rolling_friction"]),
            head=head,
            render=(int(render[0]), int(render[1])),
            near=float(cam["near"]),
            far=float(cam["far"]),
            pixel_noise=float(cam["pixel_noise"]),
            motion_window=float(cam["motion_window"]),
            features=features,
            raw=data,
        )
    except (KeyError, TypeError, AttributeError) as err:
        raise UserError(f"robot description lacks or mistypes {err}", pos) from None
    for name in ("left_arm", "right_arm", "ball", "table", "window"):
        if name not in bodies:
            raise UserError(f"world.bodies lacks '{name}'", pos)
    for r in resources.values():
        if r.body != "robot" and r.body not in bodies:
            raise UserError(f"resource names unknown body '{r.body}'", pos)
    return settings
