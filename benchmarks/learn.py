"""Benchmark of on-line learning: wall time per 100 transitions, activations/s, peak memory.

    python benchmarks/learn.py                    # learner overhead + the PyBullet quadruped
    python benchmarks/learn.py --steps 300        # more real transitions
    python benchmarks/learn.py --no-real          # learner overhead only (no simulator)
    python benchmarks/learn.py --experiment       # also time `dedsctl learn --trials 10 --jobs 2`

Two parts, so one can tell where time goes:

1. *learner overhead*: the quadruped's real supervisor with the tests' fake backend
   (dedsctl.backends.fake: a stochastic table lookup, ~µs per step), supervised
   (≈60 actions per state) and unsupervised (1885); this is the cost of choosing,
   updating and checkpointing, independent of physics;
2. *real backend*: the same learner on the PyBullet quadruped (DIRECT mode), when
   the backend imports.

Peak memory is the process's maximum resident set size (ru_maxrss), printed after
each part; the learner's own Python allocations are measured with tracemalloc.

The real part prints transitions and simulated seconds per wall second *and per CPU
second* of this process: the development machine has 2 cores shared by several jobs,
so wall figures mostly measure the neighbours and the CPU figures are the ones to
compare.  Issue 9 item 6, run back to back (before: main at a02addd run from an export
of that commit with this script,
``DEDSCTL_ROBOT_PATH=OLD/robots PYTHONPATH=OLD python benchmarks/learn.py --steps 100``;
after: this tree, ``python benchmarks/learn.py --steps 100``):

    load ~7.5, with 1/160 s, 30 iterations, 53 Hz in robot.yaml (measured, not adopted:
    docs/robot.md "Physics settings"):
      before: 3.53 transitions/s wall, 8.19 per CPU s; 7.65 sim s per CPU s; 224 sim steps each
      after:  9.15 transitions/s wall, 20.58 per CPU s; 18.81 sim s per CPU s; 146 sim steps each
    load ~14, today's physics (1/240 s, 100 iterations, 80 Hz), identical transitions:
      before: 1.32 transitions/s wall, 8.05 per CPU s; 7.52 sim s per CPU s
      after:  1.11 transitions/s wall, 8.39 per CPU s; 7.83 sim s per CPU s

The first pass of that item (main at dd93ff5 -> 100 iterations at 80 Hz, batched
kinematics) had gone from 4.43 to 6.80 transitions per CPU s at load ~8-12.  The per-tick
work on floats (main at 3dea68d -> branch qspeed; docs/robot.md "Where the time goes"), both
run at the same time with ``--steps 100 --overhead-steps 50``, load ~7-8:

      before: 0.98 transitions/s wall, 4.00 per CPU s; 3.74 sim s per CPU s; 224 sim steps each
      after:  1.13 transitions/s wall, 5.24 per CPU s; 4.88 sim s per CPU s (same transitions)
(docs/robot.md, "Physics settings" and "Measured", says what changed and why.)
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the fake backend lives with the tests, not in the product


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


METHOD: dict[str, str] = {}  # --explore / --plan of this benchmark run (default: the learner's defaults)


def _learner(backend, sup, supervised: bool, steps: int):
    from dedsctl.learning import ActionSpace, Learner, LearnerConfig, get_task

    cfg = LearnerConfig(steps=steps, supervised=supervised, **METHOD,
                        schedule={"decay_steps": max(1, steps // 2), "explore_until": None})
    return Learner(backend, ActionSpace(sup, supervised=supervised), get_task("turn-ccw"), cfg)


def overhead(sup, steps: int) -> None:
    from dedsctl.backends.fake import FakeBackend
    from dedsctl.learning import run as runmod

    print(f"learner overhead (fake backend, quadruped supervisor; {METHOD or 'default method'})")
    for supervised in (True, False):
        lr = _learner(FakeBackend(sup), sup, supervised, steps)
        tracemalloc.start()
        t0 = time.perf_counter()
        lr.run()
        dt = time.perf_counter() - t0
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        with tempfile.TemporaryDirectory() as d:
            t1 = time.perf_counter()
            runmod.checkpoint(Path(d), lr)
            ck = time.perf_counter() - t1
            size = (Path(d) / "checkpoint.json").stat().st_size
        fake = sum(r["wall_time"] for r in lr.records)
        print(
            f"  {'supervised  ' if supervised else 'unsupervised'}: {steps} steps in {dt:.2f} s "
            f"= {1e3 * (dt - fake) / steps:.3f} ms/step learner (+{1e3 * fake / steps:.3f} ms fake backend); "
            f"{steps / dt:.0f} steps/s; learner peak {peak / 2**20:.1f} MiB; "
            f"checkpoint {ck * 1e3:.0f} ms, {size / 1e3:.0f} kB"
        )
    print(f"  peak RSS so far {_rss_mb():.0f} MiB")


#: the paper's experiment (issue 9 item 6): 10 trials of 1500 transitions on 2 cores
FLOOR_TRIALS, FLOOR_STEPS, FLOOR_JOBS = 10, 1500, 2


class _PhysicsClock:
    """Within the block, the CPU time spent inside ``pybullet.stepSimulation`` (the physics alone).

    Why: item 6's budget is wall time on two cores, and the part no Python work of ours can remove is
    the simulator's own step at the physics settings docs/robot.md justifies (1/240 s, 100 solver
    iterations); timing that part alone turns "10 minutes" into a floor one can check."""

    def __init__(self) -> None:
        self.calls, self.cpu = 0, 0.0

    def __enter__(self) -> _PhysicsClock:
        from dedsctl.backends.pybullet._pb import pb

        self._pb, self._step = pb, pb.stepSimulation
        clock, step = time.process_time, self._step

        def timed(*args, **kwargs):
            t = clock()
            try:
                return step(*args, **kwargs)
            finally:
                self.cpu += clock() - t
                self.calls += 1

        pb.stepSimulation = timed
        return self

    def __exit__(self, *exc) -> None:
        self._pb.stepSimulation = self._step


def real(sup, steps: int, supervised: bool) -> None:
    try:
        from dedsctl.backends.pybullet import make_backend
    except ImportError as err:
        print(f"real backend: not available ({err})")
        return
    t0 = time.perf_counter()
    be = make_backend(robot="quadruped", spec=sup.spec, seed=0, gui=False)
    t_make = time.perf_counter() - t0
    lr = _learner(be, sup, supervised, steps)
    physics = _PhysicsClock()
    try:
        with physics:
            t0, c0 = time.perf_counter(), time.process_time()
            lr.run()
            dt, cpu = time.perf_counter() - t0, time.process_time() - c0
    finally:
        be.close()
    recs = lr.records
    ctrl = 0
    for r in recs:
        ctrl += len(lr.actions.composite(r["action"]).controllers)
    sim = sum(r["sim_steps"] for r in recs)
    backend_t = sum(r["wall_time"] for r in recs)
    print(f"real backend (PyBullet DIRECT, {'supervised' if supervised else 'no supervisor'}; "
          f"make_backend {t_make:.2f} s)")
    print(f"  {len(recs)} transitions in {dt:.1f} s: {100 * dt / len(recs):.2f} s per 100 transitions "
          f"({100 * backend_t / len(recs):.2f} s in backend.execute)")
    sim_s = sim * be.world.time_step
    print(f"  {len(recs) / dt:.2f} transitions/s wall, {len(recs) / cpu:.2f} per CPU s "
          f"({cpu:.1f} s CPU: on a shared machine the CPU figure is the comparable one); "
          f"{sim_s / dt:.2f} sim s per wall s, {sim_s / cpu:.2f} per CPU s")
    print(f"  {ctrl / dt:.2f} controller activations/s "
          f"({ctrl / len(recs):.2f} controllers per action), {sim / dt:.0f} sim steps/s, "
          f"{sim / len(recs):.0f} sim steps per transition")
    per_step = physics.cpu / max(1, physics.calls)
    floor = FLOOR_TRIALS * FLOOR_STEPS * (sim / len(recs)) * per_step / FLOOR_JOBS
    print(f"  physics alone (pybullet.stepSimulation): {physics.cpu:.1f} of {cpu:.1f} CPU s "
          f"({100 * physics.cpu / cpu:.0f} %), {1e3 * per_step:.3f} ms per step over {physics.calls} steps")
    print(f"  floor of the paper's experiment from physics alone ({FLOOR_TRIALS} trials x {FLOOR_STEPS} "
          f"transitions at this many sim steps each, {FLOOR_JOBS} cores): "
          f"{floor:.0f} s = {floor / 60:.1f} min")
    print(
        f"  safety violations {sum(r['safety_violation'] for r in recs)}, "
        f"falls {sum(r.get('fell', False) for r in recs)}, "
        f"timeouts {sum(not r['converged'] for r in recs)}; "
        f"mean yaw {sum(r['yaw_change'] for r in recs) / len(recs):+.3f} rad/step"
    )
    print(f"  peak RSS {_rss_mb():.0f} MiB")


def experiment(trials: int, jobs: int, steps: int | None) -> None:
    with tempfile.TemporaryDirectory() as d:
        cmd = [
            str(Path(sys.executable).parent / "dedsctl"),
            "learn",
            "--robot",
            "quadruped",
            "--trials",
            str(trials),
            "--jobs",
            str(jobs),
            "--out",
            str(Path(d) / "trials"),
            "-q",
        ]
        if steps:
            cmd += ["--steps", str(steps)]
        t0 = time.perf_counter()
        res = subprocess.run(cmd, capture_output=True, text=True, check=False)
        dt = time.perf_counter() - t0
    print(f"experiment: {' '.join(cmd[1:])}: {dt:.0f} s wall (exit {res.returncode})")
    print(res.stdout)
    if res.returncode:
        print(res.stderr[-2000:])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100, help="real-backend transitions")
    ap.add_argument("--overhead-steps", type=int, default=2000)
    ap.add_argument("--no-real", action="store_true")
    ap.add_argument("--no-supervisor", action="store_true", help="real backend without the supervisor")
    ap.add_argument("--experiment", action="store_true", help="time the 10-trial experiment")
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--experiment-steps", type=int, default=None)
    ap.add_argument("--explore", choices=["egreedy", "rmax", "ucb"], help="learner exploration [default]")
    ap.add_argument("--plan", choices=["none", "vi", "sweep"], help="learner planning [default]")
    args = ap.parse_args()
    METHOD.update({k: v for k, v in (("explore", args.explore), ("plan", args.plan)) if v})
    from dedsctl.spec import load_spec
    from dedsctl.synthesis import synthesize

    sup = synthesize(load_spec(ROOT / "specs" / "quadruped.yaml"))
    overhead(sup, args.overhead_steps)
    if not args.no_real:
        real(sup, args.steps, not args.no_supervisor)
    if args.experiment:
        experiment(args.trials, args.jobs, args.experiment_steps)


if __name__ == "__main__":
    main()
