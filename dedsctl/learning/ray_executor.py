"""Trials as Ray tasks: the same trial directories as the local pool, from any number of machines.

Why the files travel: a cluster's nodes share no filesystem with the driver, so a worker
cannot write the driver's ``--out``.  Each trial therefore runs on its worker into a
temporary directory, against a copy of the spec the driver shipped with the task; the
worker returns the run directory's files (bytes) with the trial's summary, and the
driver makes the trial's directory from them (marked and complete, or absent: see
:func:`dedsctl.outdir.claim_new`) -- so trial directories, ``trials.json`` and the table
come out exactly as with the local executor.

* A trial that raises is returned as an error row (``"error": "Type: message"``) with
  whatever files it had written (its checkpoint), never lost; a worker that dies is
  reported the same way (Ray does not retry it: a retry would hide the crash).
* The only file rewritten on the way back is ``config.json``: the worker ran on
  temporary copies of the spec (same sha256) and of a ``--model`` run, the record names
  the driver's files and command, so ``dedsctl learn --resume`` works on the driver.
* Workers import their own dedsctl: an installed package on each node, or whatever a
  Ray runtime environment provides (``DEDSCTL_RAY_RUNTIME_ENV``, JSON); docs/cluster.md.
"""

from __future__ import annotations

import json
import os
import re
import socket
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dedsctl.errors import UserError
from dedsctl.fileio import atomic_write_bytes
from dedsctl.outdir import claim_new
from dedsctl.runlock import release

TrialFn = Callable[..., dict[str, Any]]  # runs one trial into kwargs["out"], returns its summary
RUNTIME_ENV_VAR = "DEDSCTL_RAY_RUNTIME_ENV"
MAX_FILE_BYTES = 512 * 2**20  # one returned run directory; Ray's object store carries it


@dataclass(frozen=True)
class ShippedTrial:
    """Everything a worker needs, with no path of the driver's in it that the worker must read."""

    fn: TrialFn  # a module-level function: pickled by reference, imported on the worker
    kwargs: dict[str, Any]  # the trial function's arguments, minus ``out`` and ``spec_path``
    spec_name: str
    spec_bytes: bytes
    model_files: dict[str, bytes] | None = None  # a --model run's files, if the trial transfers from one


@dataclass(frozen=True)
class TrialReturn:
    """What a worker sends back: the summary or the error, and the run directory's files."""

    summary: dict[str, Any] | None
    error: str | None
    files: dict[str, bytes]
    host: str
    seconds: float
    user_error: bool = False


def collect_files(root: Path) -> dict[str, bytes]:
    """Every regular file under ``root`` by POSIX relative path (temporaries of atomic writes left out)."""
    out: dict[str, bytes] = {}
    if not root.is_dir():
        return out
    total = 0
    for p in sorted(root.rglob("*")):
        if p.is_file() and not p.name.startswith("."):
            data = p.read_bytes()
            total += len(data)
            if total > MAX_FILE_BYTES:
                raise RuntimeError(f"the trial's run directory exceeds {MAX_FILE_BYTES // 2**20} MiB")
            out[p.relative_to(root).as_posix()] = data
    return out


def _check_relative(files: Mapping[str, bytes]) -> None:
    for rel in files:
        if Path(rel).is_absolute() or ".." in Path(rel).parts:
            raise RuntimeError(f"a worker returned the path {rel!r}, outside its run directory")


def write_files(out: Path, files: Mapping[str, bytes]) -> None:
    """Write files under ``out`` (relative paths only, each file atomically)."""
    _check_relative(files)
    for rel, data in files.items():
        atomic_write_bytes(out / rel, data)


def run_shipped(trial: ShippedTrial) -> TrialReturn:
    """On the worker: materialise the spec, run the trial in a temporary directory, return its files."""
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="dedsctl-trial-") as tmp:
        root = Path(tmp)
        spec = root / "spec" / trial.spec_name
        spec.parent.mkdir()
        spec.write_bytes(trial.spec_bytes)
        kwargs = dict(trial.kwargs)
        if trial.model_files is not None:
            model_run = root / "model-run"
            model_run.mkdir()
            write_files(model_run, trial.model_files)
            kwargs["model_run"] = model_run
        out = root / "run"
        summary: dict[str, Any] | None = None
        error: str | None = None
        user_error = False
        try:
            summary = trial.fn(**kwargs, out=out, spec_path=spec)
        except UserError as err:
            error, user_error = str(err), True
        except Exception as err:  # reported to the driver as the trial's error row
            error = f"{type(err).__name__}: {err}"
        return TrialReturn(summary, error, collect_files(out), socket.gethostname(), time.perf_counter() - t0,
                           user_error)


def ship(fn: TrialFn, kwargs: Mapping[str, Any]) -> ShippedTrial:
    """A trial's arguments made self-contained: the spec's bytes (and a --model run's files) included."""
    kw = dict(kwargs)
    spec = Path(kw.pop("spec_path"))
    kw.pop("out")
    model_files = None
    if kw.get("model_run") is not None:
        model_files = collect_files(Path(kw["model_run"]))
        kw["model_run"] = None  # the worker gets the files, never the driver's path
    return ShippedTrial(fn, kw, spec.name, spec.read_bytes(), model_files)


def _restore_driver_paths(files: dict[str, bytes], job: Mapping[str, Any], host: str) -> None:
    """config.json as the driver would have written it: its spec file, its --model run, its command.

    The worker ran on temporary copies (the spec's sha256 is recorded and unchanged); which
    machine ran the trial is kept under ``executed_on``.
    """
    raw = files.get("config.json")
    if raw is None:
        return
    cfg = json.loads(raw)
    if isinstance(cfg.get("spec"), dict):
        cfg["spec"]["path"] = str(job["spec_path"])
    if isinstance(cfg.get("transfer"), dict) and job.get("model_run") is not None:
        cfg["transfer"]["run"] = str(job["model_run"])
    cfg["command"] = list(sys.argv)
    cfg["executed_on"] = {"executor": "ray", "host": host}
    files["config.json"] = (json.dumps(cfg, indent=1, allow_nan=False) + "\n").encode()  # rundir's format


def _runtime_env() -> dict[str, Any] | None:
    raw = os.environ.get(RUNTIME_ENV_VAR)
    if not raw:
        return None
    try:
        env = json.loads(raw)
    except json.JSONDecodeError as err:
        raise UserError(f"{RUNTIME_ENV_VAR} is not JSON: {err}") from None
    if not isinstance(env, dict):
        raise UserError(f"{RUNTIME_ENV_VAR} must be a JSON object (a Ray runtime environment)")
    return env


_ANSI = re.compile(r"\x1b\[[0-9;]*m")


def _describe(ray: Any, err: Exception) -> str:
    """One line for a Ray failure: the cause a task raised, or what happened to its worker."""
    cause = err.cause if isinstance(err, ray.exceptions.RayTaskError) and err.cause is not None else err
    lines = [ln.strip() for ln in _ANSI.sub("", str(cause)).splitlines() if ln.strip()]
    detail = next((ln for ln in reversed(lines) if "Error" in ln.split(":")[0]), lines[0] if lines else "")
    return f"{type(cause).__name__}: {detail}" if detail else type(cause).__name__


class RayExecutor:
    """Runs trials as Ray tasks on a cluster (``address``: ``auto``, ``HOST:PORT``, ``ray://…``), or on a new
    local instance of ``num_cpus`` CPUs (``address`` None), or on the Ray the caller already initialised."""

    name = "ray"

    def __init__(
        self, address: str | None = None, num_cpus: int | None = None, cpus_per_trial: float = 1.0
    ) -> None:
        self.address = address
        self.num_cpus = num_cpus
        self.cpus_per_trial = cpus_per_trial

    def _init(self) -> tuple[Any, bool]:
        """Ray, and whether this call started (and so must shut down) the connection."""
        try:
            import ray
        except ImportError:
            raise UserError("--executor ray needs Ray: pip install 'dedsctl[cluster]'") from None
        if ray.is_initialized():  # the caller (a notebook, a test) connected already: use that
            return ray, False
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                  "runtime_env": _runtime_env(), "logging_level": "warning"}
        if self.address is None:  # a fresh local instance, never a cluster found by accident
            kwargs["num_cpus"] = self.num_cpus
        try:
            ray.init(address=self.address or "local", **kwargs)
        except (ConnectionError, RuntimeError, ValueError) as err:
            where = self.address or "a local instance"
            raise UserError(f"cannot start or reach Ray at {where}: {str(err).splitlines()[0]}") from None
        return ray, True

    def run(
        self,
        fn: TrialFn,
        jobs: Sequence[Mapping[str, Any]],
        on_done: Callable[[int, dict[str, Any]], None] | None = None,
    ) -> list[dict[str, Any]]:
        """Run ``fn(**job)`` for every job; per job, the summary or ``{"error": …}``, in job order.

        ``on_done(i, result)`` is called as each trial finishes (in finishing order), after its
        files are on the driver's disk.
        """
        shipped = [ship(fn, j) for j in jobs]
        ray, started = self._init()
        try:
            task = ray.remote(num_cpus=self.cpus_per_trial, max_retries=0)(run_shipped)
            refs = {task.remote(s): i for i, s in enumerate(shipped)}
            results: list[dict[str, Any]] = [{} for _ in jobs]
            pending = list(refs)
            user_errors: list[str] = []
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                i = refs[done[0]]
                results[i] = self._receive(ray, done[0], jobs[i], user_errors)
                if on_done is not None:
                    on_done(i, results[i])
            if user_errors:
                raise UserError(user_errors[0])
            return results
        finally:
            if started:
                ray.shutdown()

    @staticmethod
    def _receive(ray: Any, ref: Any, job: Mapping[str, Any], user_errors: list[str]) -> dict[str, Any]:
        try:
            ret: TrialReturn = ray.get(ref)
        except ray.exceptions.RayError as err:  # the worker died, or could not unpickle the trial
            return {"error": _describe(ray, err)}
        files = dict(ret.files)
        _restore_driver_paths(files, job, ret.host)
        _check_relative(files)
        out = Path(job["out"])
        claim_new(out, "run", bool(job.get("force")), files=files)  # marked last: complete or absent
        release(out)
        if ret.user_error and ret.error:
            user_errors.append(ret.error)
        if ret.error is not None:
            return {"error": ret.error, "host": ret.host}
        return {**(ret.summary or {}), "host": ret.host}
