"""Learner runs on fake backends: run directory files, resume, transfer, safety, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from learning_fake import ToyBackend, ToySupervisor

from dedsctl.errors import UserError
from dedsctl.learning import ActionSpace, LearnerConfig, get_task, new_run, resume_run
from dedsctl.learning import run as runmod
from dedsctl.learning.rundir import RUN_FILES, read_json

SHORT = {"steps": 400, "schedule": {"decay_steps": 150, "explore_until": 300}, "checkpoint_every": 50}


def _config(**kw) -> LearnerConfig:
    data = {**SHORT, **kw}
    return LearnerConfig.model_validate(data)


def _start(path: Path, task: str = "turn-ccw", backend=None, sup=None, force: bool = False, **kw):
    sup = sup or ToySupervisor()
    cfg = _config(**kw)
    actions = ActionSpace(sup, supervised=cfg.supervised)
    learner = new_run(
        path, backend=backend or ToyBackend(), actions=actions, task=get_task(task), config=cfg,
        robot="toy", spec_path=None, force=force,
    )
    return learner, actions


def test_run_writes_every_file_and_learns_the_ring(tmp_path):
    learner, _ = _start(tmp_path / "run")
    summary = runmod.execute(tmp_path / "run", learner)
    files = {p.name for p in (tmp_path / "run").iterdir()}
    assert set(RUN_FILES) <= files
    cfg = read_json(tmp_path / "run" / "config.json")
    assert cfg["learner"]["seed"] == 0 and cfg["versions"]["numpy"] and cfg["task"] == "turn-ccw"
    metrics = read_json(tmp_path / "run" / "metrics.json")
    assert len(metrics["steps"]) == 400
    assert {"state", "action", "next_state", "reward", "epsilon"} <= set(metrics["steps"][0])
    s = metrics["summary"]
    for key in ("eval_rad_per_step", "safety_violations", "unobserved_transition_fraction", "steps"):
        assert key in s
    assert s["steps"] == 400 and s["safety_violations"] == 0
    assert s["eval_rad_per_step"] == pytest.approx(0.36, abs=0.06)
    assert summary["central_cycle"]["actions"] == ["L", "L", "L"]
    model = read_json(tmp_path / "run" / "model.json")
    assert set(model["policy"].values()) == {"L"}
    assert {"count", "p", "q"} <= set(model["transitions"][0])
    assert (tmp_path / "run" / "policy.svg").read_text().lstrip().startswith(("<?xml", "<svg"))
    assert (tmp_path / "run" / "learning_curve.png").read_bytes()[:4] == b"\x89PNG"
    # the evaluation phase is greedy and frozen
    ev = [r for r in metrics["steps"] if r["evaluation"]]
    assert len(ev) == 100 and all(r["epsilon"] == 0 and not r["explored"] for r in ev)


def test_turn_cw_learns_the_other_way(tmp_path):
    learner, _ = _start(tmp_path / "cw", task="turn-cw")
    s = runmod.execute(tmp_path / "cw", learner)
    assert s["eval_rad_per_step"] == pytest.approx(0.36, abs=0.06)
    assert s["eval_yaw_per_step"] < 0
    assert set(s["central_cycle"]["actions"]) == {"R"}


def test_no_supervisor_counts_violations(tmp_path):
    learner, _ = _start(tmp_path / "flat", supervised=False)
    s = runmod.execute(tmp_path / "flat", learner)
    assert s["safety_violations"] > 0 and s["resets"] == s["safety_violations"]
    assert any(r["action"] == "X" for r in learner.records)


def test_a_reported_fall_is_a_violation_and_resets(tmp_path):
    learner, _ = _start(tmp_path / "fall", backend=ToyBackend(hold_falls=True))
    s = runmod.execute(tmp_path / "fall", learner)
    holds = [r for r in learner.records if r["action"] == "H"]
    assert holds and all(r["fell"] and r["safety_violation"] and r.get("reset") for r in holds)
    assert s["falls"] == len(holds) == s["safety_violations"]


def test_planning_sets_q_to_value_iteration(tmp_path):
    from dedsctl.learning import value_iteration

    learner, actions = _start(tmp_path / "plan", plan_every=40, steps=120)
    learner.run()
    vi = value_iteration(learner.model, learner.config.gamma, is_terminal=lambda s: not actions.is_safe(s),
                         allowed=actions.names)
    # the last plan was at step 120, so the values are exactly value iteration's
    for (x, a, y), v in vi.q3.items():
        assert learner.model.q3(x, a, y) == pytest.approx(v, abs=1e-6)
    assert all(learner.greedy_action(s) == "L" for s in ("01", "10", "11"))


def test_supervised_never_chooses_disabled(tmp_path):
    learner, _ = _start(tmp_path / "sup")
    runmod.execute(tmp_path / "sup", learner)
    assert all(r["action"] != "X" for r in learner.records)


def test_interrupt_checkpoints_and_resume_continues_with_same_counts(tmp_path):
    run = tmp_path / "run"
    learner, actions = _start(run, backend=ToyBackend(fail_at=131))
    with pytest.raises(KeyboardInterrupt):
        runmod.execute(run, learner)
    ck = read_json(run / "checkpoint.json")
    assert ck["step_index"] == 130 and len(ck["records"]) == 130
    counts = {(t["state"], t["action"], t["next_state"]): t["count"] for t in ck["model"]["transitions"]}
    assert sum(counts.values()) == 130
    resumed = resume_run(
        run, backend=ToyBackend(), actions=actions, task=get_task("turn-ccw"), spec_path=None
    )
    assert resumed.step_index == 130
    again = {(x, a, y): n for x, a, y, n in resumed.model.triples()}
    assert again == counts
    assert resumed.rng.bit_generator.state == ck["rng"]
    s = runmod.execute(run, resumed)
    assert s["steps"] == 400 and s["resumes"] == [130]
    m = read_json(run / "metrics.json")
    assert [r["step"] for r in m["steps"]] == list(range(400))


def test_resume_extends_and_refuses_to_shorten(tmp_path):
    run = tmp_path / "run"
    learner, actions = _start(run)
    runmod.execute(run, learner)
    lr = resume_run(
        run, backend=ToyBackend(), actions=actions, task=get_task("turn-ccw"), spec_path=None, steps=450
    )
    assert lr.step_index == 400 and lr.config.steps == 450
    assert runmod.execute(run, lr)["steps"] == 450
    with pytest.raises(UserError, match="would shorten"):
        resume_run(
            run, backend=ToyBackend(), actions=actions, task=get_task("turn-ccw"), spec_path=None, steps=100
        )


def test_resume_refuses_changed_spec(tmp_path):
    run = tmp_path / "run"
    spec = tmp_path / "spec.yaml"
    spec.write_text("name: toy\n")
    cfg = _config()
    actions = ActionSpace(ToySupervisor())
    lr = new_run(
        run,
        backend=ToyBackend(),
        actions=actions,
        task=get_task("turn-ccw"),
        config=cfg,
        robot="toy",
        spec_path=spec,
    )
    runmod.execute(run, lr)
    # the supervisor changed (one more action)
    with pytest.raises(UserError, match="supervisor differs"):
        resume_run(run, backend=ToyBackend(), actions=ActionSpace(ToySupervisor(extra_action=True)),
                   task=get_task("turn-ccw"), spec_path=spec)
    # the spec file changed
    spec.write_text("name: toy\ndescription: changed\n")
    with pytest.raises(UserError, match="spec .* changed"):
        resume_run(run, backend=ToyBackend(), actions=actions, task=get_task("turn-ccw"), spec_path=spec)
    with pytest.raises(UserError, match="learns 'turn-ccw'"):
        spec.write_text("name: toy\n")
        resume_run(run, backend=ToyBackend(), actions=actions, task=get_task("turn-cw"), spec_path=spec)


def test_never_overwrites_without_force(tmp_path):
    run = tmp_path / "run"
    learner, _ = _start(run)
    runmod.execute(run, learner)
    with pytest.raises(UserError, match="already holds a run.*--force"):
        _start(run)
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("precious")
    cfg = _config()
    with pytest.raises(UserError, match="not a dedsctl learning run"):
        new_run(other, backend=ToyBackend(), actions=ActionSpace(ToySupervisor()), task=get_task("turn-ccw"),
                config=cfg, robot="toy", spec_path=None, force=True)
    assert (other / "notes.txt").read_text() == "precious"
    lr, _ = _start(run, force=True)  # --force replaces a run
    assert sorted(p.name for p in run.iterdir()) == [
        ".dedsctl-lock",
        ".dedsctl-run",
        "checkpoint.json",
        "config.json",
    ]
    assert lr.step_index == 0


def test_transfer_counts_and_offline_policy(tmp_path):
    src = tmp_path / "ccw"
    learner, actions = _start(src)
    runmod.execute(src, learner)
    cfg = _config()
    lr = new_run(tmp_path / "cw", backend=ToyBackend(), actions=actions, task=get_task("turn-cw"), config=cfg,
                 robot="toy", spec_path=None, transfer_from=src)
    src_counts = {(x, a, y): n for x, a, y, n in learner.model.triples()}
    assert {(x, a, y): n for x, a, y, n in lr.model.triples()} == src_counts
    # value iteration on the transferred model, priced with turn-cw's reward, already turns clockwise
    for s in ("01", "10", "11"):
        assert lr.greedy_action(s) == "R"
    t = read_json(tmp_path / "cw" / "config.json")["transfer"]
    assert t["offline"] and t["source_task"] == "turn-ccw" and t["priced_triples"] == len(src_counts)
    s = runmod.execute(tmp_path / "cw", lr)
    assert s["eval_yaw_per_step"] < -0.25
    # without off-line seeding the values start from zero
    lr2 = new_run(
        tmp_path / "cw2",
        backend=ToyBackend(),
        actions=actions,
        task=get_task("turn-cw"),
        config=cfg,
        robot="toy",
        spec_path=None,
        transfer_from=src,
        offline=False,
    )
    assert all(lr2.model.q3(x, a, y) == 0.0 for x, a, y, _ in lr2.model.triples())


def test_transfer_learns_faster_than_scratch(tmp_path):
    """turn-cw from a turn-ccw model: off-line seeding makes the first steps already turn clockwise."""
    src = tmp_path / "ccw"
    learner, actions = _start(src)
    runmod.execute(src, learner)
    kw = {"schedule": {"start": 0.3, "floor": 0.1, "decay_steps": 100, "explore_until": 300}}
    early = {}
    for name, transfer in (("scratch", None), ("transfer", src)):
        lr = new_run(tmp_path / name, backend=ToyBackend(seed=5), actions=actions, task=get_task("turn-cw"),
                     config=_config(**kw), robot="toy", spec_path=None, transfer_from=transfer)
        runmod.execute(tmp_path / name, lr)
        early[name] = sum(r["reward"] for r in lr.records[:30]) / 30
    assert early["transfer"] > early["scratch"] + 0.03, early


def test_a_transfer_run_continues_the_sources_decay_or_restarts_it(tmp_path):
    """continue (the default): the source's observations count as decay steps taken, so a source that
    finished its decay starts the new run at the floor, exploiting; restart: ε from the start value again.
    The evaluation phase begins at the run's own explore_until either way."""
    src = tmp_path / "ccw"
    learner, actions = _start(src, explore="ucb", plan="vi")
    runmod.execute(src, learner)
    n_src = learner.model.n_observations
    assert n_src == SHORT["steps"]
    first = {}
    for mode in ("continue", "restart"):
        cfg = _config(explore="ucb", plan="vi", transfer_schedule=mode)
        lr = new_run(tmp_path / mode, backend=ToyBackend(seed=3), actions=actions, task=get_task("turn-cw"),
                     config=cfg, robot="toy", spec_path=None, transfer_from=src)
        on_disk = read_json(tmp_path / mode / "config.json")
        assert on_disk["learner"]["experience"] == (n_src if mode == "continue" else 0)
        assert on_disk["transfer"]["observations"] == n_src
        runmod.execute(tmp_path / mode, lr)
        first[mode] = lr.records
        assert all(r["epsilon"] == 0.0 for r in lr.records[300:]) and lr.records[299]["epsilon"] > 0.0
    assert all(r["epsilon"] == pytest.approx(0.1) for r in first["continue"][:300])
    assert first["restart"][0]["epsilon"] == 1.0 and first["restart"][149]["epsilon"] > 0.1
    # restart's all-out optimistic phase explores every step; continue's floor mostly exploits the model
    assert all(r["explored"] for r in first["restart"][:150])
    assert sum(r["explored"] for r in first["continue"][:150]) < 40


def test_the_decay_counts_experience_taken_before_step_0():
    from dedsctl.learning.exploration import EpsilonSchedule

    s = EpsilonSchedule(start=1.0, floor=0.1, decay_steps=300, explore_until=1000)
    assert s.epsilon(100, experience=50) == pytest.approx(s.epsilon(150))
    assert s.epsilon(0, experience=300) == s.epsilon(0, experience=5000) == 0.1
    assert s.decaying(0, 299) and not s.decaying(0, 300) and not s.decaying(1, 299)
    assert s.epsilon(1000, experience=5000) == 0.0  # the evaluation phase: the run's own steps
    assert s.epsilon(999, experience=5000) == 0.1


def test_transfer_bad_input(tmp_path):
    actions = ActionSpace(ToySupervisor())
    cfg = _config()
    with pytest.raises(UserError, match="not a run directory"):
        new_run(tmp_path / "x", backend=ToyBackend(), actions=actions, task=get_task("turn-cw"), config=cfg,
                robot="toy", spec_path=None, transfer_from=tmp_path / "nope")
    src = tmp_path / "src"
    learner, _ = _start(src, steps=60)
    runmod.execute(src, learner)
    m = json.loads((src / "model.json").read_text())
    m["predicates"] = ["p", "q", "r"]
    (src / "model.json").write_text(json.dumps(m))
    with pytest.raises(UserError, match="predicates p, q, r"):
        new_run(tmp_path / "y", backend=ToyBackend(), actions=actions, task=get_task("turn-cw"), config=cfg,
                robot="toy", spec_path=None, transfer_from=src)
    (src / "config.json").write_text("{oops")
    with pytest.raises(UserError, match=r"config.json:1:2: malformed JSON"):
        runmod.read_config(src)


def test_bad_learner_options_are_user_errors():
    with pytest.raises(UserError, match="invalid learning option alpha"):
        runmod.learner_config({"alpha": 2.0})
    with pytest.raises(UserError, match="invalid learning option schedule"):
        runmod.learner_config({"schedule": {"floor": 0.9, "start": 0.5}})


def test_quadruped_supervisor_with_fake_backend(tmp_path, quadruped):
    """The real synthesised supervisor: only enabled actions are chosen, no violations."""
    from dedsctl.backends.fake import FakeBackend

    actions = ActionSpace(quadruped)
    cfg = _config(steps=300, schedule={"decay_steps": 100, "explore_until": 250})
    lr = new_run(tmp_path / "q", backend=FakeBackend(quadruped), actions=actions,
                 task=get_task("turn-ccw"), config=cfg, robot="fake", spec_path=None)
    s = runmod.execute(tmp_path / "q", lr)
    assert s["safety_violations"] == 0 and s["supervisor_transitions"] == 5648
    assert s["observed_transitions_outside_supervisor"] == 0
    enabled = {x: {c.name for c in quadruped.enabled(x)} for x in quadruped.states}
    assert all(r["action"] in enabled[r["state"]] for r in lr.records)
    assert 0.0 < s["unobserved_transition_fraction"] < 1.0


def test_transfer_carries_counts_and_measurements_and_reprices_every_triple(tmp_path):
    """--model: p̂ counts and measured yaw carry over; rewards are re-derived for the new task, not copied."""
    src = tmp_path / "ccw"
    learner, actions = _start(src)
    runmod.execute(src, learner)
    lr = new_run(tmp_path / "cw", backend=ToyBackend(), actions=actions, task=get_task("turn-cw"),
                 config=_config(), robot="toy", spec_path=None, transfer_from=src, offline=False)
    source = learner.model
    assert lr.model.n_observations == source.n_observations > 0
    for x, a, y, n in source.triples():
        assert lr.model.count(x, a, y) == n
        yaw = source.mean_measurements(x, a, y)["yaw_change"]
        assert lr.model.mean_measurements(x, a, y)["yaw_change"] == pytest.approx(yaw)
        # turn-ccw paid the yaw change; turn-cw pays its negative on the same measured outcome
        assert source.mean_reward(x, a, y) == pytest.approx(yaw)
        assert lr.model.mean_reward(x, a, y) == pytest.approx(-yaw)
    # what the new run starts from is on disk before its first step (its step-0 checkpoint)
    ck = read_json(tmp_path / "cw" / "checkpoint.json")
    assert sum(r["count"] for r in ck["model"]["transitions"]) == source.n_observations
