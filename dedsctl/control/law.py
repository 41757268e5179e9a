"""Laws as control-basis objects c(phi, sigma, tau), the robot body that binds them, the registry.

The contract a robot implements (docs/architecture.md, "The law/world contract"):

* a :class:`Law` subclass per law *kind* (``tripod_contact``, ``yaw_conditioning``,
  ``saccade``, ...), registered with :func:`register_law`.  An instance is one controller
  of a composite: the law's potential phi (an object of :mod:`dedsctl.control.potentials`)
  bound to its input resources sigma (the feedback signal) and output resources tau (the
  motor variables it may move).  Every control tick it contributes one
  :class:`~dedsctl.control.controller.TaskTerm` -- a Jacobian over *all* joints of the
  robot and the task increment that descends phi -- and it reports phi measured from
  the world, which feeds the convergence monitor it owns.  A law never sees a backend:
  it receives the measured :class:`~dedsctl.control.world.WorldState` and the
  :class:`Command` (references the runtime is sending), explicitly, on every call.
* a class method :meth:`Law.observe` that computes the law's *predicate* for an input
  binding from a world state -- a four-valued
  :class:`~dedsctl.control.predicates.PredicateValue` (``X``, ``-``, ``0``, ``1``), with no
  dependence on the output resources (the paper's wildcard).
* a :class:`Body` subclass: the robot's kinematic model and everything else the runtime
  needs that is not a law -- the joints and links it tracks, its initial posture, its
  command state, low-level regulation between ticks (e.g. stance compliance), and what
  counts as a fall.

The runtime (:mod:`dedsctl.control.runtime`) composes the terms of a composite by
nullspace projection, primary first, until the primary's convergence event or a timeout.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, TypeVar

import numpy as np
from numpy.typing import NDArray

from dedsctl.control.controller import TaskTerm
from dedsctl.control.predicates import ConvergenceMonitor, PredicateValue
from dedsctl.control.world import Configuration, WorldState

if TYPE_CHECKING:
    from dedsctl.control.runtime import ExecutionSettings

Array = NDArray[np.float64]


@dataclass
class Command:
    """What the runtime is commanding: the joint position references, and anything a robot adds.

    A robot's body subclasses this to hold its own reference state (a body pose the
    laws agree on, which resources are in motion, compliance offsets); laws of that
    robot read and write those fields -- the one place they share state, and explicit.
    """

    q_ref: Array


class BoundController(Protocol):
    """What the runtime reads of a synthesis controller: its law, resources and printed name."""

    @property
    def law(self) -> str: ...
    @property
    def input(self) -> tuple[str, ...]: ...
    @property
    def output(self) -> tuple[str, ...]: ...
    @property
    def name(self) -> str: ...


@dataclass(frozen=True)
class Binding:
    """A controller's resources: ``law`` (the spec's law name) on ``inputs`` moving ``outputs``."""

    law: str
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    name: str = ""

    @classmethod
    def of(cls, controller: BoundController) -> Binding:
        """From a synthesis controller (the runtime never imports synthesis: it reads this protocol)."""
        return cls(
            str(controller.law),
            tuple(str(r) for r in controller.input),
            tuple(str(r) for r in controller.output),
            str(controller.name),
        )


class Law(ABC):
    """One controller c(phi, sigma, tau) inside one execution.

    Subclasses set ``kind`` and ``potential`` and implement :meth:`term`,
    :meth:`measured_potential` and the class method :meth:`observe`.  ``columns`` are
    the joint-space columns (tau) the law's Jacobian may have non-zero entries in;
    ``engaged`` is set by the runtime at activation: False when the superiors of the
    composite leave this law no freedom (its task is then projected away entirely,
    e.g. a swing subordinate to a full-rank posture task), so the law must not act as
    if it moved anything.
    """

    kind: ClassVar[str] = ""
    potential: Any = None  # the phi of this law (a potential object of dedsctl.control.potentials)

    def __init__(self, body: Body, binding: Binding, execution: ExecutionSettings) -> None:
        self.body = body
        self.binding = binding
        self.columns: tuple[int, ...] = ()
        self.engaged = True
        self.monitor = ConvergenceMonitor(
            execution.conv_eps,
            execution.conv_window,
            min_time=execution.min_time,
            relative=execution.conv_relative,
        )

    # -- lifecycle ------------------------------------------------------------------------
    def activate(self, state: WorldState, command: Command) -> None:  # noqa: B027 - optional hook
        """Called once when the composite starts (after ``engaged`` is known)."""

    def deactivate(self, state: WorldState, command: Command) -> None:  # noqa: B027 - optional hook
        """Called once when the composite ends (before settling), with the state its last terms were
        computed from (the snapshot before the final tick): the measurement the last command answered."""

    @abstractmethod
    def jacobian(self, state: WorldState, command: Command) -> Array:
        """d sigma / d tau over all joints at the current references (for the freedom test)."""

    @abstractmethod
    def term(self, state: WorldState, command: Command, dt: float) -> TaskTerm:
        """This tick's task: Jacobian rows over all joints and the desired task increment."""

    @abstractmethod
    def measured_potential(self, state: WorldState, command: Command) -> float | None:
        """phi computed from the *measured* state; None: the feedback signal has no reference."""

    def converged(self, t: float, state: WorldState, command: Command) -> PredicateValue:
        """Feed the monitor with phi measured now (``t`` s after activation); its predicate."""
        self.monitor.add(t, self.measured_potential(state, command))
        return self.monitor.predicate()

    # -- the law's predicate, observed from the world -------------------------------------
    @classmethod
    @abstractmethod
    def observe(cls, body: Body, inputs: tuple[str, ...], state: WorldState) -> PredicateValue:
        """p(inputs) of this law from the simulated state (independent of output resources)."""

    @classmethod
    def check_binding(cls, body: Body, binding: Binding) -> str | None:
        """Why ``binding`` cannot be run by this law on ``body`` (None: it can)."""
        del body, binding
        return None


L = TypeVar("L", bound=type[Law])
_REGISTRY: dict[str, type[Law]] = {}


def register_law(kind: str) -> Callable[[L], L]:
    """Class decorator: make ``cls`` the implementation of law kind ``kind``."""

    def deco(cls: L) -> L:
        old = _REGISTRY.get(kind)
        if old is not None and (old.__module__, old.__qualname__) != (cls.__module__, cls.__qualname__):
            raise ValueError(f"law kind {kind!r} is already implemented by {old.__qualname__}")
        cls.kind = kind
        _REGISTRY[kind] = cls
        return cls

    return deco


def law_class(kind: str) -> type[Law] | None:
    """The registered implementation of ``kind`` (None if nothing registered it)."""
    return _REGISTRY.get(kind)


def law_kinds() -> list[str]:
    return sorted(_REGISTRY)


class Body(ABC):
    """The robot as the runtime needs it, apart from its laws (subclassed by each robot).

    Built from the robot description: ``joints`` are the actuated joints in joint-space
    order (every ``q`` and ``q_ref``: the resources' joints, resource by resource),
    ``links`` the links the world tracks (``WorldState.links`` rows: the resources' named
    links), ``lower``/``upper`` the joint limits references are clipped to,
    ``columns[resource]`` the joint-space columns of a resource's joints,
    ``link_index[resource][role]`` the row of a resource's link (``"foot"``, ``"hand"``),
    and ``law_kinds`` the spec's law names -> registered kinds.
    """

    def __init__(self, description: Any) -> None:
        self.description = description
        joints: list[str] = []
        links: list[str] = []
        self.columns: dict[str, tuple[int, ...]] = {}
        self.link_index: dict[str, dict[str, int]] = {}
        for name, res in description.resources.items():
            self.columns[name] = tuple(range(len(joints), len(joints) + len(res.joints)))
            joints += res.joints
            self.link_index[name] = {}
            for role, link in res.links.items():
                self.link_index[name][role] = len(links)
                links.append(link)
        self.joints = tuple(joints)
        self.links = tuple(links)
        self.lower = np.array([description.joint_limits[j][0] for j in joints], dtype=float)
        self.upper = np.array([description.joint_limits[j][1] for j in joints], dtype=float)
        self.law_kinds = {law: b.kind for law, b in description.laws.items()}

    # -- laws -----------------------------------------------------------------------------
    def law_for(self, law: str) -> type[Law]:
        kind = self.law_kinds.get(law)
        cls = law_class(kind) if kind is not None else None
        if cls is None:
            raise KeyError(law)
        return cls

    def bind(self, controller: Any, execution: ExecutionSettings) -> Law:
        """The law instance running ``controller`` (a synthesis controller) on this body."""
        binding = Binding.of(controller)
        return self.law_for(binding.law)(self, binding, execution)

    def observe(
        self, predicates: Sequence[tuple[str, tuple[str, ...]]], state: WorldState
    ) -> list[PredicateValue]:
        """Every predicate (law, inputs) of the spec, from one world state."""
        return [self.law_for(law).observe(self, inputs, state) for law, inputs in predicates]

    # -- the robot's own behaviour --------------------------------------------------------
    @abstractmethod
    def initial_configuration(self, rng: np.random.Generator) -> Configuration:
        """The posture a reset puts the robot in (randomised by ``rng``)."""

    @abstractmethod
    def new_command(self, configuration: Configuration) -> Command:
        """The command state holding ``configuration`` (after a reset)."""

    def regulate(self, state: WorldState, command: Command, laws: Sequence[Law]) -> None:  # noqa: B027
        """Low-level regulation after composition, before the references go out (default: none)."""

    @abstractmethod
    def fell(self, state: WorldState) -> bool:
        """Whether the robot has fallen, from the measured pose and contacts alone."""

    def diagnostics(
        self, predicates: Mapping[str, tuple[str, tuple[str, ...]]], state: WorldState
    ) -> dict[str, Any]:
        """Robot-specific measurements reported with each step (JSON-serialisable)."""
        del predicates, state
        return {}
