"""Time and peak memory of supervisor synthesis: the quadruped, 5- and 6-legged walkers, and beyond.

Run: ``python benchmarks/synthesis.py [--max-legs 7] [--repeat 5]``.  Prints one row per spec.
Each n-legged walker is synthesised in a fresh process so that peak RSS is its own.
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


def _one(which: str, repeat: int) -> dict:
    sys.path.insert(0, str(HERE))
    from walkers import walker_spec

    from dedsctl.spec import load_spec, spec_from_data
    from dedsctl.synthesis import synthesize

    spec = load_spec(ROOT / "specs" / "quadruped.yaml") if which == "quadruped" else spec_from_data(walker_spec(int(which)))
    best = float("inf")
    figures = {}
    for _ in range(repeat):
        t0 = time.perf_counter()
        sup = synthesize(spec)
        figures = dict(sup.figures)  # the counts are part of the job
        best = min(best, time.perf_counter() - t0)
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {"spec": spec.name, "seconds": best, "peak_rss_mb": peak_mb, **figures}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--max-legs", type=int, default=7)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--one", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(_one(args.one, args.repeat)))
        return
    cols = ["spec", "predicates", "controllers", "concurrent_controllers", "safe_controllers", "admissible_states",
            "transitions", "groups", "seconds", "peak_rss_mb"]
    print(" ".join(f"{c:>22}" if i else f"{c:<10}" for i, c in enumerate(cols)))
    for which in ["quadruped"] + [str(n) for n in range(4, args.max_legs + 1)]:
        out = subprocess.run([sys.executable, __file__, "--one", which, "--repeat", str(args.repeat)],
                             capture_output=True, text=True, check=False)
        if out.returncode != 0:
            print(f"{which:<10} failed: {out.stderr.strip().splitlines()[-1] if out.stderr else out.returncode}")
            continue
        row = json.loads(out.stdout)
        cells = []
        for i, c in enumerate(cols):
            v = row[c]
            if isinstance(v, float):
                cells.append(f"{v:>22.4f}" if c == "seconds" else f"{v:>22.1f}")
            elif isinstance(v, int):
                cells.append(f"{v:>22,}")
            else:
                cells.append(f"{v:<10}" if i == 0 else f"{v:>22}")
        print(" ".join(cells), flush=True)


if __name__ == "__main__":
    main()
