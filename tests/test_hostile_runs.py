"""Run directories under hostile use: --force never destroys what is not a run, locks,
checkpoints, signals."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from click.testing import CliRunner
from learning_fake import ToyBackend, ToySupervisor

import dedsctl.learning.trials as cli_learn
from dedsctl import outdir, runlock
from dedsctl.cli import main
from dedsctl.errors import UserError
from dedsctl.learning import ActionSpace, LearnerConfig, get_task, new_run, resume_run
from dedsctl.learning import run as runmod

FAST = ["--steps", "40", "--eps-decay-steps", "20", "--explore-until", "30", "--checkpoint-every", "10",
        "--gif-actions", "0", "-q"]
SHORT = {"steps": 40, "schedule": {"decay_steps": 20, "explore_until": 30}, "checkpoint_every": 10}
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def toy(monkeypatch, tmp_path):
    spec = tmp_path / "toy.yaml"
    spec.write_text("name: toy\n")
    monkeypatch.setattr(cli_learn, "load_supervisor", lambda p: ToySupervisor())
    monkeypatch.setattr(cli_learn, "make_backend", lambda robot, spec_path, sup, seed: ToyBackend(seed))
    return spec


def _learn(*args: str):
    return CliRunner().invoke(main, ["learn", *args], catch_exceptions=False)


def _one_line(r) -> str:
    lines = r.stderr.strip().splitlines()
    assert r.exit_code == 2 and len(lines) == 1 and "Traceback" not in r.output, r.output
    return lines[0]


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _new(path: Path, force: bool = False, backend=None, **kw):
    cfg = LearnerConfig.model_validate({**SHORT, **kw})
    actions = ActionSpace(ToySupervisor())
    lr = new_run(
        path,
        backend=backend or ToyBackend(),
        actions=actions,
        task=get_task("turn-ccw"),
        config=cfg,
        robot="toy",
        spec_path=None,
        force=force,
    )
    return lr, actions


def _resume(path: Path, steps: int | None = None, backend=None):
    return resume_run(path, backend=backend or ToyBackend(), actions=ActionSpace(ToySupervisor()),
                      task=get_task("turn-ccw"), spec_path=None, steps=steps)


# --------------------------------------------------------------------------- item 1: --force
def test_force_refuses_a_folder_with_config_json_and_keeps_every_file(toy, tmp_path):
    mine = tmp_path / "project"
    (mine / ".git").mkdir(parents=True)
    (mine / ".git" / "HEAD").write_text("ref: refs/heads/main\n")
    (mine / "src").mkdir()
    (mine / "src" / "main.py").write_text("print('precious')\n")
    (mine / "config.json").write_text('{"kind": "learn"}')  # even a config that looks like a run's
    before = _tree(mine)
    line = _one_line(_learn("--robot", "quadruped", "--spec", str(toy), "--out", str(mine), "--force", *FAST))
    assert "is not empty and is not a dedsctl learning run" in line and "--force" not in line
    assert _tree(mine) == before


def test_empty_directory_needs_no_force_and_a_run_needs_it(toy, tmp_path):
    out = tmp_path / "empty"
    out.mkdir()
    assert _learn("--robot", "quadruped", "--spec", str(toy), "--out", str(out), *FAST).exit_code == 0
    marker = json.loads((out / ".dedsctl-run").read_text())
    assert marker["kind"] == "run" and marker["format"] == 1 and marker["run_id"] and marker["created"]
    line = _one_line(_learn("--robot", "quadruped", "--spec", str(toy), "--out", str(out), *FAST))
    assert "already holds a run" in line and "--resume" in line
    r = _learn("--robot", "quadruped", "--spec", str(toy), "--out", str(out), "--force", *FAST)
    assert r.exit_code == 0
    assert json.loads((out / ".dedsctl-run").read_text())["run_id"] != marker["run_id"]
    assert not [p for p in tmp_path.iterdir() if ".dedsctl-" in p.name]  # no sibling left behind


def test_force_through_a_symlink_is_refused_and_nothing_behind_it_is_removed(toy, tmp_path):
    real = tmp_path / "real"
    assert _learn("--robot", "quadruped", "--spec", str(toy), "--out", str(real), *FAST).exit_code == 0
    link = tmp_path / "link"
    link.symlink_to(real, target_is_directory=True)
    before = _tree(real)
    line = _one_line(_learn("--robot", "quadruped", "--spec", str(toy), "--out", str(link), "--force", *FAST))
    assert "symbolic link" in line
    assert _tree(real) == before and link.is_symlink()


def test_a_trials_parent_is_not_a_run_and_a_run_is_not_trials(toy, tmp_path):
    run = tmp_path / "run"
    assert _learn("--robot", "quadruped", "--spec", str(toy), "--out", str(run), *FAST).exit_code == 0
    line = _one_line(_learn("--robot", "quadruped", "--spec", str(toy), "--out", str(run), "--trials", "2",
                            "--force", *FAST))
    assert "holds a dedsctl learning run, not a trials directory" in line
    trials = tmp_path / "trials"
    assert _learn("--robot", "quadruped", "--spec", str(toy), "--out", str(trials), "--trials", "2",
                  *FAST).exit_code == 0
    assert (
        outdir.read_marker(trials)["kind"] == "trials"
        and outdir.read_marker(trials / "trial-01")["kind"] == "run"
    )
    line = _one_line(
        _learn("--robot", "quadruped", "--spec", str(toy), "--out", str(trials), "--force", *FAST)
    )
    assert "not a learning run" in line
    old = outdir.read_marker(trials / "trial-01")["run_id"]
    (trials / "trial-01" / "notes.txt").write_text("inside the old set")
    r = _learn(
        "--robot", "quadruped", "--spec", str(toy), "--out", str(trials), "--trials", "2", "--force", *FAST
    )
    assert r.exit_code == 0  # the whole set was replaced
    assert (
        outdir.read_marker(trials / "trial-01")["run_id"] != old
        and not (trials / "trial-01" / "notes.txt").exists()
    )


def test_a_forced_run_killed_before_the_swap_leaves_the_old_run(monkeypatch, tmp_path):
    run = tmp_path / "run"
    lr, _ = _new(run)
    runmod.execute(run, lr)
    before = _tree(run)

    def killed(new, target):
        raise KeyboardInterrupt

    monkeypatch.setattr(outdir, "_swap", killed)
    with pytest.raises(KeyboardInterrupt):
        _new(run, force=True)
    assert _tree(run) == before
    assert [p.name for p in tmp_path.iterdir()] == ["run"]
    # a SIGKILLed replacement leaves a marked, unlocked sibling: the next claim removes it (never the run)
    stale = tmp_path / ".run.dedsctl-new-x1"
    stale.mkdir()
    (stale / ".dedsctl-run").write_text(json.dumps(outdir.marker("run")))
    monkeypatch.undo()
    lr, _ = _new(run, force=True)
    runmod.execute(run, lr)
    assert not stale.exists() and (run / "metrics.json").is_file()


def test_replacement_without_renameat2_uses_two_renames(monkeypatch, tmp_path):
    monkeypatch.setattr(outdir, "_exchange", lambda a, b: False)
    run = tmp_path / "run"
    lr, _ = _new(run)
    runmod.execute(run, lr)
    old_id = outdir.read_marker(run)["run_id"]
    lr, _ = _new(run, force=True)
    runmod.execute(run, lr)
    assert outdir.read_marker(run)["run_id"] != old_id
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_a_file_or_a_dangling_link_as_out_is_refused(toy, tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    assert "is a file" in _one_line(
        _learn("--robot", "quadruped", "--spec", str(toy), "--out", str(f), "--force", *FAST))
    with pytest.raises(UserError, match="exists and is not a directory"):
        _new(f, force=True)
    assert f.read_text() == "x"
    dangling = tmp_path / "dangling"
    dangling.symlink_to(tmp_path / "nowhere")
    assert "symbolic link" in _one_line(
        _learn("--robot", "quadruped", "--spec", str(toy), "--out", str(dangling), *FAST))
    assert not (tmp_path / "nowhere").exists()


# --------------------------------------------------------------------------- item 3: locks
_HOLDER = textwrap.dedent("""
    import sys
    from dedsctl import outdir, runlock
    outdir.claim_existing(sys.argv[1], "run")
    print("locked", flush=True)
    sys.stdin.readline()
""")


def test_a_second_writer_is_refused_while_the_first_holds_the_run(toy, tmp_path):
    run = tmp_path / "run"
    assert _learn("--robot", "quadruped", "--spec", str(toy), "--out", str(run), *FAST).exit_code == 0
    holder = subprocess.Popen([sys.executable, "-c", _HOLDER, str(run)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert holder.stdout.readline().strip() == "locked"
        for args in (["--resume", str(run), "--steps", "50"], ["--robot", "quadruped", "--spec", str(toy),
                                                              "--out", str(run), "--force", *FAST[:-1]]):
            line = _one_line(_learn(*args, "-q"))
            assert f"is in use by another dedsctl process (pid {holder.pid})" in line
        assert json.loads((run / "checkpoint.json").read_text())["step_index"] == 40
    finally:
        holder.kill()  # SIGKILL: the lock dies with the process
        holder.wait(timeout=30)
    assert _learn("--resume", str(run), "--steps", "50").exit_code == 0


def test_two_new_runs_into_one_directory_in_one_process(tmp_path):
    run = tmp_path / "run"
    _new(run)  # claimed, not yet executed: still locked
    with pytest.raises(UserError, match="already holds a run"):
        _new(run)
    with pytest.raises(UserError, match="in use by another dedsctl process"):
        _new(run, force=True)
    with pytest.raises(UserError, match="in use by another dedsctl process"):
        _resume(run)


# --------------------------------------------------------------------------- item 4: checkpoints
@pytest.fixture(scope="module")
def _finished_template(tmp_path_factory):
    run = tmp_path_factory.mktemp("template") / "run"
    lr, _ = _new(run)
    runmod.execute(run, lr)
    return run


@pytest.fixture
def finished(_finished_template, tmp_path):
    """A finished 40-step run (copied: writing the figures of a run costs a second)."""
    run = tmp_path / "run"
    shutil.copytree(_finished_template, run)
    return run


def _edit(run: Path, change) -> None:
    ck = json.loads((run / "checkpoint.json").read_text())
    change(ck)
    (run / "checkpoint.json").write_text(json.dumps(ck))


def _drop_record(ck):
    ck["records"].pop()
    ck["step_index"] -= 1


def _double_count(ck):
    ck["model"]["transitions"][0]["count"] += 1


def _impossible_state(ck):
    ck["records"][3]["state"] = "0x"


def _bool_count(ck):
    ck["model"]["transitions"][0]["count"] = True


def _unknown_action(ck):
    ck["records"][0]["action"] = "fly"


def _bad_rng(ck):
    ck["rng"]["state"] = {"state": -1}


def _set(key, value):
    def change(ck):
        ck[key] = value
    return change


@pytest.mark.parametrize("change, message", [
    (_set("step_index", 30), "step_index is 30 but there are 40 step records"),
    (_drop_record, "the model counts"),
    (_set("format", 2), "checkpoint format 2 is not one this dedsctl reads"),
    (_impossible_state, "'0x' is not a state of this spec"),
    (_double_count, "the model counts"),
    (_bool_count, "count"),
    (_unknown_action, "action 'fly' is not one this supervisor offers"),
    (_bad_rng, "random generator state is malformed"),
    (_set("resets", 99), "resets is 99"),
    (_set("model", []), "model"),
])
def test_an_edited_checkpoint_is_refused_in_one_line(finished, change, message):
    _edit(finished, change)
    with pytest.raises(UserError, match="edited or is damaged|not one this dedsctl reads") as err:
        _resume(finished, steps=50)
    assert message in str(err.value) and "\n" not in str(err.value)
    assert str(err.value).startswith(str(finished / "checkpoint.json"))
    _new(finished.parent / "other")  # the refused resume released its lock: others may claim


def test_a_run_without_checkpoint_is_refused_never_restarted(toy, tmp_path):
    run = tmp_path / "run"
    assert _learn("--robot", "quadruped", "--spec", str(toy), "--out", str(run), *FAST).exit_code == 0
    metrics = (run / "metrics.json").read_bytes()
    (run / "checkpoint.json").unlink()
    line = _one_line(_learn("--resume", str(run), "--steps", "60"))
    assert "has no checkpoint.json" in line
    assert (run / "metrics.json").read_bytes() == metrics


def test_a_corrupt_or_deep_checkpoint_is_one_line(finished):
    (finished / "checkpoint.json").write_bytes(b"[" * 100_000)
    with pytest.raises(UserError, match="nested too deeply"):
        _resume(finished)
    (finished / "checkpoint.json").write_bytes(b'{"format": 1, "step_index": \xff}')
    with pytest.raises(UserError, match="not UTF-8"):
        _resume(finished)


def test_a_fresh_run_has_a_valid_step_zero_checkpoint(tmp_path):
    run = tmp_path / "run"
    _new(run)
    runlock.release(run)
    lr = _resume(run)  # killed before its first periodic checkpoint: resumable from step 0
    assert lr.step_index == 0
    runmod.execute(run, lr)
    assert json.loads((run / "checkpoint.json").read_text())["step_index"] == 40


def test_an_old_run_without_marker_is_resumed_and_then_marked(finished):
    (finished / ".dedsctl-run").unlink()
    lr = _resume(finished, steps=45)
    assert outdir.read_marker(finished)["kind"] == "run"
    assert runmod.execute(finished, lr)["steps"] == 45


# --------------------------------------------------------------------------- SIGTERM and Ctrl-C
class _SignalAt(ToyBackend):
    """Sends this process a signal while executing call ``at`` (as `kill` would, mid-physics)."""

    def __init__(self, at: int, sig: int, times: int = 1) -> None:
        super().__init__(0)
        self.at, self.sig, self.times = at, sig, times

    def execute(self, composite):
        if self.calls + 1 == self.at:
            for _ in range(self.times):
                os.kill(os.getpid(), self.sig)
        return super().execute(composite)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_mid_step_stops_after_the_step_with_a_valid_checkpoint(tmp_path, sig):
    run = tmp_path / "run"
    lr, _ = _new(run, backend=_SignalAt(17, sig))
    with pytest.raises(KeyboardInterrupt):
        runmod.execute(run, lr)
    ck = json.loads((run / "checkpoint.json").read_text())
    assert ck["step_index"] == 17 and len(ck["records"]) == 17
    assert signal.getsignal(signal.SIGTERM) is not None
    lr = _resume(run)
    assert runmod.execute(run, lr)["steps"] == 40


def test_sigterm_to_a_learn_process_checkpoints(tmp_path):
    script = textwrap.dedent(f"""
        import os, sys, time
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from learning_fake import ToyBackend, ToySupervisor
        import dedsctl.learning.trials as cli_learn
        from dedsctl.cli import main

        class Slow(ToyBackend):
            def execute(self, c):
                if self.calls == 5:
                    print("running", flush=True)
                time.sleep(0.02)
                return super().execute(c)

        cli_learn.load_supervisor = lambda p: ToySupervisor()
        cli_learn.make_backend = lambda *a: Slow(0)
        main(sys.argv[1:])
    """)
    spec = tmp_path / "toy.yaml"
    spec.write_text("name: toy\n")
    run = tmp_path / "run"
    p = subprocess.Popen([sys.executable, "-c", script, "learn", "--robot", "quadruped", "--spec", str(spec),
                          "--out", str(run), "--steps", "5000", "--gif-actions", "0", "-q"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    assert p.stdout.readline().strip() == "running"
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "checkpoint saved" in err and "Traceback" not in err
    ck = json.loads((run / "checkpoint.json").read_text())
    assert 5 <= ck["step_index"] < 5000 and ck["step_index"] == len(ck["records"])


# --------------------------------------------------------------------------- edited config.json, model.json
@pytest.mark.parametrize("change, message", [
    (lambda c: c.pop("robot"), "robot: Field required"),
    (lambda c: c.__setitem__("spec", "specs/x.yaml"), "spec: Input should be a valid dictionary"),
    (lambda c: c.__setitem__("format", 7), "format: Input should be 1"),
    (lambda c: c.__setitem__("transfer", {"run": 3}), "transfer.run"),
])
def test_an_edited_config_is_refused_in_one_line(toy, finished, change, message):
    cfg = json.loads((finished / "config.json").read_text())
    change(cfg)
    (finished / "config.json").write_text(json.dumps(cfg))
    line = _one_line(_learn("--resume", str(finished), "--steps", "50"))
    assert message in line and "config was edited or is damaged" in line


def test_a_damaged_model_is_refused_as_transfer_source(toy, finished, tmp_path):
    m = json.loads((finished / "model.json").read_text())
    m["transitions"][0]["count"] = "many"
    (finished / "model.json").write_text(json.dumps(m))
    line = _one_line(_learn("--robot", "quadruped", "--spec", str(toy), "--out", str(tmp_path / "new"),
                            "--model", str(finished), *FAST))
    assert "not a transition model: transitions.0.count" in line
    (finished / "model.json").unlink()
    ck = json.loads((finished / "checkpoint.json").read_text())
    ck["model"]["transitions"][0]["state"] = "zz"
    (finished / "checkpoint.json").write_text(json.dumps(ck))
    assert "'zz' is not a state of this spec" in _one_line(
        _learn(
            "--robot",
            "quadruped",
            "--spec",
            str(toy),
            "--out",
            str(tmp_path / "new"),
            "--model",
            str(finished),
            *FAST,
        )
    )


def test_resume_through_a_symlink_writes_the_run_it_points_to(finished, tmp_path):
    link = tmp_path / "latest"
    link.symlink_to(finished, target_is_directory=True)
    lr = _resume(link, steps=45)
    with pytest.raises(UserError, match="in use"):
        _resume(finished)  # the same run under its own name is locked too
    assert runmod.execute(link, lr)["steps"] == 45
    assert link.is_symlink() and json.loads((finished / "checkpoint.json").read_text())["step_index"] == 45


def test_a_symlink_planted_in_a_run_is_refused_on_resume(finished, tmp_path):
    precious = tmp_path / "bashrc"
    precious.write_text("precious")
    (finished / "metrics.json").unlink()
    (finished / "metrics.json").symlink_to(precious)
    with pytest.raises(UserError, match="metrics.json is a symbolic link"):
        _resume(finished, steps=45)
    assert precious.read_text() == "precious"


_CLAIMER = textwrap.dedent("""
    import os, sys, time
    from dedsctl import outdir, runlock
    from dedsctl.errors import UserError
    while not os.path.exists(sys.argv[2]):
        time.sleep(0.001)
    try:
        outdir.claim_new(sys.argv[1], "run", False, {"config.json": b"{}"})
        print("won", flush=True)
        sys.stdin.readline()
    except UserError as err:
        print("refused", err, flush=True)
""")


def test_of_simultaneous_new_runs_into_one_directory_exactly_one_wins(tmp_path):
    target, go = tmp_path / "run", tmp_path / "go"
    procs = [subprocess.Popen([sys.executable, "-c", _CLAIMER, str(target), str(go)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True, cwd=ROOT) for _ in range(4)]
    go.write_text("")
    try:
        answers = [p.stdout.readline().strip() for p in procs]
    finally:
        for p in procs:
            p.kill()
            p.wait(timeout=30)
    assert sorted(a.split()[0] for a in answers) == ["refused", "refused", "refused", "won"], answers
    assert outdir.read_marker(target) is not None and not [
        p for p in tmp_path.iterdir() if "dedsctl-new" in p.name
    ]
