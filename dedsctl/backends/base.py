"""The small protocol every backend implements.

A backend owns a world with one robot whose resources are bound to the spec's
resources.  It executes one *action* (a composite controller c1 ◁ c2 ◁ … from the
synthesis layer) until the primary controller's convergence event or a timeout, and
reports the predicate state it then *observes* -- computed from the simulated state,
never from the controller's intentions -- together with the measured body pose.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

if TYPE_CHECKING:  # the protocol names synthesis types; it never imports a simulator
    from dedsctl.synthesis.controllers import Composite


@dataclass(frozen=True)
class Observation:
    """What the backend measures at one instant."""

    state: str  # predicate vector, e.g. "10001" (first character = first predicate)
    yaw: float  # body yaw (rad), unwrapped, counter-clockwise positive
    body_height: float  # COM height above the ground (m)
    tilt: float  # angle between body up-axis and world up (rad)


@dataclass(frozen=True)
class StepResult:
    """One executed action: the transition (state, action, next_state) and its measurements."""

    state: str
    action: str
    next_state: str
    yaw_change: float
    body_height: float
    tilt: float
    converged: bool
    sim_steps: int
    wall_time: float
    diagnostics: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@runtime_checkable
class Backend(Protocol):
    """A robot (simulated or real) that executes composites and reports predicate states."""

    predicates: tuple[str, ...]

    def reset(self, seed: int | None = None) -> Observation:
        """Put the robot in its initial stable configuration and observe it."""
        ...

    def observe(self) -> Observation:
        """Measure the current predicate state and body pose."""
        ...

    def execute(self, composite: Composite) -> StepResult:
        """Run ``composite`` until its convergence event or a timeout; observe the outcome."""
        ...

    def close(self) -> None:
        """Release the simulator or hardware connection."""
        ...
