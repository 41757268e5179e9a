"""The trial executor seam: local trials, what a remote worker runs, failures that come back."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import pytest
from learning_fake import ToyBackend, ToySupervisor

import dedsctl.learning.trials as trials

SETTINGS = {"steps": 120, "schedule": {"decay_steps": 50, "explore_until": 90}, "checkpoint_every": 40}


@pytest.fixture
def toy(monkeypatch, tmp_path):
    spec = tmp_path / "toy.yaml"
    spec.write_text("name: toy\n")
    monkeypatch.setattr(trials, "load_supervisor", lambda p: ToySupervisor())
    monkeypatch.setattr(trials, "make_backend", lambda robot, spec_path, sup, seed: ToyBackend(seed))
    return spec


def _trial(spec: Path, out: Path, i: int) -> trials.Trial:
    return trials.Trial(
        index=i,
        robot="quadruped",
        spec_path=str(spec),
        task="turn-ccw",
        out=str(out),
        settings={**SETTINGS, "seed": i},
    )


def test_trials_aggregate_once_and_a_shipped_trial_equals_a_local_one(toy, tmp_path):
    """What a remote worker runs (ray_executor.run_shipped on run_trial_kwargs) equals the local trial."""
    from dedsctl.learning import ray_executor

    local = [_trial(toy, tmp_path / "local" / f"t{i}", i) for i in range(2)]
    (tmp_path / "local").mkdir()
    seen = []
    res = trials.run_trials(local, tmp_path / "local", trials.LocalExecutor(jobs=2), seen.append)
    assert sorted(o.index for o in seen) == [0, 1] and all(o.error is None for o in seen)
    vals = [r["eval_rad_per_step"] for r in res.rows]
    agg = res.aggregate["eval_rad_per_step"]
    assert agg["n"] == 2 and agg["mean"] == pytest.approx(sum(vals) / 2)
    assert agg["std"] == pytest.approx(abs(vals[0] - vals[1]) / 2)  # the std of two values (ddof 0)
    written = json.loads((tmp_path / "local" / "trials.json").read_text())
    assert written["aggregate"] == json.loads(json.dumps(res.aggregate))
    job = {k: v for k, v in asdict(local[1]).items() if k != "index"}
    ret = ray_executor.run_shipped(ray_executor.ship(trials.run_trial_kwargs, job))
    assert ret.error is None and ret.summary["eval_rad_per_step"] == vals[1]
    here = Path(local[1].out)
    assert {"config.json", "checkpoint.json", "model.json", "metrics.json"} <= set(ret.files)
    assert ret.files["model.json"] == (here / "model.json").read_bytes()


def test_a_failed_trial_comes_back_with_its_error(toy, monkeypatch, tmp_path):
    def broken(robot, spec_path, sup, seed):
        raise RuntimeError(f"simulator crashed (seed {seed})")

    monkeypatch.setattr(trials, "make_backend", broken)
    o = trials.run_local(_trial(toy, tmp_path / "t", 3))
    assert o.error == "RuntimeError: simulator crashed (seed 3)" and o.summary is None
    assert o.row() == {"seed": 3, "run": str(tmp_path / "t"), "error": o.error}
    res = trials.run_trials([_trial(toy, tmp_path / "u", 0)], tmp_path, trials.LocalExecutor(1))
    assert "simulator crashed" in res.rows[0]["error"] and res.aggregate["eval_rad_per_step"] is None
    assert "failed: RuntimeError" in trials.trials_table(res.rows, res.aggregate)


def test_local_pools_fork_unless_ray_runs_in_this_process(monkeypatch):
    """A fork of a process holding Ray's gRPC threads can die of SIGSEGV: then a fresh forkserver."""
    import sys
    import types

    if "fork" not in trials.multiprocessing.get_all_start_methods():
        pytest.skip("this platform has no fork; the default start method is used")
    ray = types.ModuleType("ray")
    monkeypatch.setitem(sys.modules, "ray", ray)
    for live, method in ((False, "fork"), (True, "forkserver")):
        ray.is_initialized = lambda live=live: live  # type: ignore[attr-defined]
        assert trials.pool_context().get_start_method() == method
    monkeypatch.delitem(sys.modules, "ray")
    assert trials.pool_context().get_start_method() == "fork"
