"""benchmarks/curriculum_targets.py: issue 15's targets read off a curriculum's summary.json.

The chains below are real ones (docs/results.md, seeds 490–499 and 530–539); state labels such as ``X1-``
are the four-valued predicate values, one letter per predicate in spec order.
"""

from __future__ import annotations

import copy
import importlib.util
import json

import pytest
from tests_paths import ROOT

spec = importlib.util.spec_from_file_location(
    "curriculum_targets", ROOT / "benchmarks" / "curriculum_targets.py"
)
ct = importlib.util.module_from_spec(spec)
spec.loader.exec_module(ct)


@pytest.mark.parametrize(
    ("chain", "met"),
    [
        ("XXX:reach → X1X:grab", True),  # the hand at the target first
        ("XXX:SaccadeTrack → 1XX:grab◁reach", True),  # a target fixated first
        ("XXX:grab → XX-:reach → X1-:SaccadeTrack → 11-:reach◁grab", True),
        ("XXX:grab◁reach → X0-:grab", False),  # grasped where nothing was fixated or reached
        ("XXX:grab", False),
        ("", False),  # no policy at the start
    ],
)
def test_fig6_chain(chain, met):
    assert ct.fig6_chain(chain) is met


@pytest.mark.parametrize(
    ("chain", "exact", "either"),
    [
        ("XXX:ReachGrab → 1XX:cond(saturated)◁track(blue)", True, True),
        ("XXX:cond(saturated)◁track(blue) → X--:ReachGrab → 10-:cond(saturated)◁track(blue)", True, True),
        ("XXX:ReachGrab → 1XX:track(blue)◁cond(saturated)", False, True),
        ("XXX:ReachGrab → 1XX:cond(saturated) → 10X:track(blue)", False, False),  # the laws one by one
        ("XXX:cond(saturated)◁track(blue)", False, False),  # no ReachGrab: nothing was held
        ("", False, False),
    ],
)
def test_fig9_chain(chain, exact, either):
    assert ct.fig9_chain(chain) == (exact, either)


def _row(stage, name, greedy, ref, rnd, ga, ra, rnda, chain, **extra):
    return {"stage": stage, "name": name, "greedy_success": greedy, "reference_success": ref,
            "random_success": rnd, "greedy_actions": ga, "reference_actions": ra, "random_actions": rnda,
            "program_success": greedy, "program_actions": ga, "policy_chain": chain, "safety_violations": 0,
            "distractor_reaches": 0, "train_seconds": 100.0, "eval_seconds": 50.0, **extra}


def _summary(stage1_actions: float, stage3_chain: str) -> dict:
    stages = [
        _row(1, "SaccadeTrack", 1.0, 1.0, 1.0, stage1_actions, 1.5, 2.4, "XX:track",
             posture_peak_error_deg=0.0),
        _row(2, "ReachGrab", 0.98, 1.0, 0.94, 3.0, 3.0, 6.7, "XXX:reach → X1X:grab"),
        _row(3, "VisualInspect", 0.92, 0.9, 0.88, 2.4, 2.5, 6.0, stage3_chain),
    ]
    return {"seed": 7, "trials": 2, "wall_seconds": 1.0,
            "rows": [{"trial": i, "seed": 7 + i, "error": None, "stages": stages} for i in range(2)]}


def test_targets_met_and_missed():
    paper = "XXX:ReachGrab → 1XX:cond(saturated)◁track(blue)"
    good = {name: met for name, _, met in ct.targets(_summary(1.7, paper))}
    assert all(good.values())
    other = "XXX:ReachGrab → 1XX:track(blue)◁cond(saturated)"
    bad = {name: met for name, _, met in ct.targets(_summary(2.0, other))}
    assert not bad["stage 1 mean actions ≤ 1.25 × the reference's"]  # 2.0 > 1.25 × 1.5
    assert not bad["stage 3 chain: ReachGrab, then cond ◁ track(blue) (either composite)"]
    assert bad["stage 2 chain: SaccadeTrack or reach before grab"]


def test_the_time_budget_is_read_two_ways():
    """CPU per curriculum (3 stages × (100 + 50) s = 450 s) and alone on two cores (3 × (100 + 25) = 375 s);
    without metrics.json's CPU the summary's wall seconds stand in, labelled so; one trial with a 400 s
    evaluation per stage takes 1500 s and 900 s alone: both rows fail."""
    cpu = "one curriculum ≤ 600 s (CPU s of each, in its process)"
    alone = "one curriculum ≤ 600 s alone on 2 cores (estimate from CPU s: training + evaluation / 2)"
    wall = "one curriculum ≤ 600 s (wall s of each, in its process)"
    per_trial = {i: [(100.0, 50.0)] * 3 for i in range(2)}
    got = {name: (fig, met) for name, fig, met in ct.targets(_summary(1.7, ""), per_trial)}
    assert got[cpu] == ("450–450, over 600 in 0", True) and got[alone] == ("375–375, over 600 in 0", True)
    got = {name: (fig, met) for name, fig, met in ct.targets(_summary(1.7, ""))}  # no CPU known: the wall
    assert got[wall] == ("450–450, over 600 in 0", True)
    got = {name: (fig, met) for name, fig, met in ct.targets(_summary(1.7, ""), {0: [(300.0, 300.0)] * 3,
                                                                               1: [(10.0, 10.0)] * 3})}
    assert got[cpu] == ("60–1800, over 600 in 1", False)  # CPU, not the summary's wall, decides
    slow = copy.deepcopy(_summary(1.7, ""))
    slow["rows"][0]["stages"] = copy.deepcopy(slow["rows"][0]["stages"])
    for st_ in slow["rows"][0]["stages"]:
        st_["eval_seconds"] = 400.0
    got = {name: (fig, met) for name, fig, met in ct.targets(slow)}
    assert got[wall] == ("450–1500, over 600 in 1", False)
    wall_alone = "one curriculum ≤ 600 s alone on 2 cores (estimate from wall s: training + evaluation / 2)"
    assert got[wall_alone] == ("375–900, over 600 in 1", False)


def test_main_prints_a_table_and_refuses_a_missing_summary(tmp_path, capsys):
    (tmp_path / "summary.json").write_text(json.dumps(_summary(1.7, "")))
    assert ct.main([str(tmp_path)]) == 0
    out = capsys.readouterr().out
    line = ("| stage 3 chain: ReachGrab, then cond ◁ track(blue) (either composite) | 0 of 2 (0) "
            "| **missed** |")
    assert line in out
    assert ct.main([str(tmp_path / "nowhere")]) == 2
    err = capsys.readouterr().err
    assert "summary.json: cannot read it" in err and len(err.strip().splitlines()) == 1


def test_composites_counts_held_tries_and_the_kept_one(tmp_path):
    run = tmp_path / "stage-3-VisualInspect"
    run.mkdir()
    ct_, tc_ = ct.COND_TRACK, ct.TRACK_COND
    steps = [
        {"state": "XXX", "action": tc_, "next": "X--", "reward": 0.0},  # nothing held: not counted
        {"state": "X--", "action": "ReachGrab", "next": "1X-", "reward": 0.0},
        {"state": "1X-", "action": tc_, "next": "111", "reward": 3.0},
    ]
    episodes = [
        {"steps": steps},
        {"steps": [{"state": "1XX", "action": ct_, "next": "10X", "reward": 0.0}]},
        # at the chain's state 1XX: cond ◁ track(blue) unpaid, then track(blue) ◁ cond paid first, then both
        {"steps": [{"state": "1XX", "action": tc_, "next": "111", "reward": 2.0}]},
        {"steps": [{"state": "1XX", "action": ct_, "next": "101", "reward": 2.0}]},
    ]
    (run / "episodes.jsonl").write_text("".join(json.dumps(e) + "\n" for e in episodes))
    chain = [{"state": "XXX", "action": "ReachGrab"}, {"state": "1XX", "action": tc_}]
    (run / "metrics.json").write_text(json.dumps({"policy_chain": chain}))
    got = ct.composites(tmp_path)
    assert got == {"cond ◁ track(blue)": [2, 1], "track(blue) ◁ cond": [2, 2], "kept": "track(blue) ◁ cond",
                   "at": {"state": "1XX", "cond ◁ track(blue)": [2, 1], "track(blue) ◁ cond": [1, 1],
                          "paid_first": "track(blue) ◁ cond"}}
    # a chain without ReachGrab: nothing kept after it, no state of its own
    (run / "metrics.json").write_text(json.dumps({"policy_chain": [{"state": "XXX", "action": tc_}]}))
    got = ct.composites(tmp_path)
    assert got["kept"] == "neither" and got["at"]["state"] is None and got["at"]["paid_first"] == "neither"
    assert ct.composites(tmp_path / "elsewhere") is None


def test_start_values_is_value_iteration_on_the_pooled_episodes(tmp_path):
    """Two trials' stage-1 episodes, values worked by hand (γ = 0.8).  From XX, t pays 1 and ends in 1 of
    its 2 tries (the other reaches X- and caps there; nothing was tried at X-, so it is worth 0); s
    reaches 1X, where t pays 1 and ends.  So Q(1X, t) = 1, Q(XX, t) = (1 + 0.8 · 0) / 2 = 0.5 and
    Q(XX, s) = 0.8 · 1 = 0.8 (X1, where t's paid try ended, is worth 5 by its capped self-loop, and an
    absorbing end does not bootstrap from it: 0.5, not 2.5)."""
    episodes = {
        "trial-00": [
            {"rewarded": True, "steps": [{"state": "XX", "action": "t", "next": "X1", "reward": 1.0}]},
            {"rewarded": False, "steps": [{"state": "XX", "action": "t", "next": "X-", "reward": 0.0}]},
        ],
        "trial-01": [
            {"rewarded": True, "steps": [{"state": "XX", "action": "s", "next": "1X", "reward": 0.0},
                                         {"state": "1X", "action": "t", "next": "11", "reward": 1.0}]},
            # X1 valued elsewhere (a capped episode): an absorbing end must not bootstrap from it
            {"rewarded": False, "steps": [{"state": "X1", "action": "u", "next": "X1", "reward": 1.0}]},
        ],
    }
    dirs = []
    for trial, eps in episodes.items():
        run = tmp_path / trial / "stage-1-SaccadeTrack"
        run.mkdir(parents=True)
        (run / "episodes.jsonl").write_text("".join(json.dumps(e) + "\n" for e in eps))
        dirs.append(run)
    state, q = ct.start_values(dirs)
    assert state == "XX"
    assert q["t"] == (pytest.approx(0.5), 2) and q["s"] == (pytest.approx(0.8), 1)
    assert ct.start_values([tmp_path / "none"]) is None


def _single(seed: int, wall: float, stage1_actions: float) -> dict:
    """A one-trial curriculum's summary (``dedsctl curriculum … --seed S``)."""
    one = _summary(stage1_actions, "XXX:ReachGrab → 1XX:cond(saturated)◁track(blue)")
    return {**one, "seed": seed, "trials": 1, "wall_seconds": wall,
            "rows": [{**one["rows"][0], "trial": 0, "seed": seed}]}


def test_pool_reads_single_curricula_as_one_set_with_their_measured_walls(tmp_path, capsys):
    """Three single curricula: rows renumbered in order with their seeds; each run's metrics.json CPU kept
    with its row; the walls are the budget measured (one of 650 s: missed); stage 1's ratio is the set's
    mean, (1.5 + 1.5 + 3.0) / 3 = 2.0 > 1.25 × 1.5, though two of the three runs alone meet it."""
    loaded = []
    for seed, wall, acts in ((640, 400.0, 1.5), (641, 650.0, 1.5), (642, 300.0, 3.0)):
        d = tmp_path / f"L{seed}"
        for n, name in ((1, "SaccadeTrack"), (2, "ReachGrab"), (3, "VisualInspect")):
            run = d / f"stage-{n}-{name}"
            run.mkdir(parents=True)
            cpu_s = {"train": seed - 600.0, "eval": 2.0}
            (run / "metrics.json").write_text(json.dumps({"cpu_seconds": cpu_s}))
        summary = _single(seed, wall, acts)
        (d / "summary.json").write_text(json.dumps(summary))
        loaded.append((d, summary))
    merged, cpu, dirs, walls = ct.pool(loaded)
    assert [(r["trial"], r["seed"]) for r in merged["rows"]] == [(0, 640), (1, 641), (2, 642)]
    assert dirs == [tmp_path / "L640", tmp_path / "L641", tmp_path / "L642"]
    assert cpu == {0: [(40.0, 2.0)] * 3, 1: [(41.0, 2.0)] * 3, 2: [(42.0, 2.0)] * 3}
    assert walls == [400.0, 650.0, 300.0]
    got = {name: (fig, met) for name, fig, met in ct.targets(merged, cpu, walls)}
    assert got["one curriculum ≤ 600 s, measured: the wall of each single-trial run"] == (
        "300–650, over 600 in 1", False)
    assert got["one curriculum ≤ 600 s (CPU s of each, in its process)"] == ("126–132, over 600 in 0", True)
    assert got["stage 1 mean actions ≤ 1.25 × the reference's"] == ("1.33 × (2.00 / 1.50)", False)
    # a multi-trial directory in the pool: its rows join, but no wall stands for one curriculum alone
    many = tmp_path / "C"
    many.mkdir()
    (many / "summary.json").write_text(json.dumps(_summary(1.7, "")))
    merged, _, dirs, walls = ct.pool([*loaded, (many, _summary(1.7, ""))])
    assert walls is None and len(merged["rows"]) == 5 and dirs[3:] == [many / "trial-00", many / "trial-01"]
    assert ct.main(["--pool", *(str(d) for d, _ in loaded)]) == 0
    out = capsys.readouterr().out
    assert "## 3 directories pooled (seeds 640–642, 1350 s wall)" in out
    assert "| one curriculum ≤ 600 s, measured: the wall of each single-trial run | 300–650, over 600 in 1 " \
           "| **missed** |" in out
    assert "| 2 (642) | 1 SaccadeTrack |" in out
