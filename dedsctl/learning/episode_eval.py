"""Evaluation of a stage's policies over the same fresh, seeded, achievable episodes.

Three policies are compared on one Dexter stage, each over the *same* episodes (seeds drawn from
a range disjoint from the training seeds; an episode counts only where the experimenter presented
what the goal needs, and seeds are drawn until ``episodes`` such ones are found -- how many were
drawn is recorded):

* ``greedy``: the learned policy frozen (a state -> action dict).  A state it never saw gets the
  stated fallback -- uniform over the actions the supervisor enables there, from the evaluation's
  own seeded generator -- and every such choice is counted (``fallbacks``);
* ``reference``: the paper's program of the stage from ``robots/dexter/programs.yaml``;
* ``random``: uniform over the enabled actions, seeded.

Each gives ``{episodes, success_rate, mean_actions}`` plus the counts behind them (successes,
safety violations, reaches to the distractor, fallbacks).  The episodes are played by the one
episode loop of :func:`dedsctl.backends.episodes.play_episode`, so evaluation and
``dedsctl simulate`` act, observe and judge safety identically.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

EVAL_SEED_BASE = 1_000_000_000  # evaluation seeds: EVAL_SEED_BASE + run seed * 100_000 + k
FALLBACK = "uniform over the actions the supervisor enables (seeded), counted as fallbacks"


class Session(Protocol):
    """What evaluation needs of a session (a DexterSession; tests pass a fake)."""

    def reset(self, seed: int) -> Any: ...


@dataclass(frozen=True)
class EvalSettings:
    episodes: int = 50  # achievable episodes per policy
    max_draws: int = 2000  # seeds tried at most to find them
    cap: int | None = None  # actions per episode (None: the stage program's cap, 20)


class Enabled:
    """The actions of a stage the supervisor enables in a state (all of them without a supervisor)."""

    def __init__(self, actions: Sequence[str], predicates: Sequence[str], supervisor: Any = None) -> None:
        self.actions, self.predicates, self.supervisor = list(actions), list(predicates), supervisor

    def __call__(self, state: Mapping[str, str]) -> list[str]:
        if self.supervisor is None:
            return list(self.actions)
        code = "".join(state[p] for p in self.predicates)
        basis = self.supervisor.basis
        return [a for a in self.actions if self.supervisor.is_enabled(code, basis.find(a))]


class GreedyChooser:
    """A frozen state -> action policy; an unseen state (or a disabled choice) takes the fallback."""

    def __init__(self, policy: Mapping[str, str], enabled: Enabled, seed: int) -> None:
        self.policy = dict(policy)
        self.enabled = enabled
        self.rng = np.random.default_rng(seed)
        self.fallbacks = 0

    def __call__(self, state: dict[str, str]) -> tuple[str | None, str]:
        code = "".join(state[p] for p in self.enabled.predicates)
        allowed = self.enabled(state)
        action = self.policy.get(code)
        if action is not None and action in allowed:
            return action, "policy"
        if not allowed:
            return None, "fallback"
        self.fallbacks += 1
        return allowed[int(self.rng.integers(len(allowed)))], "fallback"


class RandomChooser:
    """Uniform over the enabled actions, seeded."""

    def __init__(self, enabled: Enabled, seed: int) -> None:
        self.enabled = enabled
        self.rng = np.random.default_rng(seed)

    def __call__(self, state: dict[str, str]) -> tuple[str | None, str]:
        allowed = self.enabled(state)
        if not allowed:
            return None, "random"
        return allowed[int(self.rng.integers(len(allowed)))], "random"


def eval_seeds(run_seed: int, exclude: Iterable[int] = ()) -> Iterable[int]:
    """Evaluation seeds for a run: a range of its own, skipping any training seed."""
    skip = set(exclude)
    base = EVAL_SEED_BASE + int(run_seed) * 100_000
    for k in range(100_000):
        if base + k not in skip:
            yield base + k


def achievable_seeds(session: Session, seeds: Iterable[int], n: int, max_draws: int) -> tuple[list[int], int]:
    """The first ``n`` seeds whose presentation makes the goal achievable, and how many were drawn."""
    found: list[int] = []
    drawn = 0
    for s in seeds:
        if len(found) >= n or drawn >= max_draws:
            break
        drawn += 1
        if session.reset(s).achievable:
            found.append(s)
    return found, drawn


Player = Callable[[Any, Callable[[dict[str, str]], tuple[str | None, str]], int], Any]


def evaluate(
    session: Session,
    seeds: Sequence[int],
    chooser: Callable[[dict[str, str]], tuple[str | None, str]],
    play: Player,
    goal: str,
) -> dict[str, Any]:
    """Play one episode per seed under ``chooser``; ``play(session, chooser, k)`` returns its outcome."""
    successes = actions = violations = distractor = 0
    t0 = time.perf_counter()
    for k, s in enumerate(seeds):
        session.reset(s)
        out = play(session, chooser, k)
        successes += out.state[goal] == "1"
        actions += out.actions
        violations += out.safety_violations
        distractor += out.distractor_reaches
    n = len(seeds)
    return {
        "episodes": n,
        "success_rate": round(successes / n, 4) if n else None,
        "mean_actions": round(actions / n, 3) if n else None,
        "successes": successes,
        "safety_violations": violations,
        "distractor_reaches": distractor,
        "wall_seconds": round(time.perf_counter() - t0, 2),
    }


def evaluate_stage(
    session: Any,
    stage: Any,
    greedy: Mapping[str, str],
    supervisor: Any,
    run_seed: int,
    settings: EvalSettings = EvalSettings(),
    exclude_seeds: Iterable[int] = (),
    is_unsafe: Callable[[str], bool] | None = None,
) -> dict[str, dict[str, Any]]:
    """``greedy_eval``, ``reference_eval`` and ``random_eval`` of a stage over the same episodes.

    ``stage`` is the episodes code's Stage (its program: predicates, actions, goal, cap); the
    reference is that program itself.
    """
    from dedsctl.backends.episodes import play_episode

    prog = stage.program
    cap = settings.cap or prog.cap
    seeds, drawn = achievable_seeds(
        session, eval_seeds(run_seed, exclude_seeds), settings.episodes, settings.max_draws
    )
    enabled = Enabled(prog.actions, [b.name for b in prog.state], supervisor)

    def play(sess: Any, chooser: Any, k: int) -> Any:
        gen = play_episode(sess, stage, chooser, k, cap, is_unsafe)
        while True:
            try:
                next(gen)
            except StopIteration as stop:
                return stop.value

    def reference(state: dict[str, str]) -> tuple[str | None, str]:
        return prog.choose(state), "policy"

    greedy_chooser = GreedyChooser(greedy, enabled, run_seed + 7_000_001)
    out = {
        "greedy_eval": evaluate(session, seeds, greedy_chooser, play, prog.goal),
        "reference_eval": evaluate(session, seeds, reference, play, prog.goal),
        "random_eval": evaluate(
            session, seeds, RandomChooser(enabled, run_seed + 7_000_002), play, prog.goal
        ),
    }
    out["greedy_eval"]["fallbacks"] = greedy_chooser.fallbacks
    out["greedy_eval"]["fallback"] = FALLBACK
    for v in out.values():
        v["drawn"] = drawn
        v["seeds"] = [seeds[0], seeds[-1]] if seeds else []
    return out
