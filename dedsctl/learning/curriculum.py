"""A curriculum: stages learned in order, each using the programs learned before it as actions.

``robots/dexter/curriculum.yaml`` lists the stages (docs/dexter.md, "Curriculum")::

    robot: dexter
    evaluation: {episodes: 50}        # achievable episodes per policy and stage
    stages:
      - name: SaccadeTrack            # the program the stage learns (its spec's stage program)
        spec: ../../specs/dexter-stage1.yaml   # relative to this file
        task: mmi
        episodes: 25
        programs: []                  # learned programs of earlier stages used as actions
        learning: {}                  # this stage's EpisodicSettings (stage_learning); the CLI's win
      - ...

A run writes ``DIR/stage-K-NAME`` per stage (one trial) or ``DIR/trial-NN/stage-K-NAME``
(``--trials``), each a stage run of :mod:`dedsctl.learning.stage`; stage K gets the program.json of
every earlier stage of its trial (those it names as its actions, and those they call in turn).
The trials run through :class:`dedsctl.learning.trials.LocalExecutor`.  ``summary.json`` and
``table.md`` hold the stages × trials table (greedy, reference and random success and mean
actions; mean ± std over trials).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, StrictBool, StrictFloat, StrictInt, StrictStr

from dedsctl.errors import Position, UserError
from dedsctl.fileio import atomic_write_bytes
from dedsctl.learning import rundir, trials
from dedsctl.learning.stage import StageConfig, run_stage


class _StageLearningModel(BaseModel):
    """A stage's own EpisodicSettings (every field but ``episodes``, the stage's key); ranges and choices
    are EpisodicSettings' own checks (:func:`stage_learning`)."""

    model_config = ConfigDict(extra="forbid", strict=True)
    alpha: StrictFloat | StrictInt | None = None
    gamma: StrictFloat | StrictInt | None = None
    epsilon: StrictFloat | StrictInt | None = None
    cap: StrictInt | None = None
    catalog_scope: StrictStr | None = None
    pay_programs: StrictBool | None = None
    replay: StrictStr | None = None
    posture: StrictStr | None = None
    untried_first: StrictBool | None = None
    untried_goal: StrictBool | None = None
    skip_stayed: StrictBool | None = None
    epsilon_draw: StrictStr | None = None
    lcb_c: StrictFloat | StrictInt | None = None
    presentations: StrictStr | None = None


class _StageModel(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    name: StrictStr
    spec: StrictStr
    task: Literal["mmi"] = "mmi"
    episodes: StrictInt = Field(25, ge=1, le=10_000)
    programs: list[StrictStr] = Field(default_factory=list, max_length=64)
    learning: _StageLearningModel = Field(default_factory=_StageLearningModel)


class _EvaluationModel(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    episodes: StrictInt = Field(50, ge=1, le=10_000)


class _CurriculumModel(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    robot: StrictStr
    stages: list[_StageModel] = Field(min_length=1, max_length=64)
    evaluation: _EvaluationModel = Field(default_factory=_EvaluationModel)


@dataclass(frozen=True)
class CurriculumStage:
    number: int  # 1-based, curriculum order
    name: str
    spec: str  # resolved path
    task: str
    episodes: int
    programs: tuple[str, ...]
    learning: dict[str, Any] = field(default_factory=dict)  # the file's EpisodicSettings for this stage


@dataclass(frozen=True)
class Curriculum:
    path: str
    robot: str
    stages: tuple[CurriculumStage, ...]
    eval_episodes: int


def load_curriculum(path: str | Path) -> Curriculum:
    """Read and check a curriculum file; every problem one positioned UserError."""
    from dedsctl.backends.robots import validate
    from dedsctl.spec.yamlpos import load_yaml

    located = load_yaml(path)
    if not isinstance(located.data, dict):
        raise UserError("a curriculum is a mapping with 'robot' and 'stages'", Position(str(path), 1, 1))
    model = validate(_CurriculumModel, located.data, located)
    base = Path(path).parent
    seen: dict[str, int] = {}
    stages = []
    for i, st in enumerate(model.stages):
        where = located.position(("stages", i, "name"))
        if st.name in seen:
            raise UserError(f"stage '{st.name}' appears twice (first as stage {seen[st.name]})", where)
        spec = (base / st.spec).resolve()
        if not spec.is_file():
            raise UserError(f"spec '{st.spec}' not found (relative to {Path(path).name})",
                            located.position(("stages", i, "spec")))
        for j, prog in enumerate(st.programs):
            if prog not in seen:
                raise UserError(f"program '{prog}' is not learned by an earlier stage",
                                located.position(("stages", i, "programs", j)))
        seen[st.name] = i + 1
        stages.append(CurriculumStage(i + 1, st.name, str(spec), st.task, st.episodes, tuple(st.programs),
                                      stage_learning(st.learning, located, i)))
    check_stage_programs(stages, model.robot, located)
    return Curriculum(str(path), model.robot, tuple(stages), model.evaluation.episodes)


def stage_learning(model: _StageLearningModel, located: Any, i: int) -> dict[str, Any]:
    """The settings stage ``i`` gives, each checked by EpisodicSettings and refused at its own value."""
    from dedsctl.learning.episodic import EpisodicSettings

    given = model.model_dump(exclude_none=True)
    for key, value in given.items():
        try:
            EpisodicSettings(**{key: value})
        except UserError as err:
            path = ("stages", i, "learning", key)
            value_path = (*path, "__value__")
            raise UserError(err.message, located.position(
                value_path if value_path in located.positions else path)) from None
    return given


def check_stage_programs(stages: Sequence[CurriculumStage], robot: str, located: Any) -> None:
    """Each stage's name is the program its spec's stage learns (later specs call it by that name)."""
    from dedsctl.backends.episodes import find_stage
    from dedsctl.backends.programs import load_programs
    from dedsctl.backends.robots import find_robot

    programs_path = find_robot(robot).parent / "programs.yaml"
    if not programs_path.is_file():
        raise UserError(f"robot '{robot}' has no programs.yaml: a curriculum is for episodic robots",
                        located.position(("robot",)))
    reference = load_programs(programs_path)
    for i, st in enumerate(stages):
        found = find_stage(reference, programs_path, Path(st.spec)).program.name
        if found != st.name:
            raise UserError(f"stage '{st.name}': its spec's stage learns program '{found}'",
                            located.position(("stages", i, "name")))


def stage_dir(parent: Path, stage: CurriculumStage) -> Path:
    return parent / f"stage-{stage.number}-{stage.name}"


# ----------------------------------------------------------------------------- one trial
@dataclass(frozen=True)
class CurriculumTrial:
    """One trial of a curriculum (plain data: it pickles to a worker)."""

    index: int
    seed: int
    out: str  # the trial's directory (the curriculum's directory itself when there is one trial)
    curriculum: str
    episodes: int | None = None  # --episodes: every stage's, overriding the file
    eval_episodes: int | None = None
    figures: bool = True
    eval_jobs: int = 1  # worker processes for each stage's evaluation episodes
    replay: str | None = None  # --replay: every stage's (EpisodicSettings.replay) [its default]
    untried_first: bool | None = None  # --untried-first: every stage's (EpisodicSettings) [its default]
    untried_goal: bool | None = None  # --untried-goal: every stage's (EpisodicSettings) [its default]
    lcb_c: float | None = None  # --lcb-c: every stage's frozen program (EpisodicSettings.lcb_c) [its default]
    presentations: str | None = None  # --presentations: every stage's (EpisodicSettings) [its default]
    skip_stayed: bool | None = None  # --skip-stayed: every stage's (EpisodicSettings) [its default]
    epsilon_draw: str | None = None  # --epsilon-draw: every stage's (EpisodicSettings) [its default]

    def learning(self) -> dict[str, Any]:
        """The EpisodicSettings fields the command line set: they win over each stage's ``learning``
        (the fields neither sets keep their defaults)."""
        given = {"replay": self.replay, "untried_first": self.untried_first,
                 "untried_goal": self.untried_goal, "lcb_c": self.lcb_c,
                 "presentations": self.presentations, "skip_stayed": self.skip_stayed,
                 "epsilon_draw": self.epsilon_draw}
        return {k: v for k, v in given.items() if v is not None}


def run_curriculum_trial(t: CurriculumTrial, progress: Callable[[str], None] = lambda s: None
                         ) -> dict[str, Any]:
    """Every stage in order; returns ``{"stages": [metrics...]}`` (figures of the table only)."""
    cur = load_curriculum(t.curriculum)
    out = Path(t.out)
    out.mkdir(parents=True, exist_ok=True)
    learned: dict[str, str] = {}
    rows = []
    for st in cur.stages:
        run = stage_dir(out, st)
        cfg = StageConfig(
            robot=cur.robot, spec=st.spec, out=str(run), task=st.task, episodes=t.episodes or st.episodes,
            seed=t.seed, programs=tuple(sorted(learned.items())),
            eval_episodes=t.eval_episodes or cur.eval_episodes, figures=t.figures, eval_jobs=t.eval_jobs,
            learning={**st.learning, **t.learning()},  # the command line over the file
        )
        m = run_stage(cfg, lambda s, st=st: progress(f"trial {t.index} stage {st.number} {st.name}: {s}"))
        learned[st.name] = str(run)
        rows.append(table_row(m, st))
    return {"stages": rows}


def table_row(m: dict[str, Any], st: CurriculumStage) -> dict[str, Any]:
    row: dict[str, Any] = {"stage": st.number, "name": st.name, "run": None}
    for k in ("greedy", "reference", "random"):
        ev = m[f"{k}_eval"]
        row[f"{k}_success"] = ev["success_rate"]
        row[f"{k}_actions"] = ev["mean_actions"]
    row["greedy_fallbacks"] = m["greedy_eval"].get("fallbacks")
    prog = m.get("program_eval") or {}  # the frozen program as the next stage runs it
    row["program_success"], row["program_actions"] = prog.get("success_rate"), prog.get("mean_actions")
    row["policy_chain"] = " → ".join(f"{c['state']}:{short_action(c['action'])}" for c in m["policy_chain"])
    row["rewarded_episodes"] = m["rewarded_episodes"]
    row["safety_violations"] = m["safety_violations"]
    row["distractor_reaches"] = m["greedy_eval"]["distractor_reaches"]
    if "posture" in m:
        row["posture_peak_error_deg"] = m["posture"]["peak_error_deg"]
    row["train_seconds"], row["eval_seconds"] = m["train_seconds"], m["eval_seconds"]
    return row


def short_action(action: str) -> str:
    """``reach(left_arm)->left_arm ◁ grab(left_hand)->left_hand`` as ``reach◁grab``; a feature's law keeps
    its feature (``track(blue)``); a program is its name."""
    out = []
    for part in action.split("◁"):
        law, _, rest = part.strip().partition("(")
        arg = rest.split(")")[0]
        out.append(f"{law}({arg})" if law in ("track", "cond") else law)
    return "◁".join(out)


def run_local(t: CurriculumTrial) -> trials.TrialOutcome:
    """One trial in this process (module level: it pickles to the executor's workers)."""
    return trials._outcome(t, lambda: run_curriculum_trial(t))  # type: ignore[arg-type]


# ----------------------------------------------------------------------------- many trials, the table
FIGURES = ("greedy_success", "greedy_actions", "reference_success", "reference_actions",
           "random_success", "random_actions", "program_success", "program_actions")


def aggregate(outcomes: Sequence[trials.TrialOutcome], cur: Curriculum) -> list[dict[str, Any]]:
    """Per stage: mean ± std (population) of each figure over the trials that finished it."""
    out = []
    for st in cur.stages:
        rows = [r for o in outcomes if o.summary for r in o.summary["stages"] if r["stage"] == st.number]
        agg: dict[str, Any] = {"stage": st.number, "name": st.name, "trials": len(rows)}
        for k in (*FIGURES, "posture_peak_error_deg"):
            vals = [float(r[k]) for r in rows if r.get(k) is not None]
            agg[k] = (
                {"mean": float(np.mean(vals)), "std": float(np.std(vals)), "n": len(vals)} if vals else None
            )
        if st.number == 1 and rows and rows[0].get("posture_peak_error_deg") is not None:
            agg["posture_within_10deg"] = sum(r["posture_peak_error_deg"] <= 10.0 for r in rows)
        out.append(agg)
    return out


def table(outcomes: Sequence[trials.TrialOutcome], agg: Sequence[dict[str, Any]]) -> str:
    """A Markdown table: stages × trials, then each stage's mean ± std."""
    head = ("stage", "trial", "greedy succ.", "greedy act.", "ref. succ.", "ref. act.", "random succ.",
            "random act.", "program succ.", "program act.", "greedy chain")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def f(v: Any, fmt: str) -> str:
        return "-" if v is None else fmt.format(v)

    for o in outcomes:
        if o.error is not None:
            lines.append(f"| - | {o.index} | failed: {o.error} |" + " |" * (len(head) - 3))
            continue
        for r in (o.summary or {}).get("stages", []):
            figures = " | ".join(f(r.get(k), "{:.2f}") for k in FIGURES)  # a resumed older row may lack some
            lines.append(f"| {r['stage']} {r['name']} | {o.index} | {figures} | {r['policy_chain']} |")
    for a in agg:
        cells = [f"**{a['stage']} {a['name']}**", f"mean ± std ({a['trials']})"]
        for k in FIGURES:
            v = a[k]
            cells.append("-" if v is None else f"{v['mean']:.2f} ± {v['std']:.2f}")
        extra = a.get("posture_within_10deg")
        cells.append("" if extra is None else f"posture peak ≤ 10°: {extra}/{a['trials']}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


@dataclass
class CurriculumResult:
    parent: Path
    outcomes: list[trials.TrialOutcome]
    aggregate: list[dict[str, Any]]
    table: str
    wall_seconds: float


def run_curriculum(path: str, out: str | Path, seed: int, n_trials: int, jobs: int, episodes: int | None,
                   force: bool, eval_episodes: int | None = None, figures: bool = True,
                   progress: Callable[[str], None] = lambda s: None,
                   on_done: Callable[[trials.TrialOutcome], None] = lambda o: None,
                   replay: str | None = None, untried_first: bool | None = None,
                   untried_goal: bool | None = None, lcb_c: float | None = None,
                   presentations: str | None = None, skip_stayed: bool | None = None,
                   epsilon_draw: str | None = None) -> CurriculumResult:
    """Claim ``out`` (a curriculum directory), run the trials, write summary.json and table.md.

    ``jobs`` processes: over the trials when there are several, else over one trial's evaluation
    episodes (training is sequential; the evaluation's results do not depend on ``jobs``)."""
    cur = load_curriculum(path)  # every problem of the file before anything is created
    parent = Path(out)
    rundir.claim_new(parent, "curriculum", force)
    try:
        t0 = time.perf_counter()
        eval_jobs = jobs if n_trials == 1 else 1  # the trials' processes already use the cores
        queued = [
            CurriculumTrial(i, seed + i, str(parent / f"trial-{i:02d}") if n_trials > 1 else str(parent),
                            str(Path(path).resolve()), episodes, eval_episodes, figures, eval_jobs, replay,
                            untried_first, untried_goal, lcb_c, presentations, skip_stayed, epsilon_draw)
            for i in range(n_trials)
        ]
        rundir.atomic_write_json(parent / "config.json", {
            "kind": "curriculum", "curriculum": str(Path(path).resolve()), "robot": cur.robot,
            "seed": seed, "trials": n_trials, "jobs": jobs, "episodes": episodes, "replay": replay,
            "untried_first": untried_first, "untried_goal": untried_goal, "lcb_c": lcb_c,
            "presentations": presentations, "skip_stayed": skip_stayed, "epsilon_draw": epsilon_draw,
            "eval_episodes": eval_episodes or cur.eval_episodes, "figures": figures,
            "stages": [vars(s) for s in cur.stages], "versions": rundir.versions(),
        })
        if n_trials == 1:  # in this process: progress lines and Ctrl-C as usual
            one = queued[0]
            outcomes = [trials._outcome(one, lambda: run_curriculum_trial(one, progress))]  # type: ignore[arg-type]
            on_done(outcomes[0])
        else:
            outcomes = trials.LocalExecutor(jobs, worker=run_local).run(queued, on_done)  # type: ignore[arg-type]
        wall = time.perf_counter() - t0
        agg = aggregate(outcomes, cur)
        text = table(outcomes, agg)
        rundir.atomic_write_json(parent / "summary.json", {
            "curriculum": str(path), "seed": seed, "trials": n_trials, "jobs": jobs,
            "wall_seconds": round(wall, 1), "aggregate": agg,
            "rows": [{"trial": o.index, "seed": o.seed, "error": o.error,
                      "stages": (o.summary or {}).get("stages")} for o in outcomes],
        })
        atomic_write_bytes(parent / "table.md", (text + "\n").encode())
    finally:
        rundir.release(parent)
    return CurriculumResult(parent, outcomes, agg, text, wall)
