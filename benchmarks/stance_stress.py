"""Random supervised actions biased towards conditioning: do stable tripods survive?

Each step picks a supervisor-enabled action at random; half the time among those with a
conditioning controller, and at a state with one stable tripod mostly one with
conditioning as primary (the long turns that once lost the last tripod); at two-tripod
states sometimes a contact-primary action (which leads to one-tripod states).  Per action
it records the smallest support margin of each tripod stable at its start, the control
ticks whose instantaneous state was unsafe (``unsafe_ticks``) and whether the observed
next state is a violation (inadmissible, or a fall; the robot is then reset).  Prints the
notable actions (a violation, an unsafe tick, a margin under 16 mm) and a summary per seed.
Usage: ``python benchmarks/stance_stress.py [--actions 200] [--seeds 32,33] [--set K=V]``.
"""

from __future__ import annotations

import argparse
import json
import random
import time

from dedsctl.backends.pybullet import make_backend
from dedsctl.packaged import packaged_spec
from dedsctl.spec import load_spec
from dedsctl.synthesis import synthesize

TRIPODS = ((1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2))  # p1..p4 of specs/quadruped.yaml


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--actions", type=int, default=200)
    ap.add_argument("--seeds", default="32,33")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args()
    settings = {k: json.loads(v) for k, v in (kv.split("=", 1) for kv in args.set)}
    sup = synthesize(load_spec(packaged_spec("quadruped")))
    total = 0
    for seed in (int(s) for s in args.seeds.split(",")):
        rng = random.Random(seed)
        be = make_backend(spec=sup.spec, seed=seed, settings=settings or None)
        state, violations, unsafe_actions, t0 = be.observe().state, 0, 0, time.perf_counter()
        for k in range(args.actions):
            enabled = sup.enabled(state)
            if rng.random() < 0.5:
                turning = [a for a in enabled if any(c.law == "conditioning" for c in a.controllers)]
                enabled = turning or enabled
            action = rng.choice(enabled)
            stable = [p for p in range(4) if state[p] == "1"]
            prim = "conditioning" if len(stable) == 1 and rng.random() < 0.8 else None
            prim = "contact" if len(stable) == 2 and rng.random() < 0.3 else prim
            chosen = [a for a in sup.enabled(state) if a.controllers[0].law == prim]
            action = rng.choice(chosen) if chosen else action
            mins = {p: 1.0 for p in stable}

            def watch(s, mins=mins, body=be.body):  # noqa: ANN001, ANN202 - a tick observer
                for p in mins:
                    mins[p] = min(mins[p], body.support_margin(TRIPODS[p], s))

            with be.observing(watch):
                r = be.execute(action)
            bad = (not sup.is_admissible(r.next_state)) or r.fell
            ticks = r.diagnostics["unsafe_ticks"]
            violations += bad
            unsafe_actions += ticks > 0
            if bad or ticks or (mins and max(mins.values()) < 0.016):
                margins = {f"p{p + 1}": round(m, 4) for p, m in mins.items()}
                print(f"  seed {seed} #{k} {state} {action.name} -> {r.next_state}: violation {bad}, "
                      f"unsafe ticks {ticks}, yaw {r.yaw_change:+.3f}, min margins {margins}")
            state = be.reset(seed * 1000 + k).state if bad else r.next_state
        be.close()
        total += violations
        print(f"seed {seed}: {args.actions} actions, {violations} violations, {unsafe_actions} actions with "
              f"unsafe ticks ({time.perf_counter() - t0:.0f} s)")
    print("total violations", total)


if __name__ == "__main__":
    main()
