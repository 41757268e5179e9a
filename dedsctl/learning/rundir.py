"""Run directories: where a learning run keeps everything, written so that nothing is lost.

Layout (all written atomically -- a temporary file in the same directory, then
``os.replace`` -- so a crash or Ctrl-C mid-write leaves the previous version intact,
never half a file):

* ``config.json``   everything needed to repeat the run (options, seed, spec, versions)
* ``checkpoint.json`` the learner's full state every N steps (model, RNG, step records)
* ``model.json``    counts, p̂, Q(x,a,y), Q(x,a) and the policy
* ``metrics.json``  per-step records and the summary
* ``learning_curve.png``, ``policy.svg`` (+ ``policy.dot``)  the figures

An existing run is never overwritten unless the caller passes ``force``; even then
only a directory that *is* a run (it has ``config.json``) or is empty is cleared,
so a typo in ``--out`` cannot wipe unrelated files.
"""

from __future__ import annotations

import json
import platform
import shutil
import subprocess
import sys
import time
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from dedsctl.errors import UserError
from dedsctl.fileio import atomic_write_bytes

CONFIG = "config.json"
CHECKPOINT = "checkpoint.json"
MODEL = "model.json"
METRICS = "metrics.json"
CURVE = "learning_curve.png"
POLICY_SVG = "policy.svg"
POLICY_DOT = "policy.dot"
RUN_FILES = (CONFIG, CHECKPOINT, MODEL, METRICS, CURVE, POLICY_SVG, POLICY_DOT)

_VERSIONED = ("dedsctl", "numpy", "networkx", "click", "pydantic", "PyYAML", "matplotlib", "graphviz", "pybullet")


def atomic_write_json(path: Path, obj: Any) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=1, sort_keys=False, allow_nan=False) + "\n").encode())


def read_json(path: Path) -> Any:
    """Read a run file; a missing or corrupt one is a :class:`UserError` naming the file."""
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except FileNotFoundError:
        raise UserError(f"{path} does not exist; is this a dedsctl learning run?") from None
    except json.JSONDecodeError as err:
        raise UserError(f"{path}:{err.lineno}:{err.colno}: not valid JSON: {err.msg}") from None


def prepare_new(path: Path, force: bool) -> Path:
    """Create ``path`` for a new run; refuse to touch an existing run unless ``force``."""
    path = Path(path)
    if path.exists():
        if not path.is_dir():
            raise UserError(f"{path} exists and is not a directory")
        contents = list(path.iterdir())
        if contents:
            if not (path / CONFIG).exists():
                raise UserError(f"{path} is not empty and is not a learning run; choose another --out")
            if not force:
                raise UserError(f"{path} already holds a run; use --resume {path} to continue it or --force to replace it")
            for p in contents:
                if p.is_dir():
                    shutil.rmtree(p)
                else:
                    p.unlink()
    path.mkdir(parents=True, exist_ok=True)
    return path


def default_run_dir(root: Path, robot: str, task: str, seed: int) -> Path:
    """``runs/learn-<robot>-<task>-<UTC time>-s<seed>``; a counter keeps it unique."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
    base = Path(root) / f"learn-{robot}-{task}-{stamp}-s{seed}".replace(":", "_").replace("/", "_")
    p, k = base, 1
    while p.exists():
        k += 1
        p = base.with_name(f"{base.name}-{k}")
    return p


def versions() -> dict[str, Any]:
    """Interpreter, platform, package versions and the git commit: what repeating a run needs."""
    out: dict[str, Any] = {"python": sys.version.split()[0], "platform": platform.platform()}
    for name in _VERSIONED:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    try:
        here = Path(__file__).resolve().parent
        res = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5, check=False
        )
        out["git_commit"] = res.stdout.strip() if res.returncode == 0 else None
        if out["git_commit"]:
            dirty = subprocess.run(
                ["git", "status", "--porcelain", "--untracked-files=no"],
                cwd=here, capture_output=True, text=True, timeout=5, check=False,
            )
            out["git_dirty"] = bool(dirty.stdout.strip())
    except (OSError, subprocess.SubprocessError):
        out["git_commit"] = None
    return out
