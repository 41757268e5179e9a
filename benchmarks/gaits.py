"""Rotation per transition of a hand-written gait in PyBullet, per seed, with its safety violations.

Runs ``run_gait`` (the entry actions, then ``--cycles`` cycles of the gait; the supervisor
must enable every action) on a fresh backend per seed and prints rad/transition over the
cycles, the violations (an inadmissible next state or a fall), transitions that left the
written cycle, the largest tilt and the per-transition yaw changes.  ``--set KEY=VALUE``
overrides a robot setting (e.g. ``retarget_footholds=false``: the former default).
Usage: ``python benchmarks/gaits.py [--gait turn-ccw] [--cycles 12] [--seeds 0,1,2] [--set K=V]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from dedsctl.backends.gaits import load_gait, run_gait
from dedsctl.backends.pybullet import make_backend
from dedsctl.packaged import packaged_spec
from dedsctl.spec import load_spec
from dedsctl.synthesis import synthesize


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--gait", default="turn-ccw")
    ap.add_argument("--cycles", type=int, default=12)
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="robot setting override, VALUE as JSON (true, 0.05, ...)")
    args = ap.parse_args()
    settings = {k: json.loads(v) for k, v in (kv.split("=", 1) for kv in args.set)}
    sup = synthesize(load_spec(packaged_spec("quadruped")))
    gait = load_gait(args.gait)
    rates = []
    for seed in (int(s) for s in args.seeds.split(",")):
        t0 = time.perf_counter()
        be = make_backend(spec=sup.spec, seed=seed, settings=settings or None)
        try:
            run = run_gait(be, sup, gait, cycles=args.cycles)
        finally:
            be.close()
        tilt = max((r.diagnostics["max_tilt"] for r in run.results), default=0.0)
        rates.append(run.rad_per_step)
        print(
            f"seed {seed}: {run.rad_per_step:+.3f} rad/transition over {run.cycle_actions} transitions, "
            f"{run.violations(sup)} violations, {run.off_cycle(gait)} off-cycle, max tilt {tilt:.3f} rad, "
            f"stopped: {run.stopped or 'no'} ({time.perf_counter() - t0:.0f} s)"
        )
        yaws = " ".join(f"{r.yaw_change:+.3f}" for r in run.results[run.entry_actions :])
        print("  yaw per transition:", yaws)
    mean = statistics.fmean(rates)
    print(f"{args.gait} {settings or ''}: mean {mean:+.3f} rad/transition over {len(rates)} seeds")


if __name__ == "__main__":
    main()
