"""Synthesis on every engine side by side: time, BDD nodes and peak memory, walkers and dense specs.

Run: ``python benchmarks/synthesis.py [--walkers 5,6,7] [--dense 20,30,40] [--seeds 1,2,3]
[--engines bitset,bdd,cudd] [--reorder both] [--repeat 1] [--timeout 120] [--cli] [--table]``.

One row per (spec, engine): figures, the in-process time of synthesis and all figures (wall:
best of ``--repeat``; CPU: their median, the fair figure on a shared machine), the supervisor's
BDD size, CUDD's peak live nodes, and the process's peak RSS -- each row in a fresh process, so
that the peak is its own.  ``--table`` ends with the dense rows' CPU seconds as a seeds × sizes
table per engine.  ``--cli`` adds the issue's
measure: the wall time of ``dedsctl synthesize SPEC --json`` minus that of the same command on
specs/quadruped.yaml (start-up), best of ``--repeat``.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))


def _spec_data(which: str):
    from dense import dense_spec
    from walkers import walker_spec

    kind, *args = which.split(":")
    if kind == "walker":
        return walker_spec(int(args[0]))
    if kind == "dense":
        return dense_spec(int(args[0]), int(args[1]))
    raise ValueError(which)


def _one(which: str, repeat: int, engine: str, reordering: bool | None) -> dict:
    from dedsctl.spec import load_spec, spec_from_data
    from dedsctl.synthesis import synthesize

    spec = (
        load_spec(ROOT / "specs" / "quadruped.yaml")
        if which == "quadruped"
        else spec_from_data(_spec_data(which))
    )
    times, cpu, figures, sup = [], [], {}, None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        sup = synthesize(spec, engine=engine, reordering=reordering)
        figures = dict(sup.figures)  # the counts are part of the job
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    figures.pop("seconds", None)
    figures["seconds"] = min(times)
    figures["cpu_seconds"] = sorted(cpu)[len(cpu) // 2]  # the median: the machine may be shared
    figures["nodes"] = sup.space.nodes(sup.admissible) if figures["engine"] != "bitset" else 0
    stats = getattr(sup.space.inner if hasattr(sup.space, "inner") else sup.space, "statistics", None)
    figures["peak_nodes"] = stats()["peak_nodes"] if stats else 0
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {"spec": which, "peak_rss_mb": peak_mb, **figures}


def _cli_wall(path: Path, repeat: int, engine: str) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(
            [
                str(Path(sys.executable).parent / "dedsctl"),
                "synthesize",
                str(path),
                "--json",
                "--engine",
                engine,
            ],
            capture_output=True,
            check=True,
        )
        best = min(best, time.perf_counter() - t0)
    return best


COLS = ["spec", "engine", "predicates", "admissible_states", "transitions", "groups", "rounds", "seconds",
        "cpu_seconds", "nodes", "peak_nodes", "peak_rss_mb"]


def _print_row(row: dict) -> None:
    cells = []
    for i, c in enumerate(COLS):
        v = row.get(c, "")
        if isinstance(v, float):
            cells.append(f"{v:>12.3f}" if c.endswith("seconds") else f"{v:>12.1f}")
        elif isinstance(v, int):
            cells.append(f"{v:>{22 if c == 'transitions' else 12},}")
        else:
            cells.append(f"{v:<14}" if i == 0 else f"{v:>12}")
    print(" ".join(cells), flush=True)


def _note(table: dict, which: str, label: str, cell: str) -> None:
    if which.startswith("dense:"):
        _, n, seed = which.split(":")
        table[(label, seed, n)] = cell


def _print_table(table: dict) -> None:
    """Dense specs' CPU seconds (median of --repeat) as one seeds x sizes table per engine."""
    for label in dict.fromkeys(k[0] for k in table):
        seeds = list(dict.fromkeys(k[1] for k in table if k[0] == label))
        sizes = list(dict.fromkeys(k[2] for k in table if k[0] == label))
        print(f"\nCPU seconds (synthesis and figures), {label}:")
        print("  seed " + "".join(f"{'n=' + n:>9}" for n in sizes))
        for seed in seeds:
            print(f"  {seed:>4} " + "".join(f"{table.get((label, seed, n), ''):>9}" for n in sizes))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--walkers", default="5,6,7", help="leg counts ('' for none)")
    ap.add_argument("--dense", default="20,30,40", help="dense spec sizes ('' for none)")
    ap.add_argument("--seeds", default="1,2,3", help="seeds of the dense specs")
    ap.add_argument("--engines", default="bitset,bdd,cudd", help="comma-separated: bitset, bdd, cudd, auto")
    ap.add_argument("--reorder", choices=["default", "off", "on", "both"], default="default",
                    help="CUDD's dynamic reordering for the cudd rows (default: the engine's default)")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=120.0, help="seconds per row")
    ap.add_argument("--cli", action="store_true", help="also time `dedsctl synthesize --json` minus start-up")
    ap.add_argument("--table", action="store_true", help="end with the dense CPU seconds as seeds x sizes")
    ap.add_argument("--one", help=argparse.SUPPRESS)
    ap.add_argument("--engine", default="auto", help=argparse.SUPPRESS)
    ap.add_argument(
        "--reordering", choices=["default", "on", "off"], default="default", help=argparse.SUPPRESS
    )
    args = ap.parse_args()
    if args.one:
        from dedsctl.errors import UserError

        reo = {"default": None, "on": True, "off": False}[args.reordering]
        try:
            print(json.dumps(_one(args.one, args.repeat, args.engine, reo)))
        except UserError as err:
            print(err, file=sys.stderr)
            sys.exit(2)
        return
    specs = ["quadruped"] + [f"walker:{n}" for n in filter(None, args.walkers.split(","))]
    specs += [f"dense:{n}:{s}" for n in filter(None, args.dense.split(",")) for s in args.seeds.split(",")]
    variants = []
    for e in args.engines.split(","):
        if e == "cudd" and args.reorder == "both":
            variants += [("cudd", "off"), ("cudd", "on")]
        else:
            variants.append((e, args.reorder if e == "cudd" else "default"))
    print(" ".join(f"{c:>12}" if i else f"{c:<14}" for i, c in enumerate(COLS)).replace(
        f"{'transitions':>12}", f"{'transitions':>22}"))
    table: dict[tuple[str, str, str], str] = {}  # (engine, seed, size) -> CPU seconds or why not
    for which in specs:
        for engine, reo in variants:
            label = engine + {"on": "+sift", "off": "-sift"}.get(reo, "")
            cmd = [sys.executable, __file__, "--one", which, "--repeat", str(args.repeat), "--engine", engine,
                   "--reordering", reo]
            try:
                out = subprocess.run(cmd, capture_output=True, text=True, check=False, timeout=args.timeout)
            except subprocess.TimeoutExpired:
                print(f"{which:<14} {label:>12} over the {args.timeout:.0f} s timeout", flush=True)
                _note(table, which, label, f">{args.timeout:.0f}")
                continue
            if out.returncode != 0:
                msg = out.stderr.strip().splitlines()[-1] if out.stderr else out.returncode
                print(f"{which:<14} {label:>12} refused: {msg}", flush=True)
                continue
            row = json.loads(out.stdout)
            row["engine"] = label
            _print_row(row)
            _note(table, which, label, f"{row['cpu_seconds']:.2f}")
    if args.table:
        _print_table(table)
    if args.cli:
        from dense import write_dense

        folder = Path(tempfile.mkdtemp(prefix="dedsctl-dense-"))
        base = _cli_wall(ROOT / "specs" / "quadruped.yaml", max(args.repeat, 3), "auto")
        print(
            f"\n`dedsctl synthesize SPEC --json` wall minus start-up "
            f"({base:.3f} s on quadruped.yaml), engine auto:"
        )
        for which in specs:
            if which.startswith("dense:"):
                _, n, s = which.split(":")
                wall = _cli_wall(write_dense(int(n), int(s), folder), args.repeat, "auto")
                print(f"  {which:<14} {wall - base:8.3f} s", flush=True)


if __name__ == "__main__":
    main()
