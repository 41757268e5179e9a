"""The PyBullet backend: a robot's body and laws on a :class:`PyBulletWorld`, run by the runtime.

This module is the glue and nothing more: it checks that the robot description binds
every law and resource of the spec, builds the world from the description's physics
settings, hands composites to :class:`~dedsctl.control.runtime.Runtime`, and turns what
the runtime measured into :class:`~dedsctl.backends.base.StepResult`.  It knows no robot:
legs, arms and their laws are the robot module's (``robots/<name>/``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

from dedsctl.backends.base import Observation, StepResult
from dedsctl.backends.pybullet.world import PyBulletWorld
from dedsctl.backends.robots import RobotDescription
from dedsctl.control.law import Binding, Body
from dedsctl.control.runtime import ExecutionSettings, Runtime, TickObserver, encode
from dedsctl.control.world import WorldState
from dedsctl.errors import Position, UserError


class PyBulletBackend:
    """A :class:`~dedsctl.backends.base.Backend` on PyBullet (DIRECT mode unless ``gui``)."""

    def __init__(self, robot: RobotDescription, spec: Any, seed: int = 0, gui: bool = False) -> None:
        self.robot = robot
        self.spec = spec
        self.predicates: tuple[str, ...] = tuple(spec.predicates)
        self.bindings = {n: (str(p.law), tuple(str(r) for r in p.input)) for n, p in spec.predicates.items()}
        self._check_spec()
        try:
            self.body: Body = robot.body_class()(robot)
        except ValueError as err:
            raise UserError(f"robot '{robot.name}': {err}", Position(str(robot.path))) from None
        self.execution = ExecutionSettings(**robot.file.execution.model_dump())
        self.world = PyBulletWorld(
            str(robot.urdf.path), self.body.joints, self.body.links, robot.file.physics, gui
        )
        safety = list(spec.safety.values())
        names = self.predicates

        verdicts: dict[str, bool] = {}  # a function of the state string: judged once per string

        def is_unsafe(state: str) -> bool:
            verdict = verdicts.get(state)
            if verdict is None:
                valuation = dict(zip(names, state, strict=True))  # X, -, 0, 1 as the spec reads them
                verdict = verdicts[state] = not all(e.holds(valuation) for e in safety)
            return verdict

        read = frozenset().union(*(e.names() for e in safety))
        self.runtime = Runtime(
            self.world,
            self.body,
            tuple(self.bindings.values()),
            self.execution,
            is_unsafe if safety else None,
            safety_inputs=tuple(k for k, n in enumerate(names) if n in read),
        )
        self.seed = seed
        self.sim_steps_total = 0
        self.reset(seed)

    def _check_spec(self) -> None:
        pos = Position(str(self.robot.path))
        bound = self.robot.resources
        for name, (law, inputs) in self.bindings.items():
            if law not in self.robot.laws:
                raise UserError(
                    f"spec law '{law}' (predicate {name}) has no implementation in robot '{self.robot.name}'",
                    pos,
                )
            for r in inputs:
                if r not in bound:
                    raise UserError(
                        f"predicate {name} uses resource '{r}' that robot '{self.robot.name}' does not bind",
                        pos,
                    )
        for law in self.spec.laws:
            if law not in self.robot.laws:
                raise UserError(f"spec law '{law}' has no implementation in robot '{self.robot.name}'", pos)

    # -- observers (frame grabbers, tests) -------------------------------------------------
    @contextmanager
    def observing(self, observer: TickObserver) -> Iterator[None]:
        """Call ``observer`` with the world snapshot after every control tick inside the block."""
        self.runtime.observers.append(observer)
        try:
            yield
        finally:
            self.runtime.observers.remove(observer)

    # -- Backend ---------------------------------------------------------------------------
    def snapshot(self) -> WorldState:
        return self.world.snapshot()

    def _yaw(self, state: WorldState) -> float:
        raw = state.yaw
        self._yaw_unwrapped += (raw - self._yaw_raw + math.pi) % (2 * math.pi) - math.pi
        self._yaw_raw = raw
        return self._yaw_unwrapped

    def _observation(self, state: WorldState, predicate_state: str) -> Observation:
        return Observation(
            state=predicate_state, yaw=self._yaw(state), body_height=float(state.com[2]), tilt=state.tilt
        )

    def observe(self) -> Observation:
        state = self.world.snapshot()
        return self._observation(state, encode(self.runtime.observe(state)))

    def reset(self, seed: int | None = None) -> Observation:
        rng = np.random.default_rng(self.seed if seed is None else seed)
        self.runtime.reset(rng)
        self._yaw_raw = 0.0
        self._yaw_unwrapped = 0.0
        self.sim_steps_total = 0
        return self.observe()

    def check(self, controller: Any) -> None:
        """UserError if the robot cannot run ``controller`` (no implementation, a wrong binding)."""
        pos = Position(str(self.robot.path))
        binding = Binding.of(controller)
        try:
            cls = self.body.law_for(binding.law)
        except KeyError:
            raise UserError(
                f"law '{binding.law}' has no implementation in robot '{self.robot.name}'", pos
            ) from None
        why = cls.check_binding(self.body, binding)
        if why is not None:
            raise UserError(f"controller {binding.name}: {why}", pos)

    def execute(self, composite: Any) -> StepResult:
        t0 = time.perf_counter()
        for c in composite.controllers:
            self.check(c)  # every user error before the first tick
        before = self.observe()
        ex = self.runtime.execute(composite)
        after = self._observation(ex.final, encode(ex.state))
        self.sim_steps_total += ex.sim_steps
        return StepResult(
            state=before.state,
            action=str(composite.name),
            next_state=after.state,
            yaw_change=after.yaw - before.yaw,
            body_height=after.body_height,
            tilt=after.tilt,
            converged=ex.converged,
            fell=ex.fell,
            sim_steps=ex.sim_steps,
            wall_time=time.perf_counter() - t0,
            diagnostics={
                "unsafe_ticks": ex.unsafe_ticks,
                "min_body_height": ex.min_height,
                "max_tilt": ex.max_tilt,
                "engaged": list(ex.engaged),
                "yaw": after.yaw,
                **self.body.diagnostics(self.bindings, ex.final),
            },
        )

    def close(self) -> None:
        self.world.close()

    def __enter__(self) -> PyBulletBackend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
