"""The quadruped's body and control laws (Huber & Grupen's "Thing"), on the control-basis contract.

Loaded by ``robot.yaml`` (``module: quadruped.py``).  Everything quadruped-specific lives
here and in ``robot.yaml``'s ``settings:``: the legs (resources with joints and a foot
link), their analytic kinematics from the URDF, the stance numbers, the foothold search,
stance compliance, the fall rule, and the two laws:

``tripod_contact`` -- phi1 on tripod t moving leg x.  At activation the foothold of leg x
is the reachable point minimising the support-moment potential
``|centroid(f_a, f_b, f_x) - com|^2`` (a dense local search over hip yaw and reach; the
paper allows a local approximation of the contact controller).  The foot follows the
harmonic path phi0 (lift, carry, lower), pressed ``press`` m into the ground; the descent
is a guarded move that stops at the first measured contact.  Task: the foot position in
the body frame (3 rows), as the quadratic potential of the position error.  Convergence
potential: the squared remaining path length of the *measured* foot.  Predicate: the
three feet planted, nothing else on the ground, the COM inside their triangle by
``stability_margin``.

``yaw_conditioning`` -- phi2.  Gradient ascent of the legs' conditioning over the body
reference yaw with the planted feet held at their world anchors; task: every foot in the
rotated body frame.  Convergence potential: minus phi2 of the measured joint angles.
Predicate: all its legs planted and no rotation of the body by ``+-tol`` improves phi2.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from itertools import combinations
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from dedsctl.control.controller import Controller, TaskTerm
from dedsctl.control.geometry import triangle_margin
from dedsctl.control.harmonic import HarmonicPath
from dedsctl.control.kinematics import LegModel, LegSet
from dedsctl.control.law import Binding, Body, Command, Law, register_law
from dedsctl.control.potentials import (
    ConditioningPotential,
    QuadraticPotential,
    SupportMomentPotential,
    conditioning_value,
)
from dedsctl.control.predicates import PredicateValue
from dedsctl.control.world import Configuration, WorldState

Array = NDArray[np.float64]
_PATH = HarmonicPath()
_QUADRATIC = QuadraticPotential()
_ONE, _ZERO = PredicateValue.CONVERGED, PredicateValue.DESCENDING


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
            if self.law_kinds.get(law) == TripodContact.kind:
                margins[name] = round(
                    triangle_margin(state.com, [state.links[self.feet[i]] for i in self.legs_of(inputs)]), 4
                )
        return {"margins": margins, "contacts": self.in_contact(state)}


@register_law("tripod_contact")
class TripodContact(Law):
    potential = SupportMomentPotential()

    def __init__(self, body: QuadrupedBody, binding: Binding, execution: Any) -> None:
        super().__init__(body, binding, execution)
        self.b = body
        self.tripod = tuple(body.leg_of[r] for r in binding.inputs)
        self.leg = body.leg_of[binding.outputs[0]]
        self.sl = body.slices[self.leg]
        self.columns = tuple(range(self.sl.start, self.sl.stop))
        self._other_legs = [j for j in range(len(body.legs)) if j != self.leg]
        self._press = np.array([0.0, 0.0, body.s.press])
        self._goal = np.zeros(3)
        self.controller = Controller(
            sigma_of=lambda q: self.b.at_references(q)[0][self.leg] - self._goal,
            jacobian_of=lambda q: self._jac,
            phi=_QUADRATIC.value,
            grad_phi=_QUADRATIC.gradient,
            gain=0.5,  # descends sigma^T sigma to its minimum in one step: dsigma = -sigma
        )

    @classmethod
    def check_binding(cls, body: Body, binding: Binding) -> str | None:
        legs = body.legs_of(binding.inputs)  # type: ignore[attr-defined]
        if (
            len(legs) != 3
            or len(binding.inputs) != 3
            or len(binding.outputs) != 1
            or binding.outputs[0] not in binding.inputs
        ):
            return "contact needs 3 input legs and one output leg among them"
        return None

    def jacobian(self, state: WorldState, command: Command) -> Array:
        return self.b.leg_jacobian(self.leg, command)

    # -- activation: foothold search and the harmonic swing path ---------------------------
    def foothold(self, state: WorldState, cmd: QuadrupedCommand) -> Array:
        """The reachable foothold (body frame) minimising phi1; a dense local search."""
        b, s = self.b, self.b.s
        feet_b = b.feet_ref(cmd)
        others = [feet_b[i] for i in self.tripod if i != self.leg]
        px, py = b.foothold_candidates(self.leg)
        phi = self.potential.over_candidates(state.to_base(state.com), others, px, py)
        # keep clear of the other feet (legs do not self-collide): all of them in one pass
        rest = feet_b[self._other_legs]
        near = (np.hypot(px - rest[:, 0:1], py - rest[:, 1:2]) < s.foot_spacing).any(axis=0)
        k = int(np.argmin(np.where(near, np.inf, phi)))
        return np.array([px[k], py[k], b.ground_z])

    def activate(self, state: WorldState, command: Command) -> None:
        cmd: QuadrupedCommand = command  # type: ignore[assignment]
        if self.engaged:
            cmd.swinging.add(self.leg)
        self.target_b = self.foothold(state, cmd)
        pos, rot = cmd.body_ref()
        self.start_w = pos + rot @ self.b.foot_ref(self.leg, cmd)
        self.s_ref = 0.0
        self.touched = False
        cmd.dz[self.leg] = 0.0
        # the final descent: from the last waypoint at full clearance on, a contact ends the swing
        high = np.nonzero(_PATH.waypoints[:, 1] >= _PATH.waypoints[:, 1].max() - 1e-9)[0]
        self._k_descent = int(high[-1])
        self._plan(cmd)

    def deactivate(self, command: Command) -> None:
        command.swinging.discard(self.leg)  # type: ignore[attr-defined]

    def _plan(self, cmd: QuadrupedCommand) -> None:
        """The harmonic swing path from the lift-off point to the current foothold (world frame)."""
        pos, rot = cmd.body_ref()
        self._planned_yaw = cmd.yaw_ref
        goal_w = pos + rot @ (self.target_b - self._press)
        self.path_w, self.arclen = _PATH.scaled_with_length(self.start_w, goal_w, self.b.s.swing_clearance)
        self._arclen = self.arclen.tolist()  # the per-tick path point looks its segment up on floats
        self.s_descent = self._arclen[self._k_descent]

    def _retarget(self, state: WorldState, cmd: QuadrupedCommand) -> None:
        """Closed-loop phi1: the foothold re-evaluated in the body frame as it is *now*.

        While the foot is carried (before the final descent) the body may turn under it,
        which moves the reachable set; the progress along the re-planned path is kept as a
        fraction of its length.
        """
        target_b = self.foothold(state, cmd)
        if cmd.yaw_ref == self._planned_yaw and np.array_equal(target_b, self.target_b):
            return  # the same foothold seen from the same body reference: the same path
        frac = self.s_ref / self.arclen[-1] if self.arclen[-1] > 0 else 0.0
        self.target_b = target_b
        self._plan(cmd)
        self.s_ref = frac * self.arclen[-1]

    def _path_point(self, s: float) -> Array:
        """The path at arc length ``s``: linear between waypoints (``np.interp`` per coordinate)."""
        arclen = self._arclen
        s = min(max(s, 0.0), arclen[-1])
        k = bisect_right(arclen, s) - 1
        if k >= len(arclen) - 1:
            return self.path_w[-1].copy()
        a, b = self.path_w[k], self.path_w[k + 1]
        return a + (b - a) * ((s - arclen[k]) / (arclen[k + 1] - arclen[k]))

    def term(self, state: WorldState, command: Command, dt: float) -> TaskTerm:
        cmd: QuadrupedCommand = command  # type: ignore[assignment]
        b = self.b
        if not self.touched:
            if self.s_ref > self.s_descent and b.in_contact(state)[self.leg]:
                # guarded move: stop at the first contact, at the *measured* foot position
                # (the reference leads the lagging foot) plus a small preload
                self.touched = True
                self.touch_b = state.link_in_base(b.feet[self.leg]) - np.array([0.0, 0.0, b.s.preload])
                cmd.dz[self.leg] = 0.0
                cmd.swinging.discard(self.leg)
            else:
                if b.s.retarget_footholds and self.s_ref < self.s_descent:
                    self._retarget(state, cmd)
                self.s_ref = min(self.s_ref + b.s.swing_speed * dt, self._arclen[-1])
        if self.touched:
            self._goal = self.touch_b + np.array([0.0, 0.0, cmd.dz[self.leg]])
        else:
            pos, rot = cmd.body_ref()
            self._goal = rot.T @ (self._path_point(self.s_ref) - pos)
        self._jac = self.jacobian(state, cmd)
        return self.controller.term(cmd.q_ref)

    def measured_potential(self, state: WorldState, command: Command) -> float:
        """The quadratic potential of the *measured* foot's remaining swing length."""
        if self.touched:  # the guarded move has ended the swing: no path left
            return _QUADRATIC.value([0.0])
        pos, rot = command.body_ref()  # type: ignore[attr-defined]
        foot_w = pos + rot @ state.link_in_base(self.b.feet[self.leg])
        off = self.path_w - foot_w
        d2 = (off * off).sum(axis=1)  # squared distance to each waypoint (the norm's own terms)
        k = int(np.argmin(d2))
        remaining = self._arclen[-1] - self._arclen[k] + math.sqrt(d2[k])
        return remaining * remaining  # the quadratic potential of [remaining]

    @classmethod
    def observe(cls, body: Body, inputs: tuple[str, ...], state: WorldState) -> PredicateValue:
        b: QuadrupedBody = body  # type: ignore[assignment]
        legs = b.legs_of(inputs)
        if not b.planted(legs, state):
            return _ZERO
        return _ONE if b.support_margin(legs, state) >= b.s.stability_margin else _ZERO


@register_law("yaw_conditioning")
class YawConditioning(Law):
    def __init__(self, body: QuadrupedBody, binding: Binding, execution: Any) -> None:
        super().__init__(body, binding, execution)
        self.b = body
        self.potential = body.phi2
        self.columns = tuple(range(len(body.joints)))
        self.c = body.s.conditioning
        self.controller = Controller(
            sigma_of=lambda q: self._feet(q) - self._goal,
            jacobian_of=lambda q: self._jac,
            phi=_QUADRATIC.value,
            grad_phi=_QUADRATIC.gradient,
            gain=0.5,
        )

    def _feet(self, q: Array) -> Array:
        return self.b.at_references(q)[0].ravel()

    def jacobian(self, state: WorldState, command: Command) -> Array:
        return self.b.feet_jacobian(command)

    def activate(self, state: WorldState, command: Command) -> None:
        cmd: QuadrupedCommand = command  # type: ignore[assignment]
        pos, rot = cmd.body_ref()
        self.anchors_w = [pos + rot @ self.b.foot_ref(i, cmd) for i in range(len(self.b.legs))]
        self._anchors = np.array(self.anchors_w)  # (N, 3)
        # the planted feet's world offsets from the body reference, as floats (phi2 per tick)
        self._offsets = (self._anchors - cmd.body_pos).tolist()
        self.dz0 = cmd.dz.copy()  # compliance offsets already contained in the anchors
        self._lift = np.zeros((len(self.b.legs), 3))  # the compliance change of each anchor (z)
        # the support guard: every tripod of the planted legs that is stable now must stay so
        # (conditioning changes no contact predicate in the DEDS model); a contact superior
        # has activated first, so its swinging leg is already excluded
        self.protected = self.b.stable_tripods(self.planted(cmd), state)
        self._protected_legs = sorted({i for t in self.protected for i in t})
        self.blocked = 0.0  # the yaw direction the guard has stopped (0: none yet)
        self._margins: list[float] = []  # the protected margin over the last guard_lookahead s
        self._last_step = 0.0

    def guard(self, state: WorldState, dt: float) -> None:
        """Stop turning in the direction that is taking a protected tripod away.

        A higher-priority constraint on the yaw step (conditioning is subject to the
        stance).  A protected tripod is lost in two ways, and each is caught before it
        happens: (1) its support margin -- the smallest margin m of the protected tripods,
        extrapolated ``guard_lookahead`` s ahead at its mean rate over the last
        ``guard_lookahead`` s, must stay ``guard_band`` above ``stability_margin`` while it
        falls; (2) its contacts -- an unloaded foot of a protected tripod (below
        ``contact_force``) must stay within half of ``contact_gap`` of the floor (the
        rotation redistributes the load of four stiff legs, and an unloaded foot can be
        lifted off).  Once either would not hold, the yaw reference moves no further in the
        direction of its last step for the rest of the activation.  The references then
        stand still (stance compliance re-seats an unloaded foot), phi2 measured goes flat
        and the law converges -- with p5 still 0 if phi2 was not at its maximum, an outcome
        the DEDS model has.  A margin that is low but not falling does not stop the turn.
        """
        if not self.protected or self.blocked != 0.0 or self._last_step == 0.0:
            return
        b, s = self.b, self.b.s
        m = min(b.support_margin(t, state) for t in self.protected)
        self._margins.append(m)
        del self._margins[: -max(1, int(round(self.c.guard_lookahead / dt))) - 1]
        fall = self._margins[0] - m  # over the last len(self._margins) - 1 ticks
        rate = fall / ((len(self._margins) - 1) * dt) if fall > 0.0 else 0.0
        limit = s.stability_margin + self.c.guard_band
        margin_going = fall > 0.0 and m - rate * self.c.guard_lookahead < limit
        feet = [b.feet[i] for i in self._protected_legs]
        lifting = any(
            state.link_forces[f] < s.contact_force and state.links[f][2] - s.foot_radius > 0.5 * s.contact_gap
            for f in feet
        )
        if margin_going or lifting:
            self.blocked = math.copysign(1.0, self._last_step)

    def planted(self, cmd: QuadrupedCommand) -> list[int]:
        return [i for i in range(len(self.b.legs)) if i not in cmd.swinging]

    def value_at(self, psi: float, cmd: QuadrupedCommand) -> float:
        """phi2 with the body reference rotated to ``psi`` and the planted feet at their anchors."""
        return self.values_at([psi], cmd)[0]

    def values_at(self, psis: Sequence[float], cmd: QuadrupedCommand) -> list[float]:
        """:meth:`value_at` for several yaws in one pass."""
        legs = self.planted(cmd)
        return self.b.phi2_sums(legs, [self._offsets[i] for i in legs], psis)

    def term(self, state: WorldState, command: Command, dt: float) -> TaskTerm:
        cmd: QuadrupedCommand = command  # type: ignore[assignment]
        d = self.c.delta
        up, down = self.values_at([cmd.yaw_ref + d, cmd.yaw_ref - d], cmd)
        g = (up - down) / (2 * d)
        self.guard(state, dt)
        step = min(max(self.c.gain * g * dt, -self.c.rate * dt), self.c.rate * dt)  # clipped to the rate
        if step * self.blocked > 0.0:
            step = 0.0
        cmd.yaw_ref += step
        self._last_step = step
        pos, rot = cmd.body_ref()
        # every anchor seen from the body reference (rot.T @ (a - pos), row by row), compliance added
        self._lift[:, 2] = cmd.dz - self.dz0
        self._goal = ((self._anchors - pos) @ rot + self._lift).ravel()
        self._jac = self.jacobian(state, cmd)
        return self.controller.term(cmd.q_ref)

    def measured_potential(self, state: WorldState, command: Command) -> float:
        cmd: QuadrupedCommand = command  # type: ignore[assignment]
        q = state.q.tolist()
        total = 0.0
        for i in self.planted(cmd):
            sl = self.b.slices[i]
            total += self.b.phi2_at(i, q[sl.start : sl.stop])
        return -total

    @classmethod
    def observe(cls, body: Body, inputs: tuple[str, ...], state: WorldState) -> PredicateValue:
        """A discrete local-maximum test of phi2 over the body yaw (the controller would have phidot ~ 0)."""
        b: QuadrupedBody = body  # type: ignore[assignment]
        legs = b.legs_of(inputs)
        if not b.planted(legs, state):
            return _ZERO
        yaw, tol = state.yaw, b.s.conditioning.tol
        feet, _ = b.feet_measured(state)
        bx, by, bz = state.base_pos.tolist()
        rel = [(feet[i][0] - bx, feet[i][1] - by, feet[i][2] - bz) for i in legs]
        # the body held level at the nominal height, turned by 0 and +-tol
        here, up, down = b.phi2_sums(legs, rel, [yaw + 0.0, yaw + tol, yaw + -tol], z=b.ground_z)
        return _ONE if here >= max(up, down) else _ZERO


BODY = QuadrupedBody
