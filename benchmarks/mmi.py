"""Train one Dexter stage with the MMI and print what it learned (docs/mmi.md).

    python benchmarks/mmi.py --stage 1 [--episodes 25] [--cap 20] [--seed 0] [--scope episode|lifetime]
                             [--pay-programs] [--replay experience|backward|none] [--program NAME=RUN]
                             [--out program.json] [--verbose]

Prints per episode (achievable, actions, reward, rewarded, success, the paid events), then the wall time,
the rewarded and successful episodes, the program outcomes, the goal's p-hat and the greedy policy.  The
stages use the reference programs of robots/dexter/programs.yaml as actions unless ``--program`` replaces
one with a learned program.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dedsctl.backends.programs import load_programs  # noqa: E402
from dedsctl.learning.episodic import EpisodeRecord, EpisodicSettings, load_stage, train  # noqa: E402
from dedsctl.learning.programfile import resolve_program_arg, write_program  # noqa: E402
from dedsctl.robots.dexter.session import DexterSession  # noqa: E402
from dedsctl.robots.dexter.settings import load_settings  # noqa: E402

DEXTER = ROOT / "robots" / "dexter"


def evaluate(session: DexterSession, stage, result, n: int, cap: int) -> None:
    """The frozen greedy policy (as program.json would run it) on ``n`` achievable fresh episodes (seeds
    10_000 + k, disjoint from training's): successes and mean actions."""
    import tempfile

    from dedsctl.learning.programfile import read_program

    with tempfile.TemporaryDirectory() as tmp:
        prog = read_program(write_program(Path(tmp) / "program.json", stage, result,
                                          repeat=result.persistence.repeat,
                                          alternatives=result.persistence.alternatives))
    wins, actions, k = 0, [], 0
    while len(actions) < n:
        seed, k = 10_000 + k, k + 1
        if not session.reset(seed).achievable:
            continue
        state, steps = session.observe(stage.predicates), 0
        while steps < cap and state[stage.goal] != "1":
            choice = prog.choose(state)
            if choice is None:
                break
            session.execute(choice)
            steps += 1
            state = session.observe(stage.predicates)
        wins += state[stage.goal] == "1"
        actions.append(steps)
        print(f"  eval seed {seed}: success {state[stage.goal] == '1'} in {steps} actions", flush=True)
    print(f"greedy evaluation: {wins}/{n} achievable episodes succeeded, mean {sum(actions) / n:.2f} actions")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--stage", type=int, choices=(1, 2, 3), required=True)
    ap.add_argument("--episodes", type=int, default=25)
    ap.add_argument("--cap", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scope", default="episode", choices=("episode", "lifetime"))
    ap.add_argument("--pay-programs", action="store_true", help="the former reading: outcomes pay")
    ap.add_argument("--replay", default="experience", choices=("experience", "backward", "none"),
                    help="episode replay")
    ap.add_argument("--program", action="append", default=[], help="NAME=RUN: a learned program replaces one")
    ap.add_argument("--out", help="write the learned program.json here")
    ap.add_argument("--verbose", action="store_true", help="every step of every episode")
    ap.add_argument(
        "--eval", type=int, default=0, help="then run the frozen greedy policy on N achievable episodes"
    )
    args = ap.parse_args()

    programs = load_programs(DEXTER / "programs.yaml")
    for arg in args.program:
        prog = resolve_program_arg(arg)
        programs[prog.name] = prog
    spec = ROOT / "specs" / f"dexter-stage{args.stage}.yaml"
    stage = load_stage(spec, programs, DEXTER / "programs.yaml")
    settings = EpisodicSettings(
        episodes=args.episodes, cap=args.cap, catalog_scope=args.scope, pay_programs=args.pay_programs,
        replay=args.replay,
    )
    session = DexterSession(load_settings(DEXTER / "robot.yaml"), stage.number, programs)

    def show(r: EpisodeRecord) -> None:
        paid = [
            (e["configuration"], e["entity"], e["depth"], e["reward"])
            for s in r.steps
            for e in s["events"]
            if e["reward"]
        ]
        print(
            f"episode {r.episode:3d} achievable {r.achievable!s:5s} actions {r.actions:2d} "
            f"reward {r.reward:4.1f} rewarded {r.rewarded!s:5s} success {r.success!s:5s} paid {paid}",
            flush=True,
        )
        if args.verbose:
            for s in r.steps:
                print(f"    {s['state']} --{s['action']}--> {s['next']}  r={s['reward']} {s['entity']}")

    t0 = time.perf_counter()
    try:
        result = train(session, stage, settings, args.seed, on_episode=show)
        wall = time.perf_counter() - t0
        if args.eval:
            evaluate(session, stage, result, args.eval, args.cap)
    finally:
        session.close()
    eps = result.episodes
    ach = [e for e in eps if e.achievable]
    print(f"stage {stage.number} ({stage.name}), {len(eps)} episodes, seed {args.seed}: wall {wall:.1f} s")
    n = len(eps)
    print(
        f"rewarded {sum(e.rewarded for e in eps)}/{n}; success {sum(e.success for e in eps)}/{n} "
        f"(achievable {sum(e.success for e in ach)}/{len(ach)}); actions {sum(e.actions for e in eps)}; "
        f"safety violations {sum(e.safety_violations for e in eps)}"
    )
    print(f"program outcomes {result.program_outcomes}; goal p-hat counts {result.goal_outcomes}")
    print("greedy policy:")
    for s, a in sorted(result.greedy.items()):
        row = ", ".join(f"{b}: {v:.3f}" for b, v in result.q[s].items())
        print(f"  {s} -> {a}    [{row}]")
    if args.out:
        held = result.persistence
        path = write_program(args.out, stage, result, repeat=held.repeat, alternatives=held.alternatives)
        print(f"wrote {path}")
    print(
        json.dumps(
            {"stage": stage.number, "wall": round(wall, 1), "greedy": result.greedy}, ensure_ascii=False
        )
    )


if __name__ == "__main__":
    main()
