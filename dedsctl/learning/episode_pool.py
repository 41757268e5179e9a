"""Evaluation episodes, each played from the same unstepped simulator, in this process or in workers.

An evaluation episode must depend on its policy, index and seed alone, so that where and after what
it is played changes nothing.  A simulator that has stepped keeps traces of it that a reset cannot
reach (PyBullet's ``restoreState`` leaves the joint motors' last impulses and float32 link caches:
≈ 1e-5 rad an action later, which contact dynamics can amplify).  So each episode is played in a
*fork* of a process holding a session that was opened and never stepped (:class:`ForkedEpisodes`):
the child starts from a bit-identical copy of that simulator, plays, sends its result back and exits.
A fork of a 200 MB process costs milliseconds (pages are shared until written).

:func:`play_all` plays every greedy and random episode of an evaluation and, for each greedy one,
either takes it as the reference episode (when the reference provably repeats it) or plays the
reference too.  With ``jobs`` > 1 the episodes go to a pool of worker processes, each with its own
unstepped session opened from a :class:`SessionRecipe`; with 1, this process forks them.  Without
``fork`` (not POSIX) or without a recipe, episodes are played in the given session, in order.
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
    return hasattr(os, "fork") and "fork" in multiprocessing.get_all_start_methods()


class ForkedEpisodes:
    """An unstepped session; every episode is played in a fork of it, so none sees another's traces."""

    def __init__(self, opener: Callable[[], Any], ctx: EvalContext) -> None:
        self.session = opener()
        self.ctx = ctx

    def play(self, policy: str, k: int, seed: int) -> EpisodeResult:
        read, write = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: play, report, leave without running the parent's exit handlers
            code = 0
            try:
                os.close(read)
                try:
                    payload: Any = play_task(self.session, self.ctx, policy, k, seed)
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


def _play(policy: str, k: int, seed: int) -> EpisodeResult:
    result: EpisodeResult = _WORKER["episodes"].play(policy, k, seed)
    return result


def _shared(greedy: EpisodeResult) -> EpisodeResult:
    return dataclasses.replace(greedy, policy="reference", shared=True, fallbacks=0, wall=0.0)


def play_all(session: Any, ctx: EvalContext, seeds: Sequence[int], share: Callable[[EpisodeResult], bool],
             jobs: int, opener: Callable[[], Any] | None) -> list[EpisodeResult]:
    """Every episode of the three policies over ``seeds`` (in no particular order)."""
    first = [(p, k, s) for p in ("greedy", "random") for k, s in enumerate(seeds)]
    if not seeds:
        return []
    if opener is None or not can_fork():
        return _serial(lambda *t: play_task(session, ctx, *t), first, share, seeds)
    if jobs <= 1:
        forked = ForkedEpisodes(opener, ctx)
        try:
            return _serial(forked.play, first, share, seeds)
        finally:
            forked.close()
    results: list[EpisodeResult] = []
    mp = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(max_workers=jobs, mp_context=mp, initializer=_init,
                             initargs=(opener, ctx)) as pool:
        pending: set[Future[EpisodeResult]] = {pool.submit(_play, *t) for t in first}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                r = fut.result()
                results.append(r)
                if r.policy != "greedy":
                    continue
                if share(r):
                    results.append(_shared(r))
                else:
                    pending.add(pool.submit(_play, "reference", r.k, seeds[r.k]))
    return results


def _serial(play: Callable[[str, int, int], EpisodeResult], first: Sequence[tuple[str, int, int]],
            share: Callable[[EpisodeResult], bool], seeds: Sequence[int]) -> list[EpisodeResult]:
    results = [play(*t) for t in first]
    for g in [r for r in results if r.policy == "greedy"]:
        results.append(_shared(g) if share(g) else play("reference", g.k, seeds[g.k]))
    return results
