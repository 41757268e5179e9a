"""Evaluation episodes, each played from the same unstepped simulator, in this process or in workers.

An evaluation episode must depend on its policy, index and seed alone, so that where and after what
it is played changes nothing.  A simulator that has stepped keeps traces of it that a reset cannot
reach (PyBullet's ``restoreState`` leaves the joint motors' last impulses and float32 link caches:
≈ 1e-5 rad an action later, which contact dynamics can amplify).  So each episode is played in a
*fork* of a process holding a session that was opened and never stepped (:class:`ForkedEpisodes`):
the child starts from a bit-identical copy of that simulator, plays, sends its result back and exits.
A fork of a 200 MB process costs milliseconds (pages are shared until written).

:class:`EpisodeRunner` plays every greedy and random episode of an evaluation and, for each greedy
one, either takes it as the reference episode (when the reference provably repeats it) or plays the
reference too.  With ``jobs`` > 1 the episodes go to a pool of worker processes, each with its own
unstepped session opened from a :class:`SessionRecipe`, and the reference and random episodes may
start before the greedy policy exists (:meth:`EpisodeRunner.start_fixed`: beside training, on the
other core); with 1, this process forks them.  Without ``fork`` (not POSIX) or without a recipe,
episodes are played in the given session, in order.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import pickle
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dedsctl.backends.programs import Persistence
from dedsctl.learning.episode_eval import EpisodeResult, EvalContext, play_task

_WORKER: dict[str, Any] = {}  # in a worker process: its ForkedEpisodes


@dataclass(frozen=True)
class SessionRecipe:
    """How to open a session like a stage run's, in another process: the robot's stage session with
    the same programs and (stage 1) the saccade distribution training left."""

    robot_yaml: Path
    stage_number: int
    programs: Mapping[str, Any]
    saccade_weights: tuple[float, ...] | None = None

    def __call__(self) -> Any:
        from dedsctl.learning import stage

        session = stage.open_session(self.robot_yaml, self.stage_number, dict(self.programs))
        if self.saccade_weights is not None:
            session.body.saccade_weights = np.asarray(self.saccade_weights, dtype=float)
        return session


def can_fork() -> bool:
    return "fork" in multiprocessing.get_all_start_methods()  # offered only where os.fork exists


class ForkedEpisodes:
    """An unstepped session; every episode is played in a fork of it, so none sees another's traces."""

    def __init__(self, opener: Callable[[], Any], ctx: EvalContext) -> None:
        self.session = opener()
        self.ctx = ctx

    def play(self, policy: str, k: int, seed: int, greedy: Mapping[str, str] | None = None,
             held: Persistence | None = None) -> EpisodeResult:
        ctx = self.ctx if greedy is None else dataclasses.replace(self.ctx, greedy=dict(greedy), held=held)
        read, write = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: play, report, leave without running the parent's exit handlers
            code = 0
            try:
                os.close(read)
                try:
                    payload: Any = play_task(self.session, ctx, policy, k, seed)
                except BaseException as err:  # noqa: BLE001 - reported to the parent, raised there
                    payload = RuntimeError(f"evaluation episode {policy} {k} (seed {seed}): "
                                           f"{type(err).__name__}: {err}")
                with os.fdopen(write, "wb") as out:
                    pickle.dump(payload, out)
            except BaseException:  # noqa: BLE001
                code = 1
            finally:
                os._exit(code)
        os.close(write)
        with os.fdopen(read, "rb") as inp:
            data = inp.read()
        _, status = os.waitpid(pid, 0)
        if not data:
            raise RuntimeError(f"evaluation episode {policy} {k} (seed {seed}) died (status {status})")
        result = pickle.loads(data)
        if isinstance(result, BaseException):
            raise result
        return result

    def close(self) -> None:
        self.session.close()


def _init(opener: Callable[[], Any], ctx: EvalContext) -> None:
    _WORKER["episodes"] = ForkedEpisodes(opener, ctx)


def _play(policy: str, k: int, seed: int, greedy: Mapping[str, str] | None,
          held: Persistence | None = None) -> EpisodeResult:
    result: EpisodeResult = _WORKER["episodes"].play(policy, k, seed, greedy, held)
    return result


def _shared(greedy: EpisodeResult) -> EpisodeResult:
    return dataclasses.replace(greedy, policy="reference", shared=True, fallbacks=0, wall=0.0)


class EpisodeRunner:
    """The episodes of one evaluation: played here, forked here, or in a pool of forking workers."""

    def __init__(self, session: Any, ctx: EvalContext, seeds: Sequence[int],
                 share: Callable[[EpisodeResult], bool], jobs: int, opener: Callable[[], Any] | None) -> None:
        self.session, self.ctx, self.seeds, self.share = session, ctx, list(seeds), share
        self.pool: ProcessPoolExecutor | None = None
        self.forked: ForkedEpisodes | None = None
        self.pending: set[Future[EpisodeResult]] = set()
        self.fixed = False  # the reference and random episodes are under way
        if opener is not None and can_fork() and self.seeds:
            if jobs > 1:
                mp = multiprocessing.get_context("fork")
                self.pool = ProcessPoolExecutor(max_workers=jobs, mp_context=mp, initializer=_init,
                                                initargs=(opener, ctx))
            else:
                self.forked = ForkedEpisodes(opener, ctx)

    def start_fixed(self) -> bool:
        """Submit the reference and random episodes now (a pool only; False: nothing started)."""
        if self.pool is None or self.fixed:
            return False
        for policy in ("random", "reference"):
            for k, s in enumerate(self.seeds):
                self.pending.add(self.pool.submit(_play, policy, k, s, None))
        self.fixed = True
        return True

    def finish(self, greedy: Mapping[str, str], held: Persistence | None = None) -> list[EpisodeResult]:
        """Every episode of the three policies (in no particular order); the workers are shut down.
        ``held``: how the greedy policy holds a state (its program's; None: it repeats its action)."""
        try:
            if self.pool is None:
                return self._serial(dict(greedy), held)
            return self._pooled(dict(greedy), held)
        finally:
            self.close()

    def close(self) -> None:
        if self.pool is not None:
            for fut in self.pending:
                fut.cancel()
            self.pool.shutdown(wait=True, cancel_futures=True)
            self.pool = None
        if self.forked is not None:
            self.forked.close()
            self.forked = None

    def _serial(self, greedy: dict[str, str], held: Persistence | None) -> list[EpisodeResult]:
        if self.forked is not None:
            forked = self.forked
            play: Callable[..., EpisodeResult] = lambda p, k, s: forked.play(p, k, s, greedy, held)  # noqa: E731
        else:
            ctx = dataclasses.replace(self.ctx, greedy=greedy, held=held)
            play = lambda p, k, s: play_task(self.session, ctx, p, k, s)  # noqa: E731
        results = [play(p, k, s) for p in ("greedy", "random") for k, s in enumerate(self.seeds)]
        for g in [r for r in results if r.policy == "greedy"]:
            results.append(_shared(g) if self.share(g) else play("reference", g.k, self.seeds[g.k]))
        return results

    def _pooled(self, greedy: dict[str, str], held: Persistence | None) -> list[EpisodeResult]:
        assert self.pool is not None
        pool = self.pool
        policies = ("greedy",) if self.fixed else ("greedy", "random")
        for policy in policies:
            for k, s in enumerate(self.seeds):
                self.pending.add(pool.submit(_play, policy, k, s, greedy if policy == "greedy" else None,
                                             held if policy == "greedy" else None))
        results: list[EpisodeResult] = []
        while self.pending:
            done, self.pending = wait(self.pending, return_when=FIRST_COMPLETED)
            for fut in done:
                r = fut.result()
                results.append(r)
                if r.policy != "greedy" or self.fixed:
                    continue
                if self.share(r):
                    results.append(_shared(r))
                else:
                    self.pending.add(pool.submit(_play, "reference", r.k, self.seeds[r.k], None))
        return results
