"""What the runtime may ask of a simulated (or real) robot: the :class:`World` protocol.

The control-basis runtime never talks to a simulator directly.  It asks a world for a
:class:`WorldState` -- one immutable snapshot of everything measured at one instant --
sends joint references to the motor units, and advances time.  Laws and predicates read
only the snapshot, so they are the same functions of the same numbers whether the world
is PyBullet, another simulator or hardware, and a snapshot taken once per control tick
is all the simulator queries a tick costs.

A world is built for one robot: it is told the robot's actuated joints (the motor
variables tau, in the order of every joint-space vector) and the links whose poses and
ground contacts the robot's laws need (feet, hands, ...); it knows nothing else about
the robot -- no legs, no arms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class WorldState:
    """Everything measured at one instant (world frame, z up, SI units).

    ``links`` and ``link_forces`` are in the order of the world's tracked links;
    ``other_contact`` says whether any *untracked* part of the robot touches the ground
    (a body on the floor).  ``base_pos``/``base_rot`` are the pose of the base *link
    frame* (not its inertial frame).
    """

    time: float  # s of simulated time since the last reset
    q: Array  # measured joint positions, in the world's joint order
    base_pos: Array  # (3,)
    base_rot: Array  # (3, 3), columns = base axes in the world frame
    com: Array  # (3,) whole-robot centre of mass
    links: Array  # (k, 3) origins of the tracked links
    link_forces: Array  # (k,) normal force of the ground on each tracked link (N)
    other_contact: bool

    @property
    def yaw(self) -> float:
        """Heading of the base about the world vertical, in (-pi, pi]."""
        return math.atan2(self.base_rot[1, 0], self.base_rot[0, 0])

    @property
    def tilt(self) -> float:
        """Angle between the base's up axis and the world's up axis (rad)."""
        return float(math.acos(max(-1.0, min(1.0, self.base_rot[2, 2]))))

    def to_base(self, p_world: Array) -> Array:
        """A world point in the base link frame."""
        return self.base_rot.T @ (np.asarray(p_world, dtype=float) - self.base_pos)

    def link_in_base(self, k: int) -> Array:
        """Tracked link ``k`` in the base link frame."""
        return self.to_base(self.links[k])

    def fingerprint(self) -> tuple[float, ...]:
        """The measured numbers two runs of the same episode must agree on (equality checks of replays):
        the joints here; a robot with free objects adds theirs."""
        return tuple(float(v) for v in self.q)


@dataclass(frozen=True)
class Configuration:
    """A posture to reset to: base position, base heading and joint positions."""

    base_pos: Array
    base_yaw: float
    q: Array


@runtime_checkable
class World(Protocol):
    """A physical world holding one robot, as the runtime sees it.

    ``time_step`` is one physics step (s); the runtime applies references and reads a
    snapshot every ``control_every`` steps (one *control tick*).
    """

    time_step: float
    control_every: int

    def snapshot(self) -> WorldState:
        """Measure the robot now."""
        ...

    def apply_joint_references(self, q_ref: Array) -> None:
        """Send position references to the motor units (held until the next call)."""
        ...

    def step(self, n: int) -> None:
        """Advance the physics by ``n`` steps."""
        ...

    def at_rest(self) -> bool:
        """Whether held references would leave this world where it is: every body at rest and no other
        agent about to act.  A world that cannot tell answers False (its actions then run to their
        convergence event or timeout); the runtime ends an action early only on True."""
        ...

    def reset(self, configuration: Configuration) -> None:
        """Teleport the robot to ``configuration`` at rest (time restarts at 0)."""
        ...

    def close(self) -> None:
        """Release the simulator."""
        ...
