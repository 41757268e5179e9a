"""Time and peak memory of supervisor synthesis: the quadruped, 5- and 6-legged walkers, and beyond.

Run: ``python benchmarks/synthesis.py [--max-legs 8] [--repeat 3] [--engines bitset,bdd]``.
Prints one row per (spec, engine): the figures, the first run's time (imports warm, engine cold),
the best of ``--repeat`` runs (synthesis and all figures, in-process), and the process's peak RSS.
Each row runs in a fresh process so that peak RSS is its own.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def _one(which: str, repeat: int, engine: str) -> dict:
    sys.path.insert(0, str(HERE))
    from walkers import walker_spec

    from dedsctl.spec import load_spec, spec_from_data
    from dedsctl.synthesis import synthesize

    spec = load_spec(ROOT / "specs" / "quadruped.yaml") if which == "quadruped" else spec_from_data(walker_spec(int(which)))
    times = []
    figures = {}
    for _ in range(repeat):
        t0 = time.perf_counter()
        sup = synthesize(spec, engine=engine)
        figures = dict(sup.figures)  # the counts are part of the job
        times.append(time.perf_counter() - t0)
    figures.pop("seconds", None)
    figures["first_seconds"], figures["seconds"] = times[0], min(times)
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {"spec": spec.name, "peak_rss_mb": peak_mb, **figures}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--max-legs", type=int, default=7)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--engines", default="bitset,bdd", help="comma-separated: bitset, bdd, auto")
    ap.add_argument("--one", help=argparse.SUPPRESS)
    ap.add_argument("--engine", default="auto", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        from dedsctl.errors import UserError

        try:
            print(json.dumps(_one(args.one, args.repeat, args.engine)))
        except UserError as err:
            print(err, file=sys.stderr)
            sys.exit(2)
        return
    cols = ["spec", "engine", "predicates", "controllers", "concurrent_controllers", "safe_controllers", "admissible_states",
            "transitions", "groups", "first_seconds", "seconds", "peak_rss_mb"]
    print(" ".join(f"{c:>22}" if i else f"{c:<10}" for i, c in enumerate(cols)))
    jobs = [(w, e) for w in ["quadruped"] + [str(n) for n in range(5, args.max_legs + 1)]
            for e in args.engines.split(",")]
    for which, engine in jobs:
        out = subprocess.run([sys.executable, __file__, "--one", which, "--repeat", str(args.repeat),
                              "--engine", engine], capture_output=True, text=True, check=False)
        if out.returncode != 0:
            msg = out.stderr.strip().splitlines()[-1] if out.stderr else out.returncode
            print(f"{which:<10} {engine:>22} refused: {msg}")
            continue
        row = json.loads(out.stdout)
        cells = []
        for i, c in enumerate(cols):
            v = row[c]
            if isinstance(v, float):
                cells.append(f"{v:>22.4f}" if c.endswith("seconds") else f"{v:>22.1f}")
            elif isinstance(v, int):
                cells.append(f"{v:>22,}")
            else:
                cells.append(f"{v:<10}" if i == 0 else f"{v:>22}")
        print(" ".join(cells), flush=True)


if __name__ == "__main__":
    main()
