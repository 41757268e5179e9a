"""Run directories: where a learning run keeps everything, written so that nothing is lost.

Layout (all written atomically -- a temporary file in the same directory, then
``os.replace`` -- so a crash or Ctrl-C mid-write leaves the previous version intact,
never half a file):

* ``.dedsctl-run``, ``.dedsctl-lock``  the marker and the lock file (:mod:`dedsctl.outdir`)
* ``config.json``   everything needed to repeat the run (options, seed, spec, versions)
* ``checkpoint.json`` the learner's full state every N steps (model, RNG, step records);
  written at step 0 already, so a run without one was damaged and is never restarted
* ``model.json``    counts, p̂, Q(x,a,y), Q(x,a) and the policy
* ``metrics.json``  per-step records and the summary
* ``learning_curve.png``, ``policy.svg`` (+ ``policy.dot``)  the figures

A run directory is created, replaced (``--force``) and locked by the rules of
:mod:`dedsctl.outdir`: only a marked run is ever replaced, the replacement is swapped
in atomically, and a second process writing the same run is refused.
"""

from __future__ import annotations

import json
import os
import platform
import signal
import subprocess
import sys
import threading
import time
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from dedsctl.errors import UserError
from dedsctl.fileio import atomic_write_bytes
from dedsctl.fileio import read_json as _read_json_file
from dedsctl.outdir import (  # noqa: F401  (re-exported: the run room's one import)
    MARKER,
    claim_existing,
    claim_new,
    has_marker,
    read_marker,
    write_marker,
)
from dedsctl.runlock import LOCK, release  # noqa: F401  (re-exported with the above)

CONFIG = "config.json"
CHECKPOINT = "checkpoint.json"
MODEL = "model.json"
METRICS = "metrics.json"
CURVE = "learning_curve.png"
POLICY_SVG = "policy.svg"
POLICY_DOT = "policy.dot"
RUN_FILES = (CONFIG, CHECKPOINT, MODEL, METRICS, CURVE, POLICY_SVG, POLICY_DOT)

_VERSIONED = (
    "dedsctl",
    "numpy",
    "networkx",
    "click",
    "pydantic",
    "PyYAML",
    "matplotlib",
    "graphviz",
    "pybullet",
)


def atomic_write_json(path: Path, obj: Any) -> None:
    atomic_write_bytes(path, json_bytes(obj))


def json_bytes(obj: Any) -> bytes:
    return (json.dumps(obj, indent=1, sort_keys=False, allow_nan=False) + "\n").encode()


def read_json(path: Path) -> Any:
    """Read a run file; a missing, unreadable or corrupt one is a one-line :class:`UserError`."""
    if not os.path.lexists(path):
        raise UserError(f"{path} does not exist; is this a dedsctl learning run?")
    return _read_json_file(path, "run file")


def prepare_new(path: Path, force: bool, kind: str = "run") -> Path:
    """Create ``path`` for a new run (see :func:`claim_new`), locked by this process."""
    return claim_new(path, kind, force)


class Interrupts:
    """Ctrl-C and SIGTERM during learning: stop after the current step, so the checkpoint is consistent.

    Within the block the first SIGINT or SIGTERM only sets a flag; :meth:`check` (called
    after each completed step) then raises KeyboardInterrupt.  A second signal raises at
    once (a step that hangs can still be stopped); the caller then checkpoints only if
    the learner's state is consistent.  Outside the main thread nothing is changed.
    """

    def __init__(self) -> None:
        self.pending = False
        self._saved: dict[int, Any] = {}

    def _handler(self, signum: int, frame: Any) -> None:
        if self.pending:
            raise KeyboardInterrupt
        self.pending = True

    def check(self) -> None:
        if self.pending:
            self.pending = False
            raise KeyboardInterrupt

    def __enter__(self) -> Interrupts:
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._saved[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, previous in self._saved.items():
            signal.signal(sig, previous)
        self._saved.clear()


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
