"""The schema of ``robot.yaml`` (strict: unknown keys and wrong types are positioned user errors).

One schema for every robot: the quadruped is one URDF (``urdf``, ``base_link``); a robot of several
models (Dexter: a generated head, two Franka Pandas from ``pybullet_data``, a table, a ball, a window)
names the others under ``models`` with their base poses, and each resource says which model's joints
and links it binds (``model:``; absent: the main model).  Cross-checks against the URDFs are in
:mod:`dedsctl.backends.robots`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

PYBULLET_DATA = "pybullet_data:"


def resolve_model_path(urdf: str, here: Path) -> Path:
    """A model file: ``pybullet_data:<relative path>`` (shipped with pybullet, never copied), or relative
    to the description's directory."""
    if urdf.startswith(PYBULLET_DATA):
        import pybullet_data  # a data directory; no simulator is imported

        return Path(pybullet_data.getDataPath()) / urdf[len(PYBULLET_DATA) :]
    return (here / urdf).resolve()


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ModelBinding(_Strict):
    """A further model of the world: its file and base pose; fixed to the world unless ``free``."""

    urdf: str = Field(description="Relative to robot.yaml, or pybullet_data:<path>.")
    base: tuple[float, float, float] = Field(description="m, the base's position in the world.")
    yaw: float = Field(0.0, description="rad, the base's heading.")
    free: bool = Field(False, description="A free object (the ball), not fixed to the world.")


class ResourceBinding(_Strict):
    """One spec resource on a model: motor variables (joints) and named links, or the base heading."""

    model: str | None = Field(
        default=None, description="The model (of models:) whose joints and links these are; absent: urdf's."
    )

    joints: list[str] = Field(default_factory=list, description="URDF joints this resource actuates.")
    links: dict[str, str] = Field(
        default_factory=dict, description="role -> URDF link (e.g. foot: leg0_foot)."
    )
    body_orientation: Literal["yaw"] | None = Field(
        default=None, description="The resource is the base heading."
    )


class LawBinding(_Strict):
    """A spec law bound to a registered law kind (implemented in the robot's module)."""

    kind: str


class PhysicsSettings(_Strict):
    """The simulated world (the PyBullet backend reads these)."""

    time_step: float = Field(1.0 / 240.0, gt=0)
    solver_iterations: int = Field(150, ge=1)
    control_every: int = Field(2, ge=1, description="physics steps per control tick")
    gravity: float = 9.81
    friction: float = Field(1.0, ge=0, description="lateral friction of the ground and of the tracked links")
    rolling_friction: float = Field(
        0.0005, ge=0, description="of the tracked links (a planted foot must not roll)"
    )
    spinning_friction: float = Field(0.001, ge=0, description="of the tracked links (nor pivot)")
    motor_force: float = Field(3.0, gt=0, description="N m, per joint")
    position_gain: float = Field(0.3, gt=0)
    velocity_gain: float = Field(1.0, ge=0)


class ExecutionModel(_Strict):
    """:class:`dedsctl.control.runtime.ExecutionSettings` as the description spells it."""

    timeout: float = Field(2.5, gt=0)
    settle: float = Field(0.15, gt=0)
    observe_window: float = Field(0.1, gt=0)
    conv_window: float = Field(0.12, gt=0)
    conv_eps: float = Field(-1e-4, le=0)
    conv_relative: bool = True
    min_time: float = Field(0.15, ge=0)
    reset_settle: float = Field(0.4, ge=0)
    damping: float = Field(1e-3, ge=0)


class RobotFile(_Strict):
    """The schema of ``robot.yaml``."""

    name: str = Field(pattern=r"^[A-Za-z0-9_.\-]+$")
    description: str | None = None
    urdf: str
    base_link: str = "base_link"
    module: str = Field(description="The robot's Python module (body and laws), relative to robot.yaml.")
    spec: str | None = Field(default=None, description="The robot's default spec, relative to robot.yaml.")
    gaits: str | None = Field(default=None, description="Hand-written gaits, relative to robot.yaml.")
    programs: str | None = Field(
        default=None, description="Hand-written programs of an episodic robot, relative to robot.yaml."
    )
    models: dict[str, ModelBinding] = Field(
        default_factory=dict, description="Further models of the world (a robot of several URDFs)."
    )
    resources: dict[str, ResourceBinding] = Field(min_length=1)
    laws: dict[str, LawBinding] = Field(min_length=1)
    physics: PhysicsSettings = Field(default_factory=PhysicsSettings)
    execution: ExecutionModel = Field(default_factory=ExecutionModel)
    settings: dict[str, Any] = Field(
        default_factory=dict, description="Validated by the robot module's Body."
    )
