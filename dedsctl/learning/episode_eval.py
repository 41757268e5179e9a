"""Evaluation of a stage's policies over the same fresh, seeded, achievable episodes.

Three policies are compared on one Dexter stage, each over the *same* episodes (seeds drawn from
a range disjoint from the training seeds; an episode counts only where the experimenter presented
what the goal needs, and seeds are drawn until ``episodes`` such ones are found -- how many were
drawn is recorded):

* ``greedy``: the learned policy frozen (a state -> action dict), holding a state as its program
  does (a :class:`~dedsctl.backends.programs.Persistence`: where its action left the state unchanged
  as often as it may, it takes the state's next ranked action; where every one has, it starts the
  ranking again, which the program does not).  A state it never saw gets the
  stated fallback -- uniform over the actions the supervisor enables there, from the evaluation's
  own seeded generator -- and every such choice is counted (``fallbacks``);
* ``reference``: the paper's program of the stage from ``robots/dexter/programs.yaml``;
* ``random``: uniform over the enabled actions, seeded;
* ``program_eval``: the greedy episodes as the frozen program plays them in a later stage
  (:func:`as_program`: it stops where the greedy chooser falls back or starts a ranking again).

Each gives ``{episodes, success_rate, mean_actions}`` plus the counts behind them (successes,
safety violations, reaches to the distractor, fallbacks).  The episodes are played by the one
episode loop of :func:`dedsctl.backends.episodes.play_episode`, so evaluation and
``dedsctl simulate`` act, observe and judge safety identically.

Every episode is a pure function of (policy, its index k, its seed): the session starts each one
from the same simulator state (:meth:`Scene.restore_pristine`), the presentation and the sensor
noise are seeded by the episode's seed, and the greedy and random choosers take a generator of
their own per episode (``SeedSequence((run seed, stream, k))``).  So the episodes can be played in
any order and in any process: with ``jobs`` > 1 they are spread over worker processes
(:mod:`dedsctl.learning.episode_pool`), each with its own session opened from the same recipe, and
the figures are the serial run's (tested).  A reference episode is not played when it is provably
the greedy episode of the same seed: the greedy episode chose, in every state it visited, the
action the reference program chooses there and ended where the reference would end too, so the
deterministic simulation would repeat it step for step (``reference_eval.shared_with_greedy``).
Which seeds are achievable is read from the experimenter's draw without physics where the session
can preview it (:meth:`EpisodicSession.preview`).
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from dedsctl.backends.programs import Persistence, RankedChoice

EVAL_SEED_BASE = 1_000_000_000  # evaluation seeds: EVAL_SEED_BASE + run seed * 100_000 + k
FALLBACK = "uniform over the actions the supervisor enables (seeded), counted as fallbacks"
GREEDY_STREAM, RANDOM_STREAM = 7_000_001, 7_000_002  # the choosers' generator streams
POLICIES = ("greedy", "reference", "random")
MAX_TABLE_CODES = 4**8  # a supervisor is tabulated for worker processes up to this many states


class Session(Protocol):
    """What evaluation needs of a session (a DexterSession; tests pass a fake)."""

    def reset(self, seed: int) -> Any: ...

    def preview(self, seed: int) -> Any:
        """What ``reset(seed)`` will present without simulating it, or None when it cannot tell."""
        ...


@dataclass(frozen=True)
class EvalSettings:
    episodes: int = 50  # achievable episodes per policy
    max_draws: int = 2000  # seeds tried at most to find them
    cap: int | None = None  # actions per episode (None: the stage program's cap, 20)
    jobs: int = 1  # worker processes playing the episodes (1: in this process)
    share_reference: bool = True  # reuse a greedy episode the reference provably repeats


class Enabled:
    """The actions of a stage the supervisor enables in a state (all of them without a supervisor)."""

    def __init__(self, actions: Sequence[str], predicates: Sequence[str], supervisor: Any = None) -> None:
        self.actions, self.predicates, self.supervisor = list(actions), list(predicates), supervisor

    def code(self, state: Mapping[str, str]) -> str:
        return "".join(state[p] for p in self.predicates)

    def __call__(self, state: Mapping[str, str]) -> list[str]:
        if self.supervisor is None:
            return list(self.actions)
        code = self.code(state)
        basis = self.supervisor.basis
        return [a for a in self.actions if self.supervisor.is_enabled(code, basis.find(a))]


@dataclass(frozen=True)
class EnabledTable:
    """:class:`Enabled` tabulated over every four-valued state, with the unsafe states (plain data: it
    pickles to a worker process, where the supervisor object need not go)."""

    actions: tuple[str, ...]
    predicates: tuple[str, ...]
    table: dict[str, tuple[str, ...]]
    unsafe: frozenset[str] = frozenset()  # the states a step must not enter

    @classmethod
    def of(cls, enabled: Enabled, is_unsafe: Callable[[str], bool] | None = None) -> EnabledTable:
        codes = ["".join(c) for c in itertools.product("X-01", repeat=len(enabled.predicates))]
        table = {c: tuple(enabled(dict(zip(enabled.predicates, c, strict=True)))) for c in codes}
        unsafe = frozenset(c for c in codes if is_unsafe is not None and is_unsafe(c))
        return cls(tuple(enabled.actions), tuple(enabled.predicates), table, unsafe)

    def code(self, state: Mapping[str, str]) -> str:
        return "".join(state[p] for p in self.predicates)

    def __call__(self, state: Mapping[str, str]) -> list[str]:
        return list(self.table[self.code(state)])

    def is_unsafe(self, code: str) -> bool:
        return code in self.unsafe


def episode_rng(run_seed: int, stream: int, k: int) -> np.random.Generator:
    """Episode ``k``'s own generator of a chooser: independent of which episodes ran before."""
    return np.random.default_rng(np.random.SeedSequence((int(run_seed), int(stream), int(k))))


class GreedyChooser:
    """A frozen state -> action policy, holding a state as its program does (``held``; without it the
    policy's action is taken again for as long as the state stays); an unseen state (or a disabled
    choice) takes the fallback.  Its tags: ``policy``, ``again`` (every ranked action of the state has
    stayed its tries: the program would stop here, the greedy policy starts the ranking again) and
    ``fallback``."""

    def __init__(
        self, policy: Mapping[str, str], enabled: Enabled | EnabledTable, seed: int | np.random.Generator,
        held: Persistence | None = None,
    ) -> None:
        self.policy = dict(policy)
        self.enabled = enabled
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self.fallbacks = 0
        # without ``held`` no stay is recorded, so the ranking never moves past the policy's own action
        self.ranked = RankedChoice(self.policy.get, held if held is not None else Persistence())
        self.held = held is not None
        self.last: str | None = None  # the state code of the last choice

    def __call__(self, state: dict[str, str]) -> tuple[str | None, str]:
        code = "".join(state[p] for p in self.enabled.predicates)
        if self.held and self.last == code:
            self.ranked.stayed()
        self.last = code
        allowed = self.enabled(state)
        action, tag = self.ranked.choose(code), "policy"
        if action is None and code in self.policy:  # every ranked action stayed: the program stops here
            self.ranked.restart()
            action, tag = self.ranked.choose(code), "again"
        if action is not None and action in allowed:
            return action, tag
        if not allowed:
            return None, "fallback"
        self.fallbacks += 1
        return allowed[int(self.rng.integers(len(allowed)))], "fallback"


class RandomChooser:
    """Uniform over the enabled actions, seeded."""

    def __init__(self, enabled: Enabled | EnabledTable, seed: int | np.random.Generator) -> None:
        self.enabled = enabled
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)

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
    """The first ``n`` seeds whose presentation makes the goal achievable, and how many were drawn.

    Where the session can preview a seed's presentation (the experimenter's seeded draw, exactly what
    its reset would present) no physics is run; otherwise the seed is reset."""
    found: list[int] = []
    drawn = 0
    for s in seeds:
        if len(found) >= n or drawn >= max_draws:
            break
        drawn += 1
        shown = session.preview(s)
        if shown is None:
            shown = session.reset(s)
        if shown.achievable:
            found.append(s)
    return found, drawn


@dataclass(frozen=True)
class EvalContext:
    """What playing one evaluation episode needs besides the session (plain data: it pickles)."""

    stage: Any  # the episodes code's Stage: its program is the reference
    greedy: dict[str, str]
    enabled: Enabled | EnabledTable
    run_seed: int
    cap: int
    is_unsafe: Callable[[str], bool] | None = None
    held: Persistence | None = None  # how the greedy policy holds a state (its program's Persistence)


@dataclass(frozen=True)
class EpisodeResult:
    """One evaluation episode: how it ended, its greedy fallbacks, its trace and its wall time."""

    policy: str
    k: int
    success: bool
    actions: int
    safety_violations: int
    distractor_reaches: int
    fallbacks: int
    trace: tuple[tuple[str, str], ...]  # (state code, action) per step
    final: str  # the last state's code
    ended_by_chooser: bool  # the chooser had no action (not the goal, not the cap)
    wall: float
    measured: tuple[float, ...] = ()  # the joints and the ball's position at the end (equality checks)
    shared: bool = False  # a reference episode taken from the greedy one it provably repeats
    chosen: tuple[str, ...] = ()  # per step, the chooser's tag (policy, again, fallback); () : not kept


def play_task(session: Any, ctx: EvalContext, policy: str, k: int, seed: int) -> EpisodeResult:
    """Reset ``session`` to ``seed`` and play episode ``k`` of ``policy``: the same in every process."""
    from dedsctl.backends.episodes import play_episode

    prog = ctx.stage.program
    t0 = time.perf_counter()
    session.reset(seed)
    chooser: Any
    if policy == "greedy":
        rng = episode_rng(ctx.run_seed, GREEDY_STREAM, k)
        chooser = GreedyChooser(ctx.greedy, ctx.enabled, rng, ctx.held)
    elif policy == "random":
        chooser = RandomChooser(ctx.enabled, episode_rng(ctx.run_seed, RANDOM_STREAM, k))
    else:
        def chooser(state: dict[str, str]) -> tuple[str | None, str]:
            return prog.choose(state), "policy"
    trace, chosen = [], []
    gen = play_episode(session, ctx.stage, chooser, k, ctx.cap, ctx.is_unsafe)
    while True:
        try:
            rec = next(gen)
        except StopIteration as stop:
            out = stop.value
            break
        trace.append((rec["state"], rec["action"]))
        chosen.append(str(rec.get("chosen_by", "policy")))
    final = "".join(out.state[b.name] for b in prog.state)
    success = out.state[prog.goal] == "1"
    measured = session.world.snapshot().fingerprint()
    return EpisodeResult(
        policy, k, success, out.actions, out.safety_violations, out.distractor_reaches,
        chooser.fallbacks if isinstance(chooser, GreedyChooser) else 0, tuple(trace), final,
        not success and out.actions < ctx.cap, time.perf_counter() - t0, measured,
        chosen=tuple(chosen) if policy == "greedy" else (),
    )


def reference_repeats(ctx: EvalContext, greedy: EpisodeResult) -> bool:
    """Whether the reference program would play ``greedy``'s episode step for step: it chooses the
    greedy's action in every state the episode visited and stops where the episode stopped."""
    prog = ctx.stage.program
    names = [b.name for b in prog.state]

    def choice(code: str) -> str | None:
        return prog.choose(dict(zip(names, code, strict=True)))

    if any(choice(code) != action for code, action in greedy.trace):
        return False
    return not greedy.ended_by_chooser or choice(greedy.final) is None


def as_program(results: Sequence[EpisodeResult], goal_index: int) -> dict[str, Any]:
    """``program_eval``: the greedy episodes as the frozen program (program.json) plays them later.

    Why: evaluation's greedy chooser takes a counted uniform fallback where the policy has no action, and
    starts a state's ranking again where every ranked action has left it unchanged as often as it may,
    while the program a later stage runs stops at both (dedsctl/backends/session.py, ``run_program``).
    Up to the first such step the two choose alike (the same :class:`RankedChoice`) and play the same
    episode, seed and actions, so the program's episode is the greedy one's prefix: it ends at the goal,
    before the first step the chooser tagged ``fallback`` (a state without a policy action, or one the
    supervisor disables) or ``again``, or at the greedy episode's own end.  No episode is played again."""
    successes = actions = holes = unchanged = 0
    for r in results:
        states = [s for s, _ in r.trace] + [r.final]
        n, ok = 0, False
        for i, tag in enumerate(r.chosen or ("policy",) * len(r.trace)):
            if tag != "policy":
                holes += tag == "fallback"
                unchanged += tag == "again"
                break
            n += 1
            if states[i + 1][goal_index] == "1":
                ok = True
                break
        else:
            ok = bool(r.success)  # no step, or the greedy episode's own end (its cap)
        successes += ok
        actions += n
    k = len(results)
    return {
        "episodes": k,
        "success_rate": round(successes / k, 4) if k else None,
        "mean_actions": round(actions / k, 3) if k else None,
        "successes": successes,
        "stopped_without_action": holes,
        "stopped_unchanged": unchanged,
        "from": "the greedy episodes' prefixes: the program stops where the policy has no action and where "
                "every ranked action of its state left the state unchanged as often as it may",
    }


def summarise(results: Sequence[EpisodeResult]) -> dict[str, Any]:
    n = len(results)
    successes = sum(r.success for r in results)
    actions = sum(r.actions for r in results)
    return {
        "episodes": n,
        "success_rate": round(successes / n, 4) if n else None,
        "mean_actions": round(actions / n, 3) if n else None,
        "successes": successes,
        "safety_violations": sum(r.safety_violations for r in results),
        "distractor_reaches": sum(r.distractor_reaches for r in results),
        "wall_seconds": round(sum(r.wall for r in results), 2),  # episode time summed over the processes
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
    opener: Callable[[], Any] | None = None,
    held: Persistence | None = None,
) -> dict[str, dict[str, Any]]:
    """``greedy_eval``, ``reference_eval`` and ``random_eval`` of a stage over the same episodes
    (``held``: how the greedy policy holds a state, as its program does; None: one try, then again).

    ``stage`` is the episodes code's Stage (its program: predicates, actions, goal, cap); the
    reference is that program itself.  ``opener`` (picklable, e.g. a
    :class:`~dedsctl.learning.episode_pool.SessionRecipe`) opens a session like ``session`` in
    another process; without it every episode is played in ``session``, in order.
    """
    pending = start_evaluation(session, stage, supervisor, run_seed, settings, exclude_seeds, is_unsafe,
                               opener)
    return pending.finish(greedy, held)


@dataclass
class PendingEvaluation:
    """An evaluation whose seeds are drawn and whose workers are up; :meth:`start_fixed` plays the
    reference and random episodes at once (they do not depend on the greedy policy: only where the
    session the opener makes does not depend on training either), :meth:`finish` the rest."""

    runner: Any  # an episode_pool.EpisodeRunner
    seeds: list[int]
    drawn: int
    jobs: int
    t0: float
    goal_index: int = 0  # the goal predicate's place in the stage's state code (program_eval)

    def start_fixed(self) -> bool:
        """Play the reference and random episodes now, beside whatever else runs (False: cannot here)."""
        return bool(self.runner.start_fixed())

    def cancel(self) -> None:
        self.runner.close()

    def finish(self, greedy: Mapping[str, str], held: Persistence | None = None
               ) -> dict[str, dict[str, Any]]:
        """The three evaluations and ``program_eval`` (``held``: how the program holds its states, which
        the greedy chooser follows too; :func:`as_program`)."""
        results = self.runner.finish(dict(greedy), held if held is not None else Persistence())
        played = {p: sorted((r for r in results if r.policy == p), key=lambda r: r.k) for p in POLICIES}
        out = {f"{p}_eval": summarise(played[p]) for p in POLICIES}
        out["greedy_eval"]["fallbacks"] = sum(r.fallbacks for r in played["greedy"])
        out["program_eval"] = as_program(played["greedy"], self.goal_index)
        out["greedy_eval"]["fallback"] = FALLBACK
        out["reference_eval"]["shared_with_greedy"] = sum(
            r.shared for r in results if r.policy == "reference"
        )
        wall = round(time.perf_counter() - self.t0, 2)
        for v in out.values():
            v["drawn"] = self.drawn
            v["seeds"] = [self.seeds[0], self.seeds[-1]] if self.seeds else []
            v["jobs"] = self.jobs
            v["eval_wall_seconds"] = wall
        return out


def start_evaluation(
    session: Any,
    stage: Any,
    supervisor: Any,
    run_seed: int,
    settings: EvalSettings = EvalSettings(),
    exclude_seeds: Iterable[int] = (),
    is_unsafe: Callable[[str], bool] | None = None,
    opener: Callable[[], Any] | None = None,
) -> PendingEvaluation:
    """Draw the evaluation's achievable seeds and start its workers (the greedy policy comes later)."""
    from dedsctl.learning import episode_pool

    prog = stage.program
    cap = settings.cap or prog.cap
    t0 = time.perf_counter()
    seeds, drawn = achievable_seeds(
        session, eval_seeds(run_seed, exclude_seeds), settings.episodes, settings.max_draws
    )
    names = [b.name for b in prog.state]
    enabled: Enabled | EnabledTable = Enabled(prog.actions, names, supervisor)
    jobs = settings.jobs if opener is not None and 4 ** len(names) <= MAX_TABLE_CODES else 1
    if jobs > 1:  # plain data for the workers: the supervisor's answers tabulated once
        table = EnabledTable.of(enabled, is_unsafe)
        enabled, is_unsafe = table, table.is_unsafe
    ctx = EvalContext(stage, {}, enabled, run_seed, cap, is_unsafe)
    share = (lambda g: reference_repeats(ctx, g)) if settings.share_reference else (lambda g: False)
    runner = episode_pool.EpisodeRunner(session, ctx, seeds, share, jobs, opener)
    return PendingEvaluation(runner, seeds, drawn, jobs, t0, names.index(prog.goal))
