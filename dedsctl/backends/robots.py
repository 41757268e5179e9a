"""Robot descriptions: finding ``--robot NAME`` and checking what it binds.

A robot description (``robots/<name>/robot.yaml``) names the model file, binds the
spec's resources to it (``leg0`` -> three joints and a foot link, ``yaw`` -> the body
orientation) and each spec law to an implementation.  Lookup order for a name:

1. a path to a ``robot.yaml`` file or to a directory holding one;
2. each directory in the ``DEDSCTL_ROBOT_PATH`` environment variable (os.pathsep
   separated), as ``<dir>/<name>/robot.yaml``;
3. the repository's ``robots/<name>/robot.yaml``.

Everything a user can get wrong here raises :class:`~dedsctl.errors.UserError`.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from dedsctl.errors import Position, UserError

REPO_ROBOTS = Path(__file__).resolve().parents[2] / "robots"


@dataclass(frozen=True)
class LegBinding:
    name: str
    joints: tuple[str, str, str]
    foot: str


@dataclass(frozen=True)
class RobotDescription:
    name: str
    path: Path  # the robot.yaml
    urdf: Path
    base_link: str
    legs: dict[str, LegBinding]
    orientation: dict[str, str]  # resource -> body-orientation component ("yaw")
    laws: dict[str, str]  # spec law -> implementation name
    stance: dict[str, Any] = field(default_factory=dict)

    def resource_names(self) -> set[str]:
        return set(self.legs) | set(self.orientation)


def robot_search_path() -> list[Path]:
    dirs = [Path(p) for p in os.environ.get("DEDSCTL_ROBOT_PATH", "").split(os.pathsep) if p]
    return [*dirs, REPO_ROBOTS]


def available_robots() -> list[str]:
    names: set[str] = set()
    for d in robot_search_path():
        if d.is_dir():
            names.update(p.parent.name for p in d.glob("*/robot.yaml"))
    return sorted(names)


def find_robot(name: str) -> Path:
    """Path of the ``robot.yaml`` for ``name`` (a name or a path); UserError if there is none."""
    p = Path(name)
    if p.suffix in (".yaml", ".yml") and p.is_file():
        return p.resolve()
    if p.is_dir() and (p / "robot.yaml").is_file():
        return (p / "robot.yaml").resolve()
    for d in robot_search_path():
        cand = d / name / "robot.yaml"
        if cand.is_file():
            return cand.resolve()
    known = ", ".join(available_robots()) or "none"
    raise UserError(f"unknown robot '{name}' (known robots: {known})")


def _urdf_names(urdf: Path) -> tuple[set[str], set[str]]:
    try:
        root = ET.parse(urdf).getroot()
    except (ET.ParseError, OSError) as err:
        raise UserError(f"cannot read robot model: {err}", Position(str(urdf))) from None
    joints = {j.get("name", "") for j in root.iter("joint")}
    links = {lk.get("name", "") for lk in root.iter("link")}
    return joints, links


def load_robot(name: str) -> RobotDescription:
    """Find, parse and validate a robot description against its URDF."""
    path = find_robot(name)
    pos = Position(str(path))
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = Position(str(path), mark.line + 1, mark.column + 1) if mark else pos
        raise UserError(f"invalid YAML: {getattr(err, 'problem', err)}", where) from None
    if not isinstance(data, dict):
        raise UserError("robot description must be a mapping", pos)
    for key in ("urdf", "resources", "laws"):
        if key not in data:
            raise UserError(f"robot description lacks '{key}'", pos)
    urdf = (path.parent / str(data["urdf"])).resolve()
    if not urdf.is_file():
        raise UserError(f"robot model '{data['urdf']}' not found", pos)
    joints, links = _urdf_names(urdf)
    base = str(data.get("base_link", "base_link"))
    if base not in links:
        raise UserError(f"base_link '{base}' is not a link of {urdf.name}", pos)
    legs: dict[str, LegBinding] = {}
    orientation: dict[str, str] = {}
    resources = data["resources"]
    if not isinstance(resources, dict):
        raise UserError("'resources' must be a mapping", pos)
    for res, spec in resources.items():
        if not isinstance(spec, dict):
            raise UserError(f"resource '{res}' must be a mapping", pos)
        if "joints" in spec:
            js = tuple(str(j) for j in spec["joints"])
            if len(js) != 3:
                raise UserError(
                    f"resource '{res}' must name 3 joints (hip yaw, hip pitch, knee), got {len(js)}", pos
                )
            for j in js:
                if j not in joints:
                    raise UserError(f"resource '{res}' names joint '{j}' that {urdf.name} lacks", pos)
            foot = str(spec.get("foot", ""))
            if foot not in links:
                raise UserError(f"resource '{res}' names foot link '{foot}' that {urdf.name} lacks", pos)
            legs[str(res)] = LegBinding(str(res), js, foot)  # type: ignore[arg-type]
        elif "body_orientation" in spec:
            comp = str(spec["body_orientation"])
            if comp != "yaw":
                raise UserError(
                    f"resource '{res}': only body_orientation 'yaw' is supported, got '{comp}'", pos
                )
            orientation[str(res)] = comp
        else:
            raise UserError(f"resource '{res}' binds neither joints nor body_orientation", pos)
    laws = data["laws"]
    if not isinstance(laws, dict):
        raise UserError("'laws' must be a mapping", pos)
    return RobotDescription(
        name=str(data.get("name", path.parent.name)),
        path=path,
        urdf=urdf,
        base_link=base,
        legs=legs,
        orientation=orientation,
        laws={str(k): str(v) for k, v in laws.items()},
        stance=dict(data.get("stance") or {}),
    )
