"""Dexter as the runtime needs it apart from its laws: joint space, episode memory, signals, settings.

The body is where the laws of the humanoid share state, explicitly (:class:`EpisodeMemory`): which
laws were activated this episode (their predicates read X before), the saccade's last reference
posture, reach's target.  It also owns the perceptual choices the laws share -- which blob of a
feature is *the* stimulus, where the Cartesian target of reach comes from, what counts as held --
and the saccade distribution Pr(θ_head | u = u₀), a weighted grid over the head's range (uniform
until learning updates it).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, fields
from pathlib import Path
from types import SimpleNamespace
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel

from dedsctl.control.law import Body, Command
from dedsctl.control.world import Configuration
from dedsctl.errors import Position, UserError

from .settings import DexterSettings, DexterSettingsModel, LawSettings
from .world import Blob, DexterState

Array = NDArray[np.float64]


def law_settings(raw: dict[str, Any], pos: Position) -> LawSettings:
    names = {f.name for f in fields(LawSettings)}
    unknown = set(raw) - names
    if unknown:
        raise UserError(f"unknown law setting '{sorted(unknown)[0]}'", pos)
    vals = {k: tuple(v) if isinstance(v, list) else v for k, v in raw.items()}
    return LawSettings(**vals)


@dataclass
class EpisodeMemory:
    """What the laws of one episode share (cleared at every reset)."""

    activated: set[tuple[str, tuple[str, ...]]] = field(default_factory=set)
    saccade_ref: Array | None = None
    reach_target: Array | None = None
    reach_entity: str | None = None  # the sensor entity reach's target was triangulated from


@dataclass
class DexterCommand(Command):
    """Joint references of every resource (head, left arm, left hand)."""


def _urdf_limits(path: str) -> dict[str, tuple[float, float]]:
    out = {}
    for j in ET.parse(path).getroot().iter("joint"):
        lim = j.find("limit")
        if j.get("type") in ("revolute", "prismatic") and lim is not None:
            out[str(j.get("name"))] = (float(lim.get("lower", 0)), float(lim.get("upper", 0)))
    return out


def description_of(settings: DexterSettings) -> SimpleNamespace:
    """The robot description as :class:`~dedsctl.control.law.Body` reads it (several models, one joint space).

    Joints are qualified by their model (``left_arm/panda_joint1``): the arms are separate URDFs.
    """
    limits = _urdf_limits(str(settings.head_urdf))
    panda = _urdf_limits(settings.bodies["left_arm"].resolve(settings.path.parent))
    resources = {}
    joint_limits: dict[str, tuple[float, float]] = {}
    for name, res in settings.resources.items():
        src = limits if res.body == "robot" else panda
        qualified = [f"{res.body}/{j}" for j in res.joints]
        for j, q in zip(res.joints, qualified, strict=True):
            if j not in src:
                raise UserError(
                    f"resource '{name}' names joint '{j}' its model lacks", Position(str(settings.path))
                )
            joint_limits[q] = src[j]
        resources[name] = SimpleNamespace(joints=qualified, links=dict(res.links))
    laws = {law: SimpleNamespace(kind=kind) for law, kind in settings.laws.items()}
    return SimpleNamespace(resources=resources, joint_limits=joint_limits, laws=laws, path=settings.path)


class DexterBody(Body):
    """The humanoid: a fixed torso, a pan/tilt head and the left arm and hand as resources."""

    settings_model: ClassVar[type[BaseModel]] = DexterSettingsModel  # settings: of robot.yaml

    def __init__(self, settings: DexterSettings) -> None:
        super().__init__(description_of(settings))
        self.settings = settings
        self.law_settings = law_settings(settings.raw.get("law_settings") or {}, Position(str(settings.path)))
        self.n_joints = len(self.joints)
        self.cols = {name: np.asarray(c, dtype=int) for name, c in self.columns.items()}
        self.finger_open = np.full(2, settings.finger_open)
        # the grasp posture: hand z down, fingers closing along world y
        self.grasp_rotation = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
        self.memory = EpisodeMemory()
        self.rng = np.random.default_rng(0)
        head = settings.head
        nx, ny = self.law_settings.saccade_grid
        pans = np.linspace(head.lower[0], head.upper[0], nx)
        tilts = np.linspace(head.lower[1], head.upper[1], ny)
        self.saccade_postures = np.array([(p, t) for p in pans for t in tilts])
        self.saccade_weights = np.full(len(self.saccade_postures), 1.0 / len(self.saccade_postures))
        self.saccade_cell = np.array([(pans[1] - pans[0]) / 2, (tilts[1] - tilts[0]) / 2])

    # -- episodes ---------------------------------------------------------------------------
    def initial_configuration(self, rng: np.random.Generator) -> Configuration:
        self.rng = rng
        self.memory = EpisodeMemory()
        s = self.settings
        q = np.concatenate([np.asarray(s.head_home), np.asarray(s.arm_home), self.finger_open])
        return Configuration(np.asarray(s.head.neck), 0.0, q)

    def new_command(self, configuration: Configuration) -> DexterCommand:
        return DexterCommand(np.array(configuration.q, dtype=float))

    def fell(self, state: Any) -> bool:
        """Dexter's torso is fixed: it cannot fall."""
        return False

    def diagnostics(self, predicates: Any, state: DexterState) -> dict[str, Any]:  # type: ignore[override]
        return {
            "hand": [round(float(v), 4) for v in state.hand_pos],
            "ball": [round(float(v), 4) for v in state.ball_pos],
            "fingertip_forces": [round(float(v), 2) for v in state.fingertip_forces],
            "head": [round(float(v), 4) for v in state.q[self.cols["head"]]],
        }

    # -- what the laws share ----------------------------------------------------------------
    def sample_saccade(self) -> Array:
        """A head posture from the saccade distribution: a weighted cell, uniform within it."""
        k = self.rng.choice(len(self.saccade_postures), p=self.saccade_weights)
        jitter = self.rng.uniform(-1.0, 1.0, 2) * self.saccade_cell
        return self.settings.head.clip(self.saccade_postures[k] + jitter)

    @staticmethod
    def select_blob(state: DexterState, feature: str) -> Blob | None:
        """The stimulus of a feature: its blob nearest the image centres (what a tracker keeps)."""
        blobs = state.blobs.get(feature, ())
        if not blobs:
            return None
        u0 = state.stereo.u0
        return min(blobs, key=lambda b: float(np.linalg.norm(b.u - u0)))

    def reach_target(self, state: DexterState) -> Array | None:
        """The triangulated location of the reach feature's stimulus, clipped to the arm's workspace."""
        blob = self.select_blob(state, self.law_settings.reach_feature)
        if blob is None:
            return None
        return self.clip_to_workspace(state.stereo.triangulate(blob.u))

    def clip_to_workspace(self, x: Array) -> Array:
        """``x``, or its projection onto the sphere the arm reaches around its shoulder."""
        *shoulder, radius = self.law_settings.workspace
        d = x - np.asarray(shoulder)
        dist = float(np.linalg.norm(d))
        return np.asarray(shoulder) + d * (radius / dist) if dist > radius else x

    def grasped_body(self, state: DexterState) -> int | None:
        """The body both fingertips press on with at least ``contact_force`` (None: no grasp)."""
        thr = self.law_settings.contact_force
        if np.any(state.fingertip_forces < thr):
            return None
        common = state.finger_contact_bodies[0] & state.finger_contact_bodies[1]
        return min(common) if common else None

    def held_point(self, state: DexterState, feature: str) -> Array | None:
        """Triangulated location of a held object carrying ``feature`` (None: nothing held or seen)."""
        uid = self.grasped_body(state)
        if uid is None or uid != state.ball_uid:
            return None
        for blob in state.blobs.get(feature, ()):
            if blob.entity == "ball":
                return state.stereo.triangulate(blob.u)
        return None


def settings_path(robot_dir: Path) -> Path:
    return robot_dir / "robot.yaml"
