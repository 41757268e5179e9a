#!/usr/bin/env python3
"""Issue 15's targets, read off finished Dexter curricula (``dedsctl curriculum … --trials K``).

    python benchmarks/curriculum_targets.py DIR [DIR ...]      # a table per curriculum directory
    python benchmarks/curriculum_targets.py --pool L640 … L649  # single curricula read as one set

Reads each DIR's ``summary.json`` (written by :func:`dedsctl.learning.curriculum.run_curriculum`) and
prints, per curriculum, every target of "What to reach" with its figure and whether it is met, then one
line per trial and stage with the greedy chain.  Nothing is simulated: the figures are those the runs
recorded, so a reviewer can check a curriculum run on seeds of their own.

The two chain targets are read from each stage's ``policy_chain`` (the frozen greedy policy followed
from the start state through the next state training saw most often; ``XX-`` and the like are the
paper's four-valued predicate states, one letter per predicate in spec order: X not yet activated,
``-`` no stimulus, 0 descending, 1 converged):

* stage 2 (Fig. 6, "SACCADETRACK or reach before grab"): the chain's last action, the one that grasps,
  is taken where p_SaccadeTrack or p_reach reads 1 -- a target was fixated or the hand is at it;
* stage 3 (Fig. 9, "REACHGRAB, then cond ◁ track(blue)"): after ReachGrab the chain takes
  ``cond(saturated) ◁ track(blue)``; the figure in brackets counts either composite of cond and
  track(blue) there (``track(blue) ◁ cond`` too).

``--start-values`` adds, per stage, the certainty-equivalent value of each action at the start state on
the empirical model pooled over the trials' episodes (:func:`start_values`).

``--composites`` adds, per trial, stage 3's two composites of cond and track(blue) where the ball is held
(p_ReachGrab 1) during training: their tries, the tries the MMI paid, and which the frozen chain keeps after
ReachGrab -- what decides the chain target (docs/results.md, issue 15, tenth revision); then the same at the
chain's state after ReachGrab, with the composite paid first there (fifteenth revision).

The CPU figure per curriculum is the sum of its stages' training and evaluation CPU seconds
(metrics.json's ``cpu_seconds``, every process the stage used; with ``--jobs 2`` and several trials, two
curricula shared the two cores).  summary.json holds only wall seconds, which other load inflates; where
metrics.json does not record CPU the figure is the wall's and says so.
Run alone, a curriculum trains in one process and plays its evaluation episodes on both cores, so the
second time figure estimates that run's wall clock as training + evaluation / 2 (docs/results.md:
seed 444 alone took 508 s against an estimate of 586 s, seed 497 396 s against its CPU's 739).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dedsctl.backends.programs import load_programs  # noqa: E402

PROGRAMS = load_programs(ROOT / "robots" / "dexter" / "programs.yaml")


def _links(chain: str) -> list[tuple[str, str]]:
    """``"XXX:reach → X1X:grab"`` as ``[("XXX", "reach"), ("X1X", "grab")]`` (curriculum.table_row's form)."""
    out = []
    for link in chain.split(" → ") if chain else []:
        state, _, action = link.partition(":")
        out.append((state, action.replace(" ", "")))
    return out


def _index(program: str, predicate: str) -> int:
    return [b.name for b in PROGRAMS[program].state].index(predicate)


def fig6_chain(chain: str) -> bool:
    """Stage 2: the grasping (last) action is taken where SaccadeTrack or reach reads 1."""
    links = _links(chain)
    if not links:
        return False
    state = links[-1][0]
    return "1" in (state[_index("ReachGrab", "p_SaccadeTrack")], state[_index("ReachGrab", "p_reach")])


def fig9_chain(chain: str) -> tuple[bool, bool]:
    """Stage 3: (cond ◁ track(blue) after ReachGrab, either composite of the two after ReachGrab)."""
    actions = [a for _, a in _links(chain)]
    if "ReachGrab" not in actions:
        return False, False
    after = actions[actions.index("ReachGrab") + 1:]
    exact = "cond(saturated)◁track(blue)" in after
    either = exact or "track(blue)◁cond(saturated)" in after
    return exact, either


def stage_rows(summary: dict[str, Any], number: int) -> list[dict[str, Any]]:
    return [r for row in summary["rows"] if row["stages"] for r in row["stages"] if r["stage"] == number]


def mean(rows: list[dict[str, Any]], key: str) -> float:
    vals = [float(r[key]) for r in rows if r.get(key) is not None]
    return float(np.mean(vals)) if vals else float("nan")


def targets(summary: dict[str, Any], cpu: dict[int, list[tuple[float, float]]] | None = None,
            walls: list[float] | None = None) -> list[tuple[str, str, bool]]:
    """(target, figure, met) for one curriculum directory's summary.

    ``cpu``: per trial, each stage's (training, evaluation) CPU seconds from its metrics.json
    (:func:`stage_cpu`).  summary.json holds wall seconds, which other load on the machine inflates, so
    the budget is read from CPU where it is known and from the wall, said so, where it is not.
    ``walls``: the wall seconds of single-trial curricula (``--pool`` of runs made one at a time): the
    budget itself, measured, where each ran alone on the machine."""
    out: list[tuple[str, str, bool]] = []
    s1 = stage_rows(summary, 1)
    n = len(s1)
    g, ref, rnd = mean(s1, "greedy_success"), mean(s1, "reference_actions"), mean(s1, "random_actions")
    ga = mean(s1, "greedy_actions")
    out.append(("stage 1 greedy success ≥ 0.9", f"{g:.2f}", g >= 0.9))
    out.append(("stage 1 mean actions ≤ 1.25 × the reference's", f"{ga / ref:.2f} × ({ga:.2f} / {ref:.2f})",
                ga <= 1.25 * ref))
    out.append(("stage 1 mean actions below random's", f"{ga:.2f} < {rnd:.2f}", ga < rnd))
    peaks = [r["posture_peak_error_deg"] for r in s1 if r.get("posture_peak_error_deg") is not None]
    within = sum(p <= 10.0 for p in peaks)
    out.append(("stage 1 posture peak within 10° in ≥ 9 of 10", f"{within} of {n}", within >= 0.9 * n))
    for number in (2, 3):
        rows = stage_rows(summary, number)
        g, ref, rnd = (mean(rows, k) for k in ("greedy_success", "reference_success", "random_success"))
        out.append((f"stage {number} greedy ≥ 0.8 × the reference's", f"{g:.2f} ≥ {0.8 * ref:.2f}",
                    g >= 0.8 * ref))
        out.append((f"stage {number} greedy above random's", f"{g:.2f} vs {rnd:.2f}", g > rnd))
        if number == 2:
            k = sum(fig6_chain(r["policy_chain"]) for r in rows)
            out.append(("stage 2 chain: SaccadeTrack or reach before grab", f"{k} of {len(rows)}",
                        k == len(rows)))
            d = sum(int(r.get("distractor_reaches") or 0) for r in rows)
            out.append(("stage 2 greedy reaches to the window (counted)", f"{d}", True))
        else:
            pairs = [fig9_chain(r["policy_chain"]) for r in rows]
            exact, either = sum(p[0] for p in pairs), sum(p[1] for p in pairs)
            out.append(("stage 3 chain: ReachGrab, then cond ◁ track(blue) (either composite)",
                        f"{exact} of {len(rows)} ({either})", exact == len(rows)))
    unsafe = sum(int(r.get("safety_violations") or 0) for row in summary["rows"] for r in row["stages"] or [])
    out.append(("0 safety violations", f"{unsafe}", unsafe == 0))
    known = cpu is not None and all(cpu.get(row["trial"]) for row in summary["rows"] if row["stages"])
    pairs = [cpu[row["trial"]] if known and cpu is not None
             else [(r["train_seconds"], r["eval_seconds"]) for r in row["stages"]]
             for row in summary["rows"] if row["stages"]]
    kind = "CPU" if known else "wall"
    total = [sum(t + e for t, e in p) for p in pairs]
    over = sum(c > 600 for c in total)
    out.append((f"one curriculum ≤ 600 s ({kind} s of each, in its process)",
                f"{min(total):.0f}–{max(total):.0f}, over 600 in {over}", over == 0))
    alone = [sum(t + e / 2 for t, e in p) for p in pairs]
    over = sum(c > 600 for c in alone)
    name = f"one curriculum ≤ 600 s alone on 2 cores (estimate from {kind} s: training + evaluation / 2)"
    out.append((name, f"{min(alone):.0f}–{max(alone):.0f}, over 600 in {over}", over == 0))
    if walls:
        over = sum(w > 600 for w in walls)
        out.append(("one curriculum ≤ 600 s, measured: the wall of each single-trial run",
                    f"{min(walls):.0f}–{max(walls):.0f}, over 600 in {over}", over == 0))
    failed = [row["trial"] for row in summary["rows"] if row["error"]]
    if failed:
        out.append(("trials that failed", ", ".join(map(str, failed)), False))
    return out


def trial_dirs(d: Path, summary: dict[str, Any]) -> list[Path]:
    """The run directory of each of a summary's rows, in order: ``d`` itself for a single trial."""
    return [d / f"trial-{row['trial']:02d}" if summary["trials"] > 1 else d for row in summary["rows"]]


def pool(loaded: list[tuple[Path, dict[str, Any]]]
         ) -> tuple[dict[str, Any], dict[int, list[tuple[float, float]]], list[Path], list[float] | None]:
    """Several curriculum directories read as one set of trials (``--pool``).

    The rows are renumbered 0, 1, … in the order given, so the targets, CPU, composites and start values
    are those of the whole set; each keeps its seed.  Ten single-trial curricula run one after another are
    the budget's own measurement (one curriculum alone on the machine), which ``--trials 10 --jobs 2``
    cannot give: there two curricula share the cores.  Returns the pooled summary, its CPU per trial,
    each row's run directory, and the single-trial runs' walls (None unless every directory is one)."""
    rows: list[dict[str, Any]] = []
    cpu: dict[int, list[tuple[float, float]]] = {}
    dirs: list[Path] = []
    for d, summary in loaded:
        own = stage_cpu(d, summary)
        for row, run in zip(summary["rows"], trial_dirs(d, summary), strict=True):
            if row["trial"] in own:
                cpu[len(rows)] = own[row["trial"]]
            rows.append({**row, "trial": len(rows)})
            dirs.append(run)
    single = all(summary["trials"] == 1 for _, summary in loaded)
    walls = [float(summary["wall_seconds"]) for _, summary in loaded] if single else None
    seeds = [row["seed"] for row in rows]
    merged = {"seed": min(seeds), "trials": len(rows), "seeds": seeds,
              "wall_seconds": sum(float(s["wall_seconds"]) for _, s in loaded), "rows": rows}
    return merged, cpu, dirs, walls


def stage_cpu(d: Path, summary: dict[str, Any]) -> dict[int, list[tuple[float, float]]]:
    """Per trial, each stage's (training, evaluation) CPU seconds from its run's metrics.json (the trials
    whose every stage records them)."""
    out: dict[int, list[tuple[float, float]]] = {}
    for row, trial in zip(summary["rows"], trial_dirs(d, summary), strict=True):
        pairs = []
        for path in sorted(trial.glob("stage-*/metrics.json")):
            c = json.loads(path.read_text()).get("cpu_seconds") or {}
            if "train" in c and "eval" in c:
                pairs.append((float(c["train"]), float(c["eval"])))
        if row["stages"] and len(pairs) == len(row["stages"]):
            out[row["trial"]] = pairs
    return out


COND_TRACK = "cond(saturated)->left_arm ◁ track(blue)->head"
TRACK_COND = "track(blue)->head ◁ cond(saturated)->left_arm"


def composites(trial_dir: Path) -> dict[str, Any] | None:
    """Stage 3 of one trial: per composite, tries and paid tries from held states; the one kept.

    Also at the chain's own state after ReachGrab (``at``: the state, each composite's tries and paid
    tries there, and ``paid_first``, the composite the MMI paid first there): the kept composite is, as a
    rule, the one paid first at that state -- a greedy tie at Q = 0 broken uniformly, then exploited --
    which is why the exact Fig. 9 chain comes out in about half the curricula (docs/results.md, issue 15,
    fifteenth revision)."""
    run = next(iter(sorted(trial_dir.glob("stage-3-*"))), None)
    if run is None or not (run / "episodes.jsonl").exists():
        return None
    chain = json.loads((run / "metrics.json").read_text())["policy_chain"]
    actions = [c["action"] for c in chain]
    at = actions.index("ReachGrab") + 1 if "ReachGrab" in actions else len(chain)
    state = chain[at]["state"] if at < len(chain) else None
    counts = {COND_TRACK: [0, 0], TRACK_COND: [0, 0]}
    there = {COND_TRACK: [0, 0], TRACK_COND: [0, 0]}
    first = None
    held = _index("VisualInspect", "p_ReachGrab")
    with (run / "episodes.jsonl").open() as fh:
        for line in fh:
            for st in json.loads(line)["steps"]:
                if st["action"] not in counts:
                    continue
                paid = st["reward"] > 0
                if st["state"][held] == "1":
                    counts[st["action"]][0] += 1
                    counts[st["action"]][1] += paid
                if st["state"] == state:
                    there[st["action"]][0] += 1
                    there[st["action"]][1] += paid
                    if paid and first is None:
                        first = st["action"]
    kept = next((a for a in actions[at:] if a in counts), None)
    names = {COND_TRACK: "cond ◁ track(blue)", TRACK_COND: "track(blue) ◁ cond"}
    return {**{names[k]: v for k, v in counts.items()}, "kept": names.get(kept or "", "neither"),
            "at": {"state": state, **{names[k]: v for k, v in there.items()},
                   "paid_first": names.get(first or "", "neither")}}


def start_values(stage_dirs: list[Path], gamma: float = 0.8, sweeps: int = 500
                 ) -> tuple[str, dict[str, tuple[float, int]]] | None:
    """The certainty-equivalent Q(s₀, a) of a stage's start state, pooled over the episodes of ``stage_dirs``.

    The empirical model is every recorded step's (state, action) → next state with its mean reward; the
    last step of an episode that ended in a new reward or at the goal is absorbing, a capped one
    bootstraps (the learner's own reading, docs/mmi.md); value iteration with the paper's γ.  Pooling the
    trials' episodes estimates what the paper's return makes each first action worth in this world,
    far better than any one trial's 25 episodes can, and shows whether the targets that depend on the
    first choice ask the learner to resolve a real difference (docs/results.md, issue 15).  Stage 1's
    world is the same in every trial; a later stage's runs each learned programs of their own, so its
    pool mixes them.  Returns the start state and, per action taken there, (Q, tries)."""
    tries: dict[tuple[str, str], int] = {}
    reward: dict[tuple[str, str], float] = {}
    succ: dict[tuple[str, str], dict[str, int]] = {}
    start = None
    for run in stage_dirs:
        path = run / "episodes.jsonl"
        if not path.exists():
            continue
        with path.open() as fh:
            for line in fh:
                e = json.loads(line)
                steps = e["steps"]
                if start is None and steps:  # every episode starts in the same all-X state
                    start = steps[0]["state"]
                for i, st in enumerate(steps):
                    key = (st["state"], st["action"])
                    end = i == len(steps) - 1 and bool(e.get("rewarded") or e.get("success"))
                    tries[key] = tries.get(key, 0) + 1
                    reward[key] = reward.get(key, 0.0) + float(st["reward"])
                    nxt = succ.setdefault(key, {})
                    if not end:
                        nxt[st["next"]] = nxt.get(st["next"], 0) + 1
    if start is None:
        return None
    value: dict[str, float] = {}
    q: dict[tuple[str, str], float] = {}
    for _ in range(sweeps):
        q = {k: (reward[k] + gamma * sum(c * value.get(y, 0.0) for y, c in succ[k].items())) / n
             for k, n in tries.items()}
        value = {}
        for (state, _), v in q.items():
            value[state] = max(value.get(state, v), v)
    return start, {a: (q[(s_, a)], n) for (s_, a), n in sorted(tries.items()) if s_ == start}


def report(name: str, summary: dict[str, Any], cpu: dict[int, list[tuple[float, float]]], dirs: list[Path],
           walls: list[float] | None, args: argparse.Namespace) -> None:
    """Print one set of trials: the targets, a line per trial and stage, and what the flags ask for."""
    seeds = summary.get("seeds") or list(range(summary["seed"], summary["seed"] + summary["trials"]))
    shown = (f"{seeds[0]}–{seeds[-1]}" if seeds == list(range(seeds[0], seeds[0] + len(seeds)))
             else ", ".join(map(str, seeds)))
    print(f"## {name} (seeds {shown}, {summary['wall_seconds']:.0f} s wall)")
    print("| target | figure | met |\n|---|---|---|")
    for target, figure, met in targets(summary, cpu, walls):
        print(f"| {target} | {figure} | {'met' if met else '**missed**'} |")
    print("\n| trial (seed) | stage | greedy | reference | random | program | chain |")
    print("|---|---|---|---|---|---|---|")
    for row in summary["rows"]:
        for r in row["stages"] or []:
            cells = [f"{r[k + '_success']:.2f} ({r[k + '_actions']:.2f})"
                     if r.get(k + "_success") is not None else "-"
                     for k in ("greedy", "reference", "random", "program")]
            print(f"| {row['trial']} ({row['seed']}) | {r['stage']} {r['name']} | " + " | ".join(cells)
                  + f" | {r['policy_chain']} |")
    print()
    if args.composites:
        print("| trial (seed) | cond ◁ track(blue): tries, paid | track(blue) ◁ cond: tries, paid | kept "
              "| after ReachGrab: state | its cond ◁ track(blue) | its track(blue) ◁ cond "
              "| paid first there |")
        print("|---|---|---|---|---|---|---|---|")
        for row, run in zip(summary["rows"], dirs, strict=True):
            c = composites(run)
            if c is not None:
                a, b, at = c["cond ◁ track(blue)"], c["track(blue) ◁ cond"], c["at"]
                x, y = at["cond ◁ track(blue)"], at["track(blue) ◁ cond"]
                print(f"| {row['trial']} ({row['seed']}) | {a[0]}, {a[1]} | {b[0]}, {b[1]} | {c['kept']} "
                      f"| {at['state'] or '-'} | {x[0]}, {x[1]} | {y[0]}, {y[1]} | {at['paid_first']} |")
        print()
    if args.start_values:
        for number in sorted({r["stage"] for row in summary["rows"] for r in row["stages"] or []}):
            got = start_values([run for t in dirs for run in t.glob(f"stage-{number}-*")])
            if got is None:
                continue
            state, rows = got
            print(f"stage {number}, pooled over {len(dirs)} trial(s): Q({state}, a), tries")
            for action, (v, n) in sorted(rows.items(), key=lambda kv: -kv[1][0]):
                print(f"- {re.sub(r'->[a-z_]+', '', action)}: {v:.3f}, {n}")
        print()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dirs", nargs="+", type=Path, help="curriculum directories (with summary.json)")
    parser.add_argument("--composites", action="store_true",
                        help="stage 3's composites where the ball is held")
    parser.add_argument("--start-values", action="store_true",
                        help="each stage's start-state Q on the empirical model pooled over the trials")
    parser.add_argument("--pool", action="store_true",
                        help="read the directories as one set of trials (e.g. single curricula run alone)")
    args = parser.parse_args(argv)
    loaded: list[tuple[Path, dict[str, Any]]] = []
    for d in args.dirs:
        path = d / "summary.json"
        try:
            loaded.append((d, json.loads(path.read_text())))
        except (OSError, json.JSONDecodeError) as exc:
            print(f"{path}: cannot read it: {exc}", file=sys.stderr)
            return 2
    if args.pool:
        summary, cpu, dirs, walls = pool(loaded)
        report(f"{len(loaded)} directories pooled", summary, cpu, dirs, walls, args)
        return 0
    for d, summary in loaded:
        report(str(d), summary, stage_cpu(d, summary), trial_dirs(d, summary), None, args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
