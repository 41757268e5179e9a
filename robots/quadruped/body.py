"""The quadruped's body (Huber & Grupen's "Thing"): its settings, legs, kinematics and stance rules.

Everything quadruped-specific besides the two laws (:mod:`.laws`) lives here and in ``robot.yaml``'s
``settings:``: the legs (resources with joints and a foot link), their analytic kinematics from the
URDF, the stance numbers, the foothold search, stance compliance and the fall rule.  The laws read
this body; nothing here knows a law.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from itertools import combinations
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from dedsctl.control.geometry import triangle_margin
from dedsctl.control.kinematics import LegModel, LegSet
from dedsctl.control.law import Body, Command, Law
from dedsctl.control.potentials import (
    ConditioningPotential,
    conditioning_value,
)
from dedsctl.control.world import Configuration, WorldState

Array = NDArray[np.float64]


#: the law kind whose predicates the diagnostics report support margins for (registered in laws.py)
TRIPOD_CONTACT = "tripod_contact"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class InitialStance(_Strict):
    """Where a reset puts the feet: on a circle round each hip, turned by ``yaw_offsets``."""

    yaw_offsets: list[float] = Field(
        [0.55, -0.55, 0.0, 0.0],
        description="rad per leg: legs 0 and 1 turned towards each other so that "
        "tripods {1,2,3} and {0,2,3} are stable (state 11001)",
    )
    jitter: float = Field(0.03, ge=0, description="rad, uniform per leg, drawn from the reset seed")
    radius: float = Field(0.11, gt=0, description="m from the hip-yaw axis")


class Conditioning(_Strict):
    tol: float = Field(0.04, gt=0, description="rad: p5 holds if no body rotation by +-tol improves phi2")
    rate: float = Field(0.6, gt=0, description="rad/s: the fastest the body reference may turn")
    gain: float = Field(2.0, gt=0, description="rad/s per unit of dphi2/dpsi")
    delta: float = Field(0.01, gt=0, description="rad: finite-difference step of dphi2/dpsi")
    beta: float = Field(1.0, ge=0, description="weight of the joint-range factor in phi2")
    unreachable: float = Field(
        -1e3, description="phi2 of a leg whose foot anchor is out of reach (a penalty)"
    )
    guard_band: float = Field(
        0.004, ge=0, description="m above stability_margin at which the support guard stops the turn"
    )
    guard_lookahead: float = Field(
        0.1, ge=0, description="s: the guard extrapolates the support margin's fall this far ahead"
    )


class QuadrupedSettings(_Strict):
    """``settings:`` of robots/quadruped/robot.yaml (docs/robot.md explains each number)."""

    body_height: float = Field(0.12, gt=0, description="m, body frame above the ground when standing")
    foot_radius: float = Field(0.012, gt=0)
    foot_reach: tuple[float, float] = Field(
        (0.07, 0.165), description="m, foothold distance from the hip axis"
    )
    foothold_yaw_margin: float = Field(
        0.12, ge=0, description="rad kept from the hip-yaw limits by a foothold"
    )
    foothold_grid: tuple[int, int] = Field(
        (49, 10), description="hip-yaw x reach samples of the foothold search"
    )
    foot_spacing: float = Field(0.07, gt=0, description="m: a foothold keeps this far from the other feet")
    swing_clearance: float = Field(0.035, gt=0, description="m, foot lift during a swing")
    swing_speed: float = Field(0.30, gt=0, description="m/s along the swing path")
    press: float = Field(
        0.004, ge=0, description="m below the ground the swing path ends (so the foot loads)"
    )
    preload: float = Field(
        0.0005, ge=0, description="m the touched-down foot is held below its contact point"
    )
    retarget_footholds: bool = Field(True, description="re-evaluate the phi1 minimiser while the body turns")
    stability_margin: float = Field(0.012, description="m, COM-to-edge distance for a tripod predicate")
    contact_force: float = Field(0.3, ge=0, description="N of normal force for a foot to count as in contact")
    contact_gap: float = Field(0.0015, ge=0, description="m: a foot this close to the ground is in contact")
    seek_rate: float = Field(0.01, ge=0, description="m/s: stance compliance lowers an unloaded planted foot")
    max_seek: float = Field(0.008, ge=0, description="m: compliance offsets stay within this")
    fall_tilt: float = Field(0.3, gt=0, description="rad of body tilt that counts as a fall")
    initial_stance: InitialStance = Field(default_factory=InitialStance)
    conditioning: Conditioning = Field(default_factory=Conditioning)


def rotz(psi: float) -> Array:
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass
class QuadrupedCommand(Command):
    """References the laws share: the body pose they agree on, compliance offsets, swinging legs."""

    body_pos: Array = field(default_factory=lambda: np.zeros(3))
    yaw_ref: float = 0.0
    dz: Array = field(default_factory=lambda: np.zeros(0))  # per leg: stance-compliance height offset (m)
    swinging: set[int] = field(default_factory=set)  # legs whose feet are in the air by command
    _rot: tuple[float, Array] | None = field(default=None, repr=False, compare=False)

    def body_ref(self) -> tuple[Array, Array]:
        """The reference body position and rotation (the rotation cached per ``yaw_ref``: every law
        asks several times per control tick; do not edit it)."""
        if self._rot is None or self._rot[0] != self.yaw_ref:
            self._rot = (self.yaw_ref, rotz(self.yaw_ref))
        return self.body_pos, self._rot[1]


def leg_model(urdf: Any, joints: Sequence[str], foot: str) -> LegModel:
    """The analytic yaw-pitch-knee leg from the URDF's joint origins, axes and limits."""
    yaw_j, pitch_j, knee_j = (urdf.joints[n] for n in joints)
    foot_j = urdf.parent_joint(foot)
    if foot_j is None:
        raise ValueError(f"foot link {foot!r} has no parent joint")
    axes = [j.axis for j in (yaw_j, pitch_j, knee_j)]
    if axes != [(0.0, 0.0, 1.0), (0.0, -1.0, 0.0), (0.0, 1.0, 0.0)]:
        raise ValueError(f"leg {joints} is not a yaw-pitch-knee chain with axes z, -y, y (got {axes})")
    hyaw = yaw_j.rpy[2]
    return LegModel(
        yaw_j.xyz,
        math.atan2(math.sin(hyaw), math.cos(hyaw)),
        pitch_j.xyz[0],
        knee_j.xyz[0],
        foot_j.xyz[0],
        (yaw_j.lower, pitch_j.lower, knee_j.lower),
        (yaw_j.upper, pitch_j.upper, knee_j.upper),
    )


class QuadrupedBody(Body):
    """Legs are the resources with three joints and a ``foot`` link, in the description's order."""

    settings_model: ClassVar[type[BaseModel]] = QuadrupedSettings

    def __init__(self, description: Any) -> None:
        super().__init__(description)
        s: QuadrupedSettings = description.settings
        self.s = s
        self.leg_names = [r for r, b in description.resources.items() if "foot" in b.links]
        for r in self.leg_names:
            if len(description.resources[r].joints) != 3:
                raise ValueError(f"leg {r} must bind 3 joints (hip yaw, hip pitch, knee)")
        if len(s.initial_stance.yaw_offsets) != len(self.leg_names):
            raise ValueError("settings.initial_stance.yaw_offsets needs one value per leg")
        self.leg_of = {r: i for i, r in enumerate(self.leg_names)}
        self.legs = [
            leg_model(
                description.urdf, description.resources[r].joints, description.resources[r].links["foot"]
            )
            for r in self.leg_names
        ]
        self.slices = [slice(self.columns[r][0], self.columns[r][-1] + 1) for r in self.leg_names]
        self.feet = [self.link_index[r]["foot"] for r in self.leg_names]
        self.phi2 = [
            ConditioningPotential(m.jacobian, m.lower, m.upper, beta=s.conditioning.beta) for m in self.legs
        ]
        self.legset = LegSet(self.legs)  # all legs' kinematics in one numpy pass (per-tick code)
        self.all_legs = tuple(range(len(self.legs)))
        n = len(self.legs)
        self._leg_columns = np.array([list(range(sl.start, sl.stop)) for sl in self.slices])  # (N, 3)
        # where the N 3x3 leg blocks go in the (3N, joints) Jacobian of all feet
        self._block_rows = np.repeat(np.arange(3 * n).reshape(n, 3, 1), 3, axis=2)
        self._block_cols = np.repeat(self._leg_columns[:, None, :], 3, axis=1)
        self._kinematics: tuple[bytes, Array, Array] = (b"", np.zeros((n, 3)), np.zeros((n, 3, 3)))
        self._foothold_grids: dict[int, tuple[Array, Array]] = {}
        self._contacts: tuple[WorldState | None, list[bool]] = (None, [])
        self._floats: tuple[WorldState | None, list[list[float]], list[float]] = (None, [], [])
        self.ground_z = s.foot_radius - s.body_height  # the ground in the body frame when standing
        self._beta, self._unreachable = s.conditioning.beta, s.conditioning.unreachable
        self._legs_of: dict[tuple[str, ...], list[int]] = {}
        phys = description.file.physics
        self.tick = phys.time_step * phys.control_every

    # -- measurements ----------------------------------------------------------------------
    def in_contact(self, state: WorldState) -> list[bool]:
        """Per leg: the foot carries ``contact_force`` *or* rests within ``contact_gap`` of the floor.

        The second clause is needed because four stiff legs on a plane are statically
        indeterminate: the load rocks between the diagonal pairs of feet on sub-millimetre
        deflections, so a planted foot of the unloaded pair reads zero force while resting
        0.1 mm above the floor.  A lifted foot is tens of millimetres up.
        """
        if self._contacts[0] is state:  # every predicate asks, once per snapshot is enough
            return self._contacts[1]
        s = self.s
        contact = [
            bool(
                state.link_forces[f] >= s.contact_force or state.links[f][2] - s.foot_radius <= s.contact_gap
            )
            for f in self.feet
        ]
        self._contacts = (state, contact)
        return contact

    def planted(self, legs: Sequence[int], state: WorldState) -> bool:
        contact = self.in_contact(state)
        return all(contact[i] for i in legs) and not state.other_contact

    def feet_measured(self, state: WorldState) -> tuple[list[list[float]], list[float]]:
        """The feet (one [x, y, z] per leg, world frame) and the COM of ``state`` as Python floats.

        The safety check, the support guard and the predicates ask for several support
        margins every control tick; converted once per snapshot, they cost no numpy calls.
        """
        if self._floats[0] is not state:
            links = state.links.tolist()
            self._floats = (state, [links[f] for f in self.feet], state.com.tolist())
        return self._floats[1], self._floats[2]

    def support_margin(self, legs: Sequence[int], state: WorldState) -> float:
        """The COM projection's signed distance to the edges of the feet's triangle (m, > 0 inside)."""
        feet, com = self.feet_measured(state)
        return triangle_margin(com, [feet[i] for i in legs])

    def stable_tripods(self, legs: Sequence[int], state: WorldState) -> list[tuple[int, ...]]:
        """The tripods of ``legs`` that are stable now: planted, COM inside by ``stability_margin``."""
        return [
            t
            for t in combinations(sorted(legs), 3)
            if self.planted(t, state) and self.support_margin(t, state) >= self.s.stability_margin
        ]

    def legs_of(self, resources: tuple[str, ...]) -> list[int]:
        """The legs among ``resources`` (cached: every predicate asks every control tick; do not edit)."""
        legs = self._legs_of.get(resources)
        if legs is None:
            legs = self._legs_of[resources] = [self.leg_of[r] for r in resources if r in self.leg_of]
        return legs

    def phi2_at(self, i: int, q: Sequence[float]) -> float:
        """phi2 of leg i at joint angles ``q`` (floats; no IK)."""
        leg = self.legs[i]
        return conditioning_value(leg.manipulability(q[1], q[2]), q, leg.lower, leg.upper, self._beta)

    def leg_value(self, i: int, x: float, y: float, z: float) -> float:
        """phi2 of leg i with its foot at (x, y, z) in the body frame (the penalty if out of reach)."""
        leg = self.legs[i]
        q1, q2, q3, ok = leg.ik_floats(x, y, z)
        if not ok:
            return self._unreachable
        return conditioning_value(leg.manipulability(q2, q3), (q1, q2, q3), leg.lower, leg.upper, self._beta)

    def phi2_sums(
        self,
        legs: Sequence[int],
        rel_w: Sequence[Sequence[float]],
        psis: Sequence[float],
        z: float | None = None,
    ) -> list[float]:
        """Per body yaw in ``psis``: the sum over ``legs`` of phi2 with each foot at ``rel_w`` (world
        offsets from the body, one row per leg) seen from the body turned to that yaw; ``z``
        overrides the feet's body-frame height.  The legs are summed in order, on floats."""
        out = []
        for psi in psis:
            c, s = math.cos(psi), math.sin(psi)
            total = 0.0
            for i, (x, y, h) in zip(legs, rel_w, strict=True):  # rot(psi).T @ offset
                total += self.leg_value(i, c * x + s * y, c * y - s * x, h if z is None else z)
            out.append(total)
        return out

    def at_references(self, q_ref: Array) -> tuple[Array, Array]:
        """Every foot (N, 3, body frame) and its 3x3 Jacobian (N, 3, 3) at the references ``q_ref``.

        Every law of a composite asks at the same references within a control tick (the
        contact law for its leg and its foothold search for every foot, conditioning for all
        legs): one numpy pass per tick, cached by the references' value (``regulate`` edits
        them in place).  The arrays are shared: read them, do not write them.
        """
        key = q_ref.tobytes()
        if key != self._kinematics[0]:
            q = q_ref[self._leg_columns]
            self._kinematics = (key, self.legset.fk(self.all_legs, q), self.legset.jacobian(self.all_legs, q))
        return self._kinematics[1], self._kinematics[2]

    def foot_ref(self, i: int, cmd: Command) -> Array:
        return self.at_references(cmd.q_ref)[0][i].copy()

    def feet_ref(self, cmd: Command) -> Array:
        """Every foot at the references (one row per leg, the numbers of :meth:`foot_ref`)."""
        return self.at_references(cmd.q_ref)[0]

    def foothold_candidates(self, i: int) -> tuple[Array, Array]:
        """The body-frame grid (x, y) of leg i's foothold search: hip yaw within its limits less
        ``foothold_yaw_margin`` by reach over ``foot_reach``; fixed by the settings, so built once."""
        grid = self._foothold_grids.get(i)
        if grid is None:
            s, model = self.s, self.legs[i]
            lo, hi = model.lower[0] + s.foothold_yaw_margin, model.upper[0] - s.foothold_yaw_margin
            yaws, reach = np.meshgrid(
                np.linspace(lo, hi, s.foothold_grid[0]),
                np.linspace(*s.foot_reach, s.foothold_grid[1]),
                indexing="ij",
            )
            grid = (  # flat: the search takes the arg-min over all samples
                (model.hip[0] + reach * np.cos(model.angle + yaws)).ravel(),
                (model.hip[1] + reach * np.sin(model.angle + yaws)).ravel(),
            )
            self._foothold_grids[i] = grid
        return grid

    def leg_jacobian(self, i: int, cmd: Command) -> Array:
        jac = np.zeros((3, len(self.joints)))
        jac[:, self.slices[i]] = self.at_references(cmd.q_ref)[1][i]
        return jac

    def legs_q(self, q: Array) -> Array:
        """The joint vector as one (hip yaw, hip pitch, knee) row per leg."""
        return q[self._leg_columns]

    def feet_jacobian(self, cmd: Command) -> Array:
        """Every foot's Jacobian rows (leg by leg) over all joints at the references."""
        jac = np.zeros((3 * len(self.legs), len(self.joints)))
        jac[self._block_rows, self._block_cols] = self.at_references(cmd.q_ref)[1]
        return jac

    # -- Body ------------------------------------------------------------------------------
    def initial_configuration(self, rng: np.random.Generator) -> Configuration:
        st = self.s.initial_stance
        offsets = np.asarray(st.yaw_offsets) + rng.uniform(-st.jitter, st.jitter, len(self.legs))
        q = np.zeros(len(self.joints))
        for i, leg in enumerate(self.legs):
            a = leg.angle + offsets[i]
            foot = np.array(
                [leg.hip[0] + st.radius * math.cos(a), leg.hip[1] + st.radius * math.sin(a), self.ground_z]
            )
            q[self.slices[i]] = leg.ik(foot)[0]
        return Configuration(np.array([0.0, 0.0, self.s.body_height]), 0.0, q)

    def new_command(self, configuration: Configuration) -> QuadrupedCommand:
        return QuadrupedCommand(
            q_ref=configuration.q.copy(),
            body_pos=np.asarray(configuration.base_pos).copy(),
            yaw_ref=configuration.base_yaw,
            dz=np.zeros(len(self.legs)),
        )

    def regulate(self, state: WorldState, command: Command, laws: Sequence[Law]) -> None:
        """Stance compliance for four planted feet: shift load along the twist mode.

        Four stiff position-servoed legs on a plane are statically indeterminate in one
        mode, the *twist* that loads one diagonal pair of feet and unloads the other; a
        millimetre of sag leaves a foot hanging.  When no foot swings and the least loaded
        one carries less than twice ``contact_force``, its diagonal pair is lowered and the
        other raised by ``seek_rate`` (mean height unchanged, offsets within ``max_seek``).
        The offsets are part of the legs' references; a leg whose joints a law's task
        covers is moved by that law (which reads ``dz``), any other leg here.
        """
        cmd: QuadrupedCommand = command  # type: ignore[assignment]
        if cmd.swinging:
            return
        s = self.s
        forces = state.link_forces[self.feet]
        i = int(np.argmin(forces))
        if forces[i] >= 2 * s.contact_force:
            return
        step = s.seek_rate * self.tick
        sign = np.array([1.0 if (k - i) % 2 == 0 else -1.0 for k in range(len(self.legs))])
        new = np.clip(cmd.dz - 0.5 * step * sign, -s.max_seek, s.max_seek)
        delta = new - cmd.dz
        cmd.dz = new
        covered = {c for law in laws for c in law.columns}
        feet = self.at_references(cmd.q_ref)[0].tolist()  # before any leg below is moved
        for k, sl in enumerate(self.slices):
            if delta[k] != 0.0 and sl.start not in covered:
                x, y, z = feet[k]
                *q, ok = self.legs[k].ik_floats(x, y, z + float(delta[k]))
                if ok:
                    cmd.q_ref[sl] = q

    def fell(self, state: WorldState) -> bool:
        """Body tilt above ``fall_tilt`` or any non-foot link on the ground -- never from predicates."""
        return state.tilt > self.s.fall_tilt or state.other_contact

    def diagnostics(
        self, predicates: Mapping[str, tuple[str, tuple[str, ...]]], state: WorldState
    ) -> dict[str, Any]:
        margins = {}
        for name, (law, inputs) in predicates.items():
            if self.law_kinds.get(law) == TRIPOD_CONTACT:
                margins[name] = round(
                    triangle_margin(state.com, [state.links[self.feet[i]] for i in self.legs_of(inputs)]), 4
                )
        return {"margins": margins, "contacts": self.in_contact(state)}
