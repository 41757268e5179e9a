"""Fakes for the learning tests: a toy supervisor and its backend.

These live only in tests; the fake world for a *real* supervisor is dedsctl.backends.fake.
``ToyWorld``: three safe states on a ring, "01" → "10" → "11" → "01"; action L moves one step
counter-clockwise with p = 0.9 (yaw +0.4, else stays, yaw 0), R the other way
(yaw −0.4), H holds, X is tempting (yaw +0.6) but may end in the unsafe state "00", so the supervisor
never enables it.  The best ccw gait is L everywhere: 0.9·0.4 = 0.36 rad/step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dedsctl.backends.base import Observation, StepResult
from dedsctl.backends.fake import FakeBackend as SupervisorFakeBackend  # noqa: F401 -- its old name here

RING = ["01", "10", "11"]


@dataclass(frozen=True)
class FakeComposite:
    name: str
    controllers: tuple = ()


def abs_yaw(step: StepResult) -> float:
    """A user-style reward function for ``--task learning_fake:abs_yaw``."""
    return abs(step.yaw_change)


class ToySupervisor:
    predicates = ("a", "b")
    states = list(RING)

    def __init__(self, extra_action: bool = False) -> None:
        names = ["L", "R", "H", "X"] + (["L2"] if extra_action else [])
        self.comps = {n: FakeComposite(n) for n in names}

    def is_admissible(self, state: str) -> bool:
        return state in RING

    def enabled(self, state: str) -> list[FakeComposite]:
        if state not in RING:
            return []
        return [c for n, c in self.comps.items() if n != "X"]

    def composites(self):
        return iter(self.comps.values())

    def outcomes(self, state: str, comp: FakeComposite) -> list[str]:
        i = RING.index(state) if state in RING else 0
        return sorted(
            {
                "L": {RING[(i + 1) % 3], state},
                "L2": {RING[(i + 1) % 3], state},
                "R": {RING[(i - 1) % 3], state},
                "H": {state},
                "X": {state, "00"},
            }[comp.name]
        )


class ToyBackend:
    """The toy world as a Backend; ``fail_at`` raises KeyboardInterrupt at that execute call."""

    predicates = ToySupervisor.predicates

    def __init__(
        self, seed: int = 0, noise: float = 0.02, fail_at: int | None = None, hold_falls: bool = False
    ) -> None:
        self.hold_falls = hold_falls  # H then "falls" although the predicates read a safe state
        self.rng = np.random.default_rng(seed)
        self.noise = noise
        self.state = "01"
        self.yaw = 0.0
        self.calls = 0
        self.fail_at = fail_at
        self.closed = False

    def reset(self, seed: int | None = None) -> Observation:
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.state = "01"
        return self.observe()

    def observe(self) -> Observation:
        return Observation(self.state, self.yaw, 0.12, 0.0)

    def execute(self, composite) -> StepResult:
        self.calls += 1
        if self.fail_at is not None and self.calls == self.fail_at:
            raise KeyboardInterrupt
        x = self.state
        if x not in RING:  # the robot lies on the ground
            y, dyaw = x, 0.0
        else:
            i = RING.index(x)
            u = self.rng.random()
            name = composite.name
            if name in ("L", "L2"):
                y, dyaw = (RING[(i + 1) % 3], 0.4) if u < 0.9 else (x, 0.0)
            elif name == "R":
                y, dyaw = (RING[(i - 1) % 3], -0.4) if u < 0.9 else (x, 0.0)
            elif name == "H":
                y, dyaw = x, 0.0
            elif name == "X":
                y, dyaw = ("00", 0.6) if u < 0.5 else (x, 0.6)
            else:
                raise KeyError(name)
        dyaw += float(self.rng.normal(0.0, self.noise)) if self.noise else 0.0
        self.yaw += dyaw
        self.state = y
        fell = self.hold_falls and composite.name == "H"
        return StepResult(state=x, action=composite.name, next_state=y, yaw_change=dyaw,
                          body_height=0.12 if y != "00" else 0.03, tilt=0.0, converged=True, fell=fell,
                          sim_steps=10, wall_time=1e-4)

    def close(self) -> None:
        self.closed = True


# --------------------------------------------------------------------------- a deceptive self-loop
LOCK_START = "100"
LOCK_RING = ["010", "011", "110", "111"]
LOCK_ACTIONS = [f"a{i}" for i in range(8)]
#: the one action in each ring state that steps on round the ring (the others fall back to the start)
LOCK_KEY = {s: LOCK_ACTIONS[(3 * i + 2) % 8] for i, s in enumerate(LOCK_RING)}
LOCK_ENTER, LOCK_LOOP = "a0", "a1"
#: lucky=True: a self-loop at the start state whose first try turns LUCKY_FIRST, every later one LUCKY_LATER
LOCK_LUCKY, LUCKY_FIRST, LUCKY_LATER = "a2", 0.6, -0.2


class LockSupervisor:
    """A supervisor for the lock world: every one of the 8 actions is enabled in the five safe states."""

    predicates = ("p", "q", "r")
    states = [LOCK_START, *LOCK_RING]

    def __init__(self) -> None:
        self.comps = {n: FakeComposite(n) for n in LOCK_ACTIONS}

    def is_admissible(self, state: str) -> bool:
        return state in self.states

    def enabled(self, state: str) -> list[FakeComposite]:
        return list(self.comps.values()) if state in self.states else []

    def composites(self):
        return iter(self.comps.values())

    def outcomes(self, state: str, comp: FakeComposite) -> list[str]:
        if state == LOCK_START:
            return [LOCK_RING[0]] if comp.name == LOCK_ENTER else [LOCK_START]
        i = LOCK_RING.index(state)
        return sorted({LOCK_RING[(i + 1) % 4], state}) if comp.name == LOCK_KEY[state] else [LOCK_START]


class LockBackend:
    """A deceptive world shaped like the recorded quadruped failure, small enough for unit tests.

    From the start state a self-loop (``a1``) pays +0.05 rad every step, the best immediate
    reward there; entering the ring (``a0``) costs −0.05.  Round the ring of four states
    only one of eight actions (a different one in each state) steps on, with p = 0.9 and
    +0.4 rad (else it stays, 0 rad); every other action falls back to the start.  The best
    cycle turns 0.36 rad/step; random actions reach the fourth ring state about once in
    8^4 tries, so ε-greedy exploration practically never completes the cycle, while
    optimism about untried actions walks straight to them.  With ``lucky``, a third start
    action (``LOCK_LUCKY``) self-loops at +0.6 rad on its first try and −0.2 on every later
    one: a one-sample lucky pair, as physics' first tries from an exploring posture are.
    """

    predicates = LockSupervisor.predicates

    def __init__(self, seed: int = 0, noise: float = 0.02, lucky: bool = False) -> None:
        self.rng = np.random.default_rng(seed)
        self.noise = noise
        self.state = LOCK_START
        self.yaw = 0.0
        self.lucky = lucky  # LOCK_LUCKY's first try is lucky (as a physics first try from an odd posture)
        self.lucky_tries = 0

    def reset(self, seed: int | None = None) -> Observation:
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.state = LOCK_START
        return self.observe()

    def observe(self) -> Observation:
        return Observation(self.state, self.yaw, 0.12, 0.0)

    def execute(self, composite) -> StepResult:
        x, name = self.state, composite.name
        if x == LOCK_START and self.lucky and name == LOCK_LUCKY:
            y, dyaw = x, LUCKY_FIRST if self.lucky_tries == 0 else LUCKY_LATER
            self.lucky_tries += 1
        elif x == LOCK_START:
            y, dyaw = (LOCK_RING[0], -0.05) if name == LOCK_ENTER else (x, 0.05 if name == LOCK_LOOP else 0.0)
        elif name == LOCK_KEY[x]:
            i = LOCK_RING.index(x)
            y, dyaw = (LOCK_RING[(i + 1) % 4], 0.4) if self.rng.random() < 0.9 else (x, 0.0)
        else:
            y, dyaw = LOCK_START, 0.0
        dyaw += float(self.rng.normal(0.0, self.noise)) if self.noise else 0.0
        self.state = y
        self.yaw += dyaw
        return StepResult(state=x, action=name, next_state=y, yaw_change=dyaw, body_height=0.12, tilt=0.0,
                          converged=True, fell=False, sim_steps=1, wall_time=1e-5)

    def close(self) -> None:
        pass
