#!/usr/bin/env python3
"""Dexter figures: closed-loop speed, the reference programs against random actions, the held grasp.

    python benchmarks/dexter.py perf                 # closed-loop steps/s, actions/s, peak memory
    python benchmarks/dexter.py programs --episodes 50 [--stages 1 2 3] [--policy program|random] [--cap N]
    python benchmarks/dexter.py grasp --trials 20    # ReachGrab, then cond moves the ball 0.3 m
    python benchmarks/dexter.py profile --stages 1 --episodes 6 --eval-episodes 6   # cProfile of a stage
    python benchmarks/dexter.py sequence --episodes 8 --mode table \
        --actions "grab ◁ reach; SaccadeTrack; reach; grab"   # fixed stage-2 actions, per presentation
    python benchmarks/dexter.py inspect --episodes 20 [--reachgrab C/trial-01/stage-2-ReachGrab]
                                                    # stage 3: each law action once the ball is held

``programs`` runs, per stage, ``--episodes`` *achievable* seeded episodes (the experimenter's draw is
made first; episodes that do not present what the goal needs are skipped and counted) with the
reference program of that stage or with random actions from its action set, and prints the success
rate, mean actions and safety violations.  ``grasp`` counts the trials in which, after the reference
ReachGrab grasps the ball on the table, cond moves it at least 0.3 m in the world while its offset in
the hand frame changes by at most 1 cm.  ``profile`` runs one stage's MMI training and then its
evaluation (greedy, reference and random, played in this process so the profiler sees them) under
cProfile and prints, for each, the physics steps, control ticks and actions, the calls of the costly
bindings (stepSimulation, rayTestBatch, getCameraImage) and the functions with the most own time.
``sequence`` plays a fixed list of stage-2 actions (``;``-separated; ``reach``, ``grab`` and ``grab ◁
reach`` stand for the left arm's and hand's laws) in ``--episodes`` achievable episodes of one
presentation ``--mode`` (table or handed), stopping at a grasp, and prints each episode's states, the
entity each action acted on, the largest fingertip force and how far the arm's position reference
stands ahead of its joints after each action, then how many episodes ended in a grasp.
``inspect`` takes stage 3's table presentations in which the reference ReachGrab (or, with
``--reachgrab``, a curriculum's learned one) holds the ball, prints how far the grasp turned the ball's
blue patch, and runs, from that same held state (the same episode seeds for every action), each of
stage 3's four law actions once: per action, the episodes in which track(blue) reached 1 (the MMI's
paid event), the end states, how often the action ended at its primary's convergence event, and the
simulated seconds it took -- the figures behind docs/results.md's account of why the two composites of
cond and track(blue) pay alike here and differ only in time, and of learned grasps that roll the ball.
"""

from __future__ import annotations

import argparse
import resource
import time
from collections import Counter
from pathlib import Path

import numpy as np

from dedsctl.backends.episodes import Chooser, Stage
from dedsctl.backends.programs import load_programs
from dedsctl.robots.dexter.session import DexterSession
from dedsctl.robots.dexter.settings import load_settings

DEXTER = Path(__file__).resolve().parents[1] / "robots" / "dexter"
STAGES = {1: "SaccadeTrack", 2: "ReachGrab", 3: "VisualInspect"}


def programs_figures(
    stages: list[int], episodes: int, policy: str, seed: int, cap: int | None = None
) -> None:
    settings = load_settings(DEXTER / "robot.yaml")
    programs = load_programs(DEXTER / "programs.yaml")
    for number in stages:
        prog = programs[STAGES[number]]
        stage = Stage(number, prog)
        chooser = Chooser(f"program:{prog.name}" if policy == "program" else "random", programs, stage, seed)
        session = DexterSession(settings, number, programs)
        done = skipped = successes = actions_total = 0
        modes: dict[str, list[int]] = {}
        t0 = time.perf_counter()
        ep = 0
        while done < episodes:
            presentation = session.reset(seed * 100_000 + ep)
            ep += 1
            if not presentation.achievable:
                skipped += 1
                continue
            state = session.observe(prog.state)
            n = 0
            while n < (cap or prog.cap) and state[prog.goal] != "1":
                action, _ = chooser(state)
                if action is None:
                    break
                session.execute(action)
                n += 1
                state = session.observe(prog.state)
            ok = state[prog.goal] == "1"
            successes += ok
            actions_total += n
            modes.setdefault(presentation.mode, [0, 0])
            modes[presentation.mode][0] += ok
            modes[presentation.mode][1] += 1
            done += 1
        session.close()
        wall = time.perf_counter() - t0
        per_mode = ", ".join(f"{m} {s}/{t}" for m, (s, t) in sorted(modes.items()))
        print(
            f"stage {number} {policy:7s}: success {successes}/{done} = {successes / done:.2f} of achievable "
            f"episodes ({per_mode}); mean actions {actions_total / done:.2f}; "
            f"{skipped} not achievable, skipped; 0 safety violations (the stage specs have no safety "
            f"constraints); {wall:.0f} s"
        )


def grasp_figures(trials: int, seed: int) -> None:
    settings = load_settings(DEXTER / "robot.yaml")
    programs = load_programs(DEXTER / "programs.yaml")
    session = DexterSession(settings, 3, programs)
    held = moved_enough = attempts = 0
    changes = []
    ep = 0
    while attempts < trials:
        presentation = session.reset(seed * 100_000 + ep)
        ep += 1
        if presentation.mode != "table":
            continue
        attempts += 1
        out = session.run_program("ReachGrab")
        if out["outcome"] != "1":
            print(f"trial {attempts}: ReachGrab ended {out['outcome']}")
            continue
        s0 = session.world.snapshot()
        off0 = s0.hand_rot.T @ (s0.ball_pos - s0.hand_pos)
        for _ in range(4):
            session.execute("cond(saturated)->left_arm")
            s1 = session.world.snapshot()
            if np.linalg.norm(s1.ball_pos - s0.ball_pos) >= 0.3:
                break
        s1 = session.world.snapshot()
        off1 = s1.hand_rot.T @ (s1.ball_pos - s1.hand_pos)
        moved = float(np.linalg.norm(s1.ball_pos - s0.ball_pos))
        change = float(np.linalg.norm(off1 - off0))
        changes.append(change)
        ok_move = moved >= 0.3
        moved_enough += ok_move
        held += ok_move and change <= 0.01
        print(
            f"trial {attempts}: ball moved {moved:.3f} m, offset in the hand changed {1000 * change:.1f} mm"
        )
    session.close()
    print(
        f"grasp held while cond moved the ball >= 0.3 m: {held}/{trials} trials "
        f"(moved >= 0.3 m in {moved_enough}); offset change median {1000 * np.median(changes):.1f} mm, "
        f"max {1000 * max(changes):.1f} mm"
    )


def perf_figures(seed: int) -> None:
    settings = load_settings(DEXTER / "robot.yaml")
    programs = load_programs(DEXTER / "programs.yaml")
    session = DexterSession(settings, 2, programs)
    t0 = time.perf_counter()
    for _ in range(2000):
        session.world.step(1)
    raw = 2000 / (time.perf_counter() - t0)
    rng = np.random.default_rng(seed)
    actions = programs["ReachGrab"].actions[:4]
    n_actions, t0 = 0, time.perf_counter()
    session.reset(seed)
    start_steps = session.sim_steps
    for _ in range(30):
        session.execute(actions[int(rng.integers(len(actions)))])
        n_actions += 1
    wall = time.perf_counter() - t0
    steps = session.sim_steps - start_steps
    session.close()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(
        f"raw physics {raw:.0f} steps/s; closed loop {steps / wall:.0f} steps/s "
        f"({n_actions / wall:.2f} actions/s over {n_actions} random stage-2 actions); max RSS {rss:.0f} MB"
    )


def _calls(stats, name: str) -> tuple[int, float]:
    """Calls and own seconds of every profiled function whose name contains ``name``."""
    n, t = 0, 0.0
    for (_, _, fn), (_, nc, tt, _, _) in stats.stats.items():
        if name in fn:
            n, t = n + nc, t + tt
    return n, t


def _report(label: str, prof, wall: float, steps: int, actions: int, top: int) -> None:
    import pstats

    stats = pstats.Stats(prof)
    total = sum(v[2] for v in stats.stats.values())
    step_n, step_t = _calls(stats, "stepSimulation")
    ticks, _ = _calls(stats, "_tick")
    snaps, snap_t = _calls(stats, "snapshot")
    rays, ray_t = _calls(stats, "rayTestBatch")
    renders, render_t = _calls(stats, "getCameraImage")
    print(f"{label}: {wall:.1f} s wall; {steps} physics steps ({step_n} stepSimulation calls, {step_t:.1f} s "
          f"= {100 * step_t / max(total, 1e-9):.0f} % of profiled time); {actions} actions of the level, "
          f"{steps / max(actions, 1):.0f} steps per action; {ticks} control ticks in actions; "
          f"{snaps} snapshots ({snap_t:.1f} s own); {rays} ray batches ({ray_t:.1f} s); "
          f"{renders} renders ({render_t:.1f} s)")
    stats.sort_stats("tottime").print_stats(top)


def profile_figures(stages: list[int], episodes: int, eval_episodes: int, seed: int, top: int) -> None:
    import cProfile

    from dedsctl.learning.episode_eval import EvalSettings, evaluate_stage
    from dedsctl.learning.episodic import EpisodicSettings, load_stage, train

    settings = load_settings(DEXTER / "robot.yaml")
    programs = load_programs(DEXTER / "programs.yaml")
    for number in stages:
        prog = programs[STAGES[number]]
        learning = load_stage(DEXTER / prog.spec, programs, DEXTER / "programs.yaml")
        session = DexterSession(settings, number, programs)
        prof = cProfile.Profile()
        t0, s0 = time.perf_counter(), session.sim_steps
        prof.enable()
        result = train(session, learning, EpisodicSettings(episodes=episodes), seed)
        prof.disable()
        acts = sum(e.actions for e in result.episodes)
        _report(f"stage {number} training ({episodes} episodes)", prof, time.perf_counter() - t0,
                session.sim_steps - s0, acts, top)
        prof = cProfile.Profile()
        t0, s0 = time.perf_counter(), session.sim_steps
        prof.enable()
        out = evaluate_stage(session, Stage(number, prog), result.greedy, learning.supervisor, seed,
                             EvalSettings(episodes=eval_episodes, cap=prog.cap))
        prof.disable()
        acts = sum(round(out[k]["mean_actions"] * out[k]["episodes"]) for k in ("greedy_eval", "random_eval"))
        acts += round(out["reference_eval"]["mean_actions"] * out["reference_eval"]["episodes"])
        shared = out["reference_eval"].get("shared_with_greedy", 0)
        _report(f"stage {number} evaluation (3 x {eval_episodes} episodes, {out['greedy_eval']['drawn']} "
                f"seeds drawn, {shared} reference episodes shared)",
                prof, time.perf_counter() - t0, session.sim_steps - s0, acts, top)
        session.close()


def _stage2_action(short: str) -> str:
    names = {"reach": "reach(left_arm)->left_arm", "grab": "grab(left_hand)->left_hand"}
    return " ◁ ".join(names.get(part.strip(), part.strip()) for part in short.split("◁"))


def sequence_figures(actions: list[str], episodes: int, mode: str | None, seed: int) -> None:
    settings = load_settings(DEXTER / "robot.yaml")
    programs = load_programs(DEXTER / "programs.yaml")
    prog = programs["ReachGrab"]
    session = DexterSession(settings, 2, programs)
    done = grasps = ep = 0
    while done < episodes:
        presentation = session.reset(seed * 100_000 + ep)
        ep += 1
        if not presentation.achievable or (mode and presentation.mode != mode):
            continue
        done += 1
        state = session.observe(prog.state)
        trace = ["".join(state.values())]
        for action in actions:
            result = session.execute(action)
            if "program" in result:
                last = [step["result"] for step in result["steps"] if "controllers" in step["result"]][-1:]
                entities = [c["entity"] for r in last for c in r["controllers"]]
            else:
                entities = [c["entity"] for c in result["controllers"]]
            state = session.observe(prog.state)
            acted = ", ".join(str(e) for e in entities)
            snap = session.world.snapshot()
            arm = session.world.columns["left_arm"]
            lead = float(np.abs(session.runtime.command.q_ref[arm] - snap.q[arm]).max())
            force = float(np.max(snap.fingertip_forces))
            code = "".join(state.values())
            name = action.split("(")[0]
            trace.append(f"{name} [{acted}] {code} ({force:.0f} N, arm ref {lead:.2f} rad ahead)")
            if state[prog.goal] == "1":
                break
        grasps += state[prog.goal] == "1"
        print(f"{presentation.mode:6s} " + " -> ".join(trace), flush=True)
    session.close()
    print(f"{grasps} of {done} {mode or 'achievable'} episodes ended in a grasp")


STAGE3_LAWS = (
    "cond(saturated)->left_arm ◁ track(blue)->head",
    "track(blue)->head ◁ cond(saturated)->left_arm",
    "cond(saturated)->left_arm",
    "track(blue)->head",
)


def inspect_figures(episodes: int, seed: int, reachgrab: Path | None = None) -> None:
    settings = load_settings(DEXTER / "robot.yaml")
    programs = load_programs(DEXTER / "programs.yaml")
    if reachgrab is not None:  # a stage-2 run: its learned ReachGrab, and the SaccadeTrack it ran
        from dedsctl.learning.programfile import read_program

        programs = {**programs, "ReachGrab": read_program(reachgrab / "program.json"),
                    "SaccadeTrack": read_program(reachgrab.parent / "stage-1-SaccadeTrack" / "program.json")}
    prog = programs["VisualInspect"]
    goal = [b.name for b in prog.state].index(prog.goal)
    session = DexterSession(settings, 3, programs)
    dt = settings.time_step

    def code() -> str:
        st = session.observe(prog.state)
        return "".join(st[b.name] for b in prog.state)

    held_seeds: list[int] = []  # episodes whose table presentation ReachGrab grasps
    turned: list[float] = []  # how far the grasp turned the patch's normal (the ball's +x axis), degrees
    ep = tables = 0
    while len(held_seeds) < episodes and tables < 4 * episodes:
        ep_seed = seed * 100_000 + ep
        ep += 1
        if session.reset(ep_seed).mode != "table":
            continue
        tables += 1
        normal = session.world.snapshot().ball_rot[:, 0].copy()
        if session.run_program("ReachGrab")["outcome"] == "1" and code()[goal] != "1":
            held_seeds.append(ep_seed)
            now = session.world.snapshot().ball_rot[:, 0]
            turned.append(float(np.degrees(np.arccos(np.clip(normal @ now, -1.0, 1.0)))))
    if not held_seeds:
        print(f"ReachGrab held none of {tables} table presentations")
        session.close()
        return
    print(f"{len(held_seeds)} of {tables} table presentations held by ReachGrab "
          f"({'reference' if reachgrab is None else reachgrab}); the grasp turned the patch's normal by a "
          f"median {np.median(turned):.0f}° (over 45° in {sum(t > 45 for t in turned)})")
    episodes = len(held_seeds)
    for action in STAGE3_LAWS:
        paid = converged = 0
        seconds, ends = [], Counter()
        for ep_seed in held_seeds:
            session.reset(ep_seed)
            session.run_program("ReachGrab")
            before = session.sim_steps
            result = session.execute(action)
            seconds.append((session.sim_steps - before) * dt)
            end = code()
            ends[end] += 1
            paid += end[goal] == "1"
            converged += bool(result["converged"])
        top = ", ".join(f"{s} {n}" for s, n in ends.most_common())
        print(f"{_short(action):28s} track(blue) 1 in {paid}/{episodes}; ended at its primary's convergence "
              f"{converged}/{episodes}; {np.mean(seconds):.2f} ± {np.std(seconds):.2f} s simulated; "
              f"ends: {top}")
    session.close()


def _short(action: str) -> str:
    return " ◁ ".join(part.split("->")[0].strip() for part in action.split("◁"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", choices=["perf", "programs", "grasp", "profile", "sequence", "inspect"])
    ap.add_argument("--eval-episodes", type=int, default=6, help="profile: achievable evaluation episodes")
    ap.add_argument("--top", type=int, default=15, help="profile: functions listed")
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--stages", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--policy", choices=["program", "random"], default="program")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cap", type=int, default=None, help="actions per episode (default: the program's, 20)")
    ap.add_argument("--actions", default="SaccadeTrack; reach; grab", help="sequence: ';'-separated actions")
    ap.add_argument("--mode", choices=["table", "handed"], default=None, help="sequence: the presentations")
    ap.add_argument("--reachgrab", type=Path, default=None,
                    help="inspect: a curriculum's stage-2 run directory whose learned ReachGrab to use")
    args = ap.parse_args()
    if args.what == "perf":
        perf_figures(args.seed)
    elif args.what == "profile":
        profile_figures(args.stages, args.episodes, args.eval_episodes, args.seed, args.top)
    elif args.what == "sequence":
        actions = [_stage2_action(a) for a in args.actions.split(";")]
        sequence_figures(actions, args.episodes, args.mode, args.seed)
    elif args.what == "inspect":
        inspect_figures(args.episodes, args.seed, args.reachgrab)
    elif args.what == "programs":
        programs_figures(args.stages, args.episodes, args.policy, args.seed, args.cap)
    else:
        grasp_figures(args.trials, args.seed)


if __name__ == "__main__":
    main()
