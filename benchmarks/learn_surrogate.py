"""Learning on a surrogate of the physics: the quadruped's recorded transitions, re-sampled.

    python benchmarks/learn_surrogate.py /tmp/t10                       # default method, 40 seeds
    python benchmarks/learn_surrogate.py /tmp/t10 --methods all --seeds 40 --jobs 2
    python benchmarks/learn_surrogate.py /tmp/t10 --task turn-cw --transfer   # item 5 on the surrogate

Why: a 1500-step physics trial costs 2-3 CPU minutes, so comparing exploration methods over
many seeds in physics is out of reach; the learner's own work is a few ms per step.  The
surrogate is the *empirical* process of recorded physics runs (every ``metrics.json`` step
record under the given run directories, pooled): executing action a in state x draws one
recorded step of (x, a) -- its outcome y, its measured yaw change, height, tilt and fall flag
together -- so the transition frequencies *and* the reward noise of each (x, a, y) are the
measured ones, not their means.  The physics is not Markov in the predicate state: a leg
moves from the posture the previous action left, so the same (x, a) turns 0.39 ± 0.01 rad
inside the gait cycle and anything from −0.02 to 0.5 when entered from elsewhere.  So the
draw is conditioned on a coarse context, as recorded: whether the previous step turned at
least ``TURNED`` rad (the legs are then in a turning posture, whichever cycle the run used).
If the pooled runs executed (x, a) at least ``CONTEXT_MIN`` times in that context, the draw
is among those; otherwise among all steps of (x, a).  Few recorded steps are not a
distribution: a self-loop recorded once at +0.29 rad would turn 0.29 every time it is
repeated.  So with probability ``PRIOR / (n + PRIOR)`` (n the recorded steps drawn from) the
step is drawn as an unrecorded one (below) -- a smoothed bootstrap whose prior is "what
trying something new did".  A pair no run ever tried (rare: the pooled runs tried most
of what a learner reaches) ends in one of the supervisor's predicted outcomes, uniformly,
with the yaw change of a random pair's first recorded try (what trying something new did
in physics: 0.00 ± 0.15 rad, not the gait's 0.39 that dominates the pooled steps); the
number of such steps is printed (``unrecorded``) so one can see how much of a result rests on them.

Two variants bring the draw closer to what physics does with a pair the run has not tried
yet: ``--context previous`` draws among the recorded steps that followed the same (state,
action) first (then the coarse context, then all); ``--first-tries`` draws a pair's first
execution in a surrogate run from the recorded *first tries* of that pair (a first try comes
from whatever posture exploration left, and is often lucky or unlucky: the records'
greedy rate peaks above what the gait turns on exactly those).  A run still under way is
read from its checkpoint, so a source can be used while it records.

The learner, the task, the supervisor and the metrics are the product's own
(:class:`~dedsctl.learning.learner.Learner`, :func:`~dedsctl.learning.metrics.summarize`);
only the backend is replaced.  Each method runs on the same seeds; the table gives mean ±
population std over seeds of the summary figures the physics experiment reports.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dedsctl.backends.base import Observation, StepResult  # noqa: E402

#: Named learner settings compared by --methods (each overrides the defaults of LearnerConfig).
METHODS: dict[str, dict[str, Any]] = {
    "egreedy+none": {"explore": "egreedy", "plan": "none"},
    "egreedy+vi": {"explore": "egreedy", "plan": "vi"},
    "ucb+vi": {"explore": "ucb", "plan": "vi"},
    "rmax+vi": {"explore": "rmax", "plan": "vi"},
    "ucb+sweep": {"explore": "ucb", "plan": "sweep"},
}


#: A context with at least this many recorded steps of (x, a) is drawn from on its own.
CONTEXT_MIN = 3
#: The context: did the previous step turn at least this much (rad, either task's direction)?
TURNED = 0.2
#: Weight, in recorded steps, of the "untried pair" draw mixed into every (x, a)'s recorded steps.
PRIOR = 1.0

Pool = dict[tuple[str, ...], list[dict[str, Any]]]


class SurrogateBackend:
    """A :class:`~dedsctl.backends.base.Backend` that replays recorded physics steps at random."""

    def __init__(self, pool: Pool, supervisor: Any, start: str, yaw_pool: np.ndarray,
                 context: str = "turned", prior: float = PRIOR, first_tries: bool = False) -> None:
        self.pool = pool
        self.context = context
        self.prior = prior
        self.turned = False
        self.previous: tuple[str, str] | None = None
        self.first_tries = first_tries
        self.executed: set[tuple[str, str]] = set()
        self.supervisor = supervisor
        self.start = start
        self.yaw_pool = yaw_pool
        self.rng = np.random.default_rng(0)
        self.state = start
        self.unrecorded = 0

    def reset(self, seed: int | None = None) -> Observation:
        if seed is not None:
            self.rng = np.random.default_rng(seed + 7_777)
        self.state = self.start
        self.turned = False
        self.previous = None
        return self.observe()

    def observe(self) -> Observation:
        return Observation(self.state, 0.0, 0.12, 0.0)

    def execute(self, composite: Any) -> StepResult:
        x, a = self.state, composite.name
        recs = None
        if self.first_tries and (x, a) not in self.executed:
            recs = self.pool.get(("first", x, a))
        self.executed.add((x, a))
        if recs is None and self.context == "previous" and self.previous is not None:
            recs = self.pool.get(("after", *self.previous, x, a))
        if self.context != "none" and not recs:
            recs = self.pool.get((self.turned, x, a))
        recs = recs or self.pool.get((x, a))
        if recs and self.rng.random() >= self.prior / (len(recs) + self.prior):
            r = recs[int(self.rng.integers(len(recs)))]
            y, yaw, h, tilt, fell = r["next_state"], r["yaw_change"], r["body_height"], r["tilt"], r["fell"]
        else:
            self.unrecorded += 1
            ys = list(self.supervisor.outcomes(x, composite))
            y = ys[int(self.rng.integers(len(ys)))]
            yaw = float(self.yaw_pool[int(self.rng.integers(len(self.yaw_pool)))])
            h, tilt, fell = 0.12, 0.0, False
        self.state = y
        self.turned = abs(float(yaw)) >= TURNED
        self.previous = (x, a)
        return StepResult(state=x, action=a, next_state=y, yaw_change=float(yaw), body_height=float(h),
                          tilt=float(tilt), converged=True, fell=bool(fell), sim_steps=0, wall_time=0.0)

    def close(self) -> None:
        """Nothing to release."""


def load_pool(runs: Sequence[Path]) -> tuple[Pool, str, np.ndarray]:
    """Every recorded step of the runs (and their trial-NN children) by (state, action), by context too.

    Keys: (x, a) -- all steps; (turned, x, a) -- the steps after a step that did (not) turn
    TURNED rad, when there are at least CONTEXT_MIN of them (a reset counts as not turned);
    ("after", x', a', x, a) -- the steps right after (x', a'), when there are at least CONTEXT_MIN;
    ("first", x, a) -- each run's first try of (x, a).
    A run still under way is read from its checkpoint's step records.
    """
    dirs: list[Path] = []
    for r in runs:
        r = Path(r)
        dirs += sorted(p for p in r.glob("trial-*") if _steps_file(p) is not None)
        if _steps_file(r) is not None:
            dirs.append(r)
    pool: Pool = {}
    ctx: Pool = {}
    starts: set[str] = set()
    yaws = []  # the first recorded try of each (x, a) in each run
    for d in dirs:
        seen: set[tuple[str, str]] = set()
        f = _steps_file(d)
        assert f is not None
        data = json.loads(f.read_text())
        steps = data["steps"] if f.name == "metrics.json" else data["records"]
        starts.add(steps[0]["state"])
        turned = False
        prev: tuple[str, str] | None = None
        for s in steps:
            keep = {k: s[k] for k in ("next_state", "yaw_change", "body_height", "tilt", "fell")}
            pool.setdefault((s["state"], s["action"]), []).append(keep)
            ctx.setdefault((turned, s["state"], s["action"]), []).append(keep)
            if prev is not None:
                ctx.setdefault(("after", *prev, s["state"], s["action"]), []).append(keep)
            prev = None if s.get("reset") else (s["state"], s["action"])
            if (s["state"], s["action"]) not in seen:
                seen.add((s["state"], s["action"]))
                yaws.append(s["yaw_change"])
                pool.setdefault(("first", s["state"], s["action"]), []).append(keep)
            turned = not s.get("reset") and abs(s["yaw_change"]) >= TURNED
    for key, recs in ctx.items():
        if len(recs) >= CONTEXT_MIN:
            pool[key] = recs
    if len(starts) != 1:
        raise SystemExit(f"the runs start in different states: {sorted(starts)}")
    return pool, starts.pop(), np.asarray(yaws)


def _steps_file(d: Path) -> Path | None:
    """metrics.json of a finished run, else the checkpoint of one under way."""
    for name in ("metrics.json", "checkpoint.json"):
        if (d / name).exists():
            return d / name
    return None


_CTX: dict[str, Any] = {}


def _init(runs: list[str], spec: str, context: str, prior: float, first_tries: bool) -> None:
    from dedsctl.learning import ActionSpace
    from dedsctl.learning.trials import load_supervisor

    pool, start, yaws = load_pool([Path(r) for r in runs])
    sup = load_supervisor(Path(spec))
    _CTX.update(context=context, prior=prior, first_tries=first_tries, pool=pool, start=start, yaws=yaws,
                sup=sup, actions=ActionSpace(sup))


def run_one(method: str, settings: dict[str, Any], seed: int, task_name: str,
            model_run: str | None) -> dict[str, Any]:
    """One learning run on the surrogate; its summary plus CPU seconds and unrecorded steps."""
    from dedsctl.learning import Learner, get_task
    from dedsctl.learning.metrics import summarize
    from dedsctl.learning.run import learner_config, load_model, transfer_model

    t0 = time.process_time()
    actions, sup = _CTX["actions"], _CTX["sup"]
    backend = SurrogateBackend(_CTX["pool"], sup, _CTX["start"], _CTX["yaws"], _CTX["context"], _CTX["prior"],
                               _CTX["first_tries"])
    cfg = learner_config({**settings, "seed": seed})
    task = get_task(task_name)
    model = None
    if model_run is not None:
        model, _ = transfer_model(load_model(Path(model_run), actions.predicates), task, actions, cfg, True)
    learner = Learner(backend, actions, task, cfg, model)
    learner.run()
    s = summarize(learner.records, learner.model, actions, learner.policy(), learner.start_state,
                  cfg.window, gait_rate=cfg.gait_rate, gait_confirm=cfg.gait_confirm)
    first = next(
        (r["step"] + 1 for r in learner.records if (r.get("greedy_rate") or 0) >= cfg.gait_rate), None
    )
    return {"method": method, "seed": seed, "cpu_s": time.process_time() - t0,
            "unrecorded": backend.unrecorded, "first_gait": first, **s}


def table(rows: list[dict[str, Any]], names: Sequence[str]) -> str:
    def ms(vals: list[float], fmt: str) -> str:
        v = np.asarray([x for x in vals if x is not None], dtype=float)
        return "n/a" if not v.size else f"{v.mean():{fmt}} ± {v.std():{fmt}}"

    out = ["| method | found | eval rad/step | min eval | steps_to_gait | first ≥ gait | steps to 90 % "
           "| violations | policy/best | min ratio | unrecorded | CPU s/run |", "|" + "---|" * 12]
    for name in names:
        rs = [r for r in rows if r["method"] == name]
        ev = [r["eval_rad_per_step"] for r in rs]
        ratio = [r.get("policy_to_best_ratio") or 0.0 for r in rs]
        out.append(
            f"| {name} | {sum(r['gait_found'] for r in rs)}/{len(rs)} | {ms(ev, '.3f')} | {min(ev):.3f} "
            f"| {ms([r['steps_to_gait'] for r in rs], '.0f')} | {ms([r['first_gait'] for r in rs], '.0f')} "
            f"| {ms([r['steps_to_90pct'] for r in rs], '.0f')} | {sum(r['safety_violations'] for r in rs)} "
            f"| {ms(ratio, '.3f')} | {min(ratio):.3f} | {sum(r['unrecorded'] for r in rs)} "
            f"| {np.mean([r['cpu_s'] for r in rs]):.1f} |"
        )
    return "\n".join(out)


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="recorded physics run directories (or parents of trial-NN)")
    ap.add_argument("--spec", default=str(ROOT / "specs" / "quadruped.yaml"))
    ap.add_argument("--methods", default="ucb+vi",
                    help="comma-separated names, or 'all': " + ", ".join(METHODS))
    ap.add_argument("--set", action="append", default=[], metavar="NAME:KEY=JSON",
                    help="a variant: NAME is a method plus settings, e.g. 'k3:rmax_known=3' on ucb+vi")
    ap.add_argument("--seeds", type=int, default=40)
    ap.add_argument("--first-seed", type=int, default=1000, help="seeds not used by the recorded runs")
    ap.add_argument("--task", default="turn-ccw")
    ap.add_argument("--model", default=None, help="transfer: start from this run's model (--model RUN)")
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--context", choices=["none", "turned", "previous"], default="turned",
                    help="what a draw is conditioned on: nothing; whether the previous step turned "
                    f"≥ {TURNED} rad; the exact previous (state, action) first, then that")
    ap.add_argument("--first-tries", action="store_true",
                    help="a pair's first execution draws from the recorded first tries of that pair "
                    "(physics: a first try comes from an exploring posture, and is often lucky or unlucky)")
    ap.add_argument("--prior", type=float, default=PRIOR, help="weight of the untried-pair draw (0: none)")
    ap.add_argument("--steps", type=int, default=None, help="steps per run (default: LearnerConfig's)")
    ap.add_argument("--json", default=None, help="write every run's summary here")
    a = ap.parse_args(argv)

    methods: dict[str, dict[str, Any]] = {}
    for m in (list(METHODS) if a.methods == "all" else [m for m in a.methods.split(",") if m]):
        methods[m] = dict(METHODS[m])
    for spec in a.set:  # "name:base=ucb+vi,key=value,key=value"
        name, _, rest = spec.partition(":")
        settings: dict[str, Any] = {}
        for kv in rest.split(","):
            k, _, v = kv.partition("=")
            if k == "base":
                settings = {**METHODS[v], **settings}
            else:
                keys = k.split(".")
                tgt = settings
                for kk in keys[:-1]:
                    tgt = tgt.setdefault(kk, {})
                tgt[keys[-1]] = json.loads(v)
        methods[name] = settings
    if a.steps is not None:
        methods = {n: {**s, "steps": a.steps} for n, s in methods.items()}
    seeds = range(a.first_seed, a.first_seed + a.seeds)
    t0 = time.time()
    init = (a.runs, a.spec, a.context, a.prior, a.first_tries)
    with ProcessPoolExecutor(a.jobs, initializer=_init, initargs=init) as ex:
        futs = [ex.submit(run_one, n, s, seed, a.task, a.model) for n, s in methods.items() for seed in seeds]
        rows = [f.result() for f in futs]
    print(f"surrogate of {', '.join(a.runs)}; task {a.task}; seeds {seeds.start}..{seeds.stop - 1}; "
          f"{time.time() - t0:.0f} s wall; context {a.context}, prior {a.prior}, first tries {a.first_tries}")
    for n, s in methods.items():
        print(f"  {n}: {json.dumps(s)}")
    print(table(rows, list(methods)))
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1, default=str))


if __name__ == "__main__":
    main()
