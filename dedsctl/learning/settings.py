"""Every learning parameter of :class:`~dedsctl.learning.learner.Learner`, validated and recorded.

A run's ``config.json`` stores this model (``learner``), so a run can be repeated and resumed
with exactly its settings; every interpretation of the paper is one of these fields.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from dedsctl.learning.exploration import EpsilonSchedule
from dedsctl.learning.planning import ExploreMethod, PlanMethod


class LearnerConfig(BaseModel):
    """Every learning parameter (stored in ``config.json`` so a run can be repeated)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    steps: int = Field(1500, ge=1, description="total transitions, learning plus evaluation")
    seed: int = Field(0, ge=0)
    alpha: float = Field(0.2, gt=0.0, le=1.0, description="learning rate α")
    alpha_visits: bool = Field(
        True,
        description="step size max(α, 1/n(x,a,y)): a triple's first observation sets its value to the target",
    )
    gamma: float = Field(0.9, ge=0.0, lt=1.0, description="discount factor γ")
    q_init: float = Field(0.0, description="value of untried actions")
    schedule: EpsilonSchedule = Field(default_factory=EpsilonSchedule)
    supervised: bool = True
    reset_on_violation: bool = Field(
        True, description="end the episode and reset the robot after an unsafe state"
    )
    explore: ExploreMethod = Field(
        "ucb", description="what an exploratory step (probability ε) does: egreedy, a random action (the "
        "paper's); rmax / ucb, the best action on optimistic values planned on the empirical model "
        "(R-max; MBIE-EB bonus for rarely tried actions)",
    )
    plan: PlanMethod = Field(
        "vi", description="after each step: vi (value iteration on p̂), sweep (prioritized sweeping), "
        "none (on-line Q-learning only, as in the paper)",
    )
    plan_every: int | None = Field(
        None, ge=1, description="plan every N steps (default 1; given alone: plan=vi)"
    )
    sweep_budget: int = Field(100, ge=1, description="state backups per step of prioritized sweeping")
    rmax_known: int = Field(
        1, ge=1, description="rmax: a (state, action) pair is known after this many tries"
    )
    rmax_reward: float | None = Field(
        None,
        description="reward per step an unknown pair is assumed to pay (None: best seen + span seen)",
    )
    ucb_c: float = Field(0.5, ge=0.0, description="ucb: bonus c·(reward span)/√n(x,a)")
    lcb_c: float = Field(
        0.0, ge=0.0, description="pessimism to exploit: the greedy and the frozen evaluation policy are "
        "planned on the lower confidence bound r̄(x,a) − c·(reward span)/√n(x,a) (0: on the means)",
    )
    transfer_weight: float = Field(
        1.0, gt=0.0, le=1.0, description="with --model: a transferred observation counts as this many of "
        "the run's own tries in n(x,a) of the confidence bounds (p̂ and r̄ keep every count)",
    )
    transfer_schedule: Literal["continue", "restart"] = Field(
        "continue", description="with --model: continue, the ε decay (and all-out optimism) counts the "
        "transferred observations as steps already taken, so a source that finished its decay starts this "
        "run at the floor, exploiting its model; restart, the decay starts anew at step 0",
    )
    experience: int = Field(
        0, ge=0, description="steps the ε decay counts as taken before step 0 (set by a transfer run with "
        "transfer_schedule=continue: the transferred observations)",
    )
    optimism_through_decay: bool = Field(
        True, description="rmax / ucb: every step of the ε decay is optimistic (then the floor's share); "
        "False: a step is optimistic with probability ε throughout, greedy otherwise",
    )
    optimism_end: Literal["decay", "plateau"] = Field(
        "decay", description="rmax / ucb: when all-out optimism ends: at the end of the ε decay, or "
        "(plateau) earlier, once the greedy policy's long-run rate on the model has not risen for "
        "optimism_patience steps (then ε is the floor)",
    )
    optimism_patience: int = Field(
        100, ge=1, description="plateau: steps without a new best greedy rate that end all-out optimism"
    )
    gait_rate: float = Field(
        0.324,
        description="steps_to_gait: the greedy policy's long-run rate on the model that counts as the gait",
    )
    gait_confirm: float = Field(0.30, description="steps_to_gait: the evaluation rate that confirms it")
    checkpoint_every: int = Field(100, ge=1)
    window: int = Field(50, ge=1, description="moving-average window of the learning curve (steps)")

    @model_validator(mode="before")
    @classmethod
    def _plan_every_alone_means_vi(cls, data: Any) -> Any:
        # Before --plan existed, --plan-every N alone switched value-iteration planning on.
        if isinstance(data, dict) and data.get("plan_every") and "plan" not in data:
            data = {**data, "plan": "vi"}
        return data

    @model_validator(mode="after")
    def _optimism_needs_a_planner(self) -> LearnerConfig:
        if self.explore != "egreedy" and self.plan == "none":
            raise ValueError(
                f"explore={self.explore} values actions by planning on the model; use plan=vi or sweep"
            )
        return self
