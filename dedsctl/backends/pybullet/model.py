"""The robot's kinematic model read from its URDF, and the predicate definitions as plain data.

Leg parameters (hip position and direction, coxa, thigh and shank lengths, joint
limits) are read from the joint origins in the URDF, so the analytic
:class:`~dedsctl.control.kinematics.LegModel` used by the controllers is the same
kinematics PyBullet simulates (a test checks this against PyBullet's link states).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from dedsctl.backends.robots import RobotDescription
from dedsctl.control.kinematics import LegModel
from dedsctl.errors import Position, UserError

DEFAULT_SPEC = Path(__file__).resolve().parents[3] / "specs" / "quadruped.yaml"


@dataclass(frozen=True)
class PredicateDef:
    """One predicate of the spec: ``name`` is the convergence of ``law`` on ``inputs``."""

    name: str
    law: str
    inputs: tuple[str, ...]


def predicate_defs(spec: Any = None) -> tuple[PredicateDef, ...]:
    """Predicate definitions from a loaded spec, a path, a mapping or ``None`` (default spec).

    A spec object is read through ``spec.predicates``: an ordered mapping name ->
    (law, inputs) or name -> object with ``.law`` and ``.input``/``.inputs``.
    """
    if spec is None:
        spec = DEFAULT_SPEC
    if isinstance(spec, str | Path):
        path = Path(spec)
        try:
            data = yaml.safe_load(path.read_text())
        except (OSError, yaml.YAMLError) as err:
            raise UserError(f"cannot read spec: {err}", Position(str(path))) from None
        preds = (data or {}).get("predicates")
        if not isinstance(preds, Mapping):
            raise UserError("spec has no 'predicates' mapping", Position(str(path)))
        return tuple(PredicateDef(str(k), str(v["law"]), tuple(v["input"])) for k, v in preds.items())
    if isinstance(spec, Sequence) and all(isinstance(d, PredicateDef) for d in spec):
        return tuple(spec)
    preds = spec.predicates if hasattr(spec, "predicates") else spec
    out = []
    for name, val in preds.items():
        if isinstance(val, tuple | list):
            law, inputs = val[0], val[1]
        elif isinstance(val, Mapping):
            law, inputs = val["law"], val.get("input", val.get("inputs"))
        else:
            law = val.law
            inputs = getattr(val, "input", None) or getattr(val, "inputs", None)
        law_name = getattr(law, "name", law)
        out.append(PredicateDef(str(name), str(law_name), tuple(str(getattr(r, "name", r)) for r in inputs)))
    return tuple(out)


def _origin(joint: ET.Element) -> tuple[tuple[float, ...], tuple[float, ...]]:
    o = joint.find("origin")
    if o is None:
        return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    xyz = tuple(float(v) for v in o.get("xyz", "0 0 0").split())
    rpy = tuple(float(v) for v in o.get("rpy", "0 0 0").split())
    return xyz, rpy


def leg_models(robot: RobotDescription) -> dict[str, LegModel]:
    """Analytic leg models for every leg resource, from the URDF's joint origins and limits."""
    root = ET.parse(robot.urdf).getroot()
    joints = {j.get("name"): j for j in root.iter("joint")}
    by_child = {j.find("child").get("link"): j for j in root.iter("joint") if j.find("child") is not None}
    pos = Position(str(robot.path))
    out: dict[str, LegModel] = {}
    for res, leg in robot.legs.items():
        yaw_j, pitch_j, knee_j = (joints[n] for n in leg.joints)
        foot_j = by_child.get(leg.foot)
        if foot_j is None:
            raise UserError(f"foot link '{leg.foot}' of '{res}' has no parent joint", pos)
        axes = [tuple(float(v) for v in j.find("axis").get("xyz").split()) for j in (yaw_j, pitch_j, knee_j)]
        if axes != [(0.0, 0.0, 1.0), (0.0, -1.0, 0.0), (0.0, 1.0, 0.0)]:
            raise UserError(f"leg '{res}' is not a yaw-pitch-knee chain with axes z, -y, y (got {axes})", pos)
        (hx, hy, hz), (_, _, hyaw) = _origin(yaw_j)
        coxa = _origin(pitch_j)[0][0]
        thigh = _origin(knee_j)[0][0]
        shank = _origin(foot_j)[0][0]
        lims = [j.find("limit") for j in (yaw_j, pitch_j, knee_j)]
        lower = tuple(float(lim.get("lower")) for lim in lims)
        upper = tuple(float(lim.get("upper")) for lim in lims)
        out[res] = LegModel(
            (hx, hy, hz), math.atan2(math.sin(hyaw), math.cos(hyaw)), coxa, thigh, shank, lower, upper
        )  # type: ignore[arg-type]
    return out
