"""The execution loop: run one composite c_n ◁ … ◁ c_1 on a world until c_1 converges.

Per control tick: every law of the composite contributes its task term (Jacobian and
increment) computed from the last world snapshot; the terms are combined primary first
by nullspace projection (:func:`dedsctl.control.composition.prioritized_increment`,
eq. 2 n-fold); the joint references move by the result, clipped to the joint limits;
the body regulates (e.g. stance compliance); the references go to the motor units;
physics advances one tick; a new snapshot is taken, the observers see it, every
predicate of the spec is evaluated on it, and the primary's convergence monitor is fed
with its measured potential.  The loop ends at the primary's convergence event (its
predicate becomes ``1``) or at the timeout; then the references are held for a
settling period and the observed state is each predicate's majority over its last
window.  Nothing here knows a simulator or a robot: the world, the body and the laws
are given.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dedsctl.control.composition import prioritized_increment, subordinate_freedom
from dedsctl.control.law import Body, Command, Law
from dedsctl.control.predicates import PredicateValue
from dedsctl.control.world import World, WorldState

REST_STEP = 1e-6  # rad (m) per tick: references that move less are held (the quiescence test)

TickObserver = Callable[[WorldState], None]
"""Called with the world snapshot after every control tick (frame grabbers, loggers, tests)."""

# ties in the settling window resolve to the less asserted value: X < - < 0 < 1
_ORDER = {
    PredicateValue.UNKNOWN: 0,
    PredicateValue.NO_REFERENCE: 1,
    PredicateValue.DESCENDING: 2,
    PredicateValue.CONVERGED: 3,
}


@dataclass(frozen=True)
class ExecutionSettings:
    """How long and how precisely a composite runs (the robot description's ``execution:``)."""

    timeout: float = 2.5  # s of simulated time per action
    settle: float = 0.15  # s of holding after the convergence event before observing
    observe_window: float = 0.1  # s over which each predicate's majority is taken
    conv_window: float = 0.12  # s window of the phidot slope fit
    conv_eps: float = -1e-4  # phidot >= eps counts as converged
    conv_relative: bool = True  # eps is per unit of max(1, |phi|)
    min_time: float = 0.15  # s before a convergence event is accepted
    reset_settle: float = 0.4  # s the robot stands still after a reset before it is observed
    damping: float = 1e-3  # lambda of the damped pseudoinverse in the composition


@dataclass
class Execution:
    """What one composite did (the backend turns it into a StepResult)."""

    converged: bool
    fell: bool
    sim_steps: int
    state: tuple[PredicateValue, ...]  # observed: majority over the settling window
    final: WorldState
    unsafe_ticks: int  # control ticks whose instantaneous state broke the spec's safety constraints
    min_height: float
    max_tilt: float
    engaged: tuple[bool, ...] = ()  # per law (primary first): had freedom in the superiors' nullspace
    quiescent: bool = False  # ended early: references held and the world at rest for conv_window


def encode(values: Sequence[PredicateValue]) -> str:
    """A predicate state as the synthesis names it (``"10010"``; four-valued: ``"X-01"``)."""
    return "".join(v.value for v in values)


def majority(history: Sequence[Sequence[PredicateValue]]) -> tuple[PredicateValue, ...]:
    """Each predicate's most frequent value over ``history``; ties go to the less asserted value."""
    out = []
    for column in zip(*history, strict=True):
        counts = Counter(column)
        out.append(max(counts, key=lambda v: (counts[v], -_ORDER[v])))
    return tuple(out)


@dataclass
class Runtime:
    """Executes composites of one spec's controllers on one body in one world."""

    world: World
    body: Body
    predicates: tuple[tuple[str, tuple[str, ...]], ...]  # the spec's predicates as (law, inputs)
    settings: ExecutionSettings = field(default_factory=ExecutionSettings)
    is_unsafe: Callable[[str], bool] | None = None  # the spec's safety constraints on a state string
    # indices of the predicates ``is_unsafe`` reads (None: all); the others are not evaluated
    # during execution and read ``X`` in the string it gets
    safety_inputs: tuple[int, ...] | None = None
    observers: list[TickObserver] = field(default_factory=list)
    command: Command | None = None

    def observe(self, state: WorldState) -> tuple[PredicateValue, ...]:
        return tuple(self.body.observe(self.predicates, state))

    def observe_safety(self, state: WorldState) -> str:
        """The state string ``is_unsafe`` judges: only the predicates it reads are evaluated.

        A per-tick check; a predicate the safety constraints do not mention (the quadruped's
        conditioning p5 is the costliest to evaluate) reads ``X``.
        """
        if self.safety_inputs is None:
            return encode(self.observe(state))
        values = [PredicateValue.UNKNOWN.value] * len(self.predicates)
        used = [self.predicates[k] for k in self.safety_inputs]
        for k, v in zip(self.safety_inputs, self.body.observe(used, state), strict=True):
            values[k] = v.value
        return "".join(values)

    def reset(self, rng: np.random.Generator) -> WorldState:
        """Put the robot in its initial configuration and let it settle (not counted as steps)."""
        config = self.body.initial_configuration(rng)
        self.world.reset(config)
        self.command = self.body.new_command(config)
        self.world.apply_joint_references(self.command.q_ref)
        self.world.step(int(self.settings.reset_settle / self.world.time_step))
        return self.world.snapshot()

    def bind(self, composite: Any) -> list[Law]:
        return [self.body.bind(c, self.settings) for c in composite.controllers]

    def execute(self, composite: Any) -> Execution:
        """Run ``composite`` (controllers primary first) to convergence or timeout, then settle."""
        if self.command is None:
            raise RuntimeError("reset the runtime before executing")
        world, body, cmd, ex = self.world, self.body, self.command, self.settings
        laws = self.bind(composite)
        state = world.snapshot()
        engaged = subordinate_freedom([law.jacobian(state, cmd) for law in laws])
        for law, free in zip(laws, engaged, strict=True):
            law.engaged = free
        for law in laws:
            law.activate(state, cmd)
        dt = world.time_step * world.control_every
        steps, t = 0, 0.0
        converged = fell = False
        unsafe = 0
        min_height, max_tilt = float("inf"), 0.0
        # a world that can tell it is at rest (and no agent will act on it) lets an action end once its
        # references have been held for conv_window: the rest of the timeout could move them by at
        # most REST_STEP per tick
        rest, quiescent = 0.0, False
        acted = state
        while t < ex.timeout:
            terms = [law.term(state, cmd, dt) for law in laws]
            dq = prioritized_increment(terms, lam=ex.damping)
            q_ref = np.clip(cmd.q_ref + dq, body.lower, body.upper)
            held = q_ref.size == 0 or float(np.abs(q_ref - cmd.q_ref).max()) <= REST_STEP
            cmd.q_ref = q_ref
            body.regulate(state, cmd, laws)
            acted = state  # what the last terms were computed from: deactivate judges by it
            state = self._tick(cmd)
            steps += world.control_every
            t += dt
            if self.is_unsafe is not None and self.is_unsafe(self.observe_safety(state)):
                unsafe += 1
            min_height, max_tilt = min(min_height, float(state.com[2])), max(max_tilt, state.tilt)
            fell = fell or body.fell(state)
            if laws[0].converged(t, state, cmd) is PredicateValue.CONVERGED:
                converged = True
                break
            rest = rest + dt if held and world.at_rest() else 0.0
            if rest >= ex.conv_window - 1e-9 and t >= ex.min_time:
                quiescent = True
                break
        for law in laws:
            law.deactivate(acted, cmd)
        history: list[tuple[PredicateValue, ...]] = []
        n_settle = max(1, int(round(ex.settle / dt)))
        n_window = max(1, int(round(ex.observe_window / dt)))
        for k in range(n_settle):
            body.regulate(state, cmd, ())
            state = self._tick(cmd)
            steps += world.control_every
            if k >= n_settle - n_window:  # only the observation window is observed
                history.append(self.observe(state))
            fell = fell or body.fell(state)
        return Execution(
            converged=converged,
            fell=fell,
            sim_steps=steps,
            state=majority(history[-n_window:]),
            final=state,
            unsafe_ticks=unsafe,
            min_height=min_height,
            max_tilt=max_tilt,
            engaged=tuple(engaged),
            quiescent=quiescent,
        )

    def _tick(self, cmd: Command) -> WorldState:
        self.world.apply_joint_references(cmd.q_ref)
        self.world.step(self.world.control_every)
        state = self.world.snapshot()
        for obs in self.observers:
            obs(state)
        return state
