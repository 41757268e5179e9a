"""The on-line learner: Q-learning over supervisor-enabled actions on a backend, planned on p̂.

One step (paper, Sections 5.2 and 6):

1. in the current predicate state x choose an action a among those the supervisor
   enables at x (all concurrent controllers with ``supervised=False``): with
   probability ε an exploratory one, otherwise argmax_a Q(x, a).  With
   ``explore=egreedy`` (the paper's) an exploratory action is uniformly random; with
   ``rmax`` / ``ucb`` it is the argmax of the optimistic values planned on the model
   (untried and rarely tried actions look good), and every step of the ε decay is
   exploratory, the floor's share after it.  Why: optimism must run unbroken to walk
   to far untried actions (random choices rarely get there), but it tries each pair
   once, so the model's best then rests on lucky single observations; the greedy
   steps of the floor re-take whatever looks best, which corrects those before the
   evaluation freezes the policy;
2. the backend executes a until its convergence event and observes y, the yaw
   change and the posture;
3. r = task reward; if y is not a supervisor state, or the backend reports a fall
   (``StepResult.fell``), that is a *safety violation* (:func:`~dedsctl.backends.base.judge_step`):
   counted, never hidden,
   and (by default) the episode ends -- y is terminal (max_b Q(y, b) = 0) and the
   robot is reset;
4. Q(x, a, y) and the counts are updated (:meth:`TransitionModel.update`); with
   ``plan`` vi or sweep, Q(x, a, y) is then re-planned on the model
   (:mod:`~dedsctl.learning.planning`), and the greedy policy's long-run rate on the
   model is recorded (``greedy_rate``, from which ``steps_to_gait`` is computed).

In the evaluation phase (ε = 0) the greedy policy is *frozen* at its first step
(when planning, the model's best long-run policy where the model knows one),
so the phase measures one fixed policy as in the paper's Fig. 5 (right); the
counts and values keep being updated, which does not change the actions taken.

The learner's whole state (model, RNG, step records, frozen policy) round-trips
through :meth:`Learner.state_dict`, which is what checkpoints store.  The robot's
physical state cannot be checkpointed: a resumed run resets the robot to its
initial stable posture and carries on learning from the checkpoint's counts.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from dedsctl.backends.base import Backend, StepResult, judge_step
from dedsctl.learning.actions import ActionSpace
from dedsctl.learning.analysis import best_policy
from dedsctl.learning.empirical import empirical_mdp, fall_counts
from dedsctl.learning.exploration import plateau_reached
from dedsctl.learning.metrics import greedy_rate_on_model
from dedsctl.learning.model import MEASUREMENTS, TransitionModel
from dedsctl.learning.planning import Planner, optimism_for, reward_span, weighted_support
from dedsctl.learning.settings import LearnerConfig
from dedsctl.learning.tasks import Task
from dedsctl.learning.value_iteration import confidence_term

StepCallback = Callable[["Learner", dict[str, Any]], None]

class Learner:
    """Runs steps on a backend and keeps the model, the RNG and the per-step records."""

    def __init__(
        self,
        backend: Backend,
        actions: ActionSpace,
        task: Task,
        config: LearnerConfig,
        model: TransitionModel | None = None,
    ) -> None:
        self.backend = backend
        self.actions = actions
        self.task = task
        self.config = config
        self.model = model if model is not None else TransitionModel(actions.predicates, config.q_init)
        self.rng = np.random.default_rng(config.seed)
        self.step_index = 0
        self.records: list[dict[str, Any]] = []
        self.frozen_policy: dict[str, str] | None = None
        self.state: str | None = None
        self.start_state: str | None = None
        self.resets = 0
        self.resumes: list[int] = []
        self.optimism_ended_at: int | None = None  # optimism_end=plateau: the step all-out optimism ended
        self._terminal_cache: dict[str, bool] = {}
        self.own_tries: dict[tuple[str, str], int] = {}  # n(x, a) of this run's steps (not transferred)
        self.planner = Planner(config.plan, config.gamma, self._terminal, actions.names, config.sweep_budget)

    def _terminal(self, s: str) -> bool:
        """Unsafe states are terminal for planning (cached: planners ask thousands of times per step)."""
        t = self._terminal_cache.get(s)
        if t is None:
            t = self._terminal_cache[s] = not self.actions.is_safe(s)
        return t

    # ------------------------------------------------------------------ robot episodes
    def _reset_seed(self) -> int:
        """Deterministic per (seed, step), so a resumed run resets the way a fresh one would."""
        if self.step_index == 0:
            return self.config.seed
        return (self.config.seed * 1_000_003 + self.step_index) % (2**31)

    def begin(self) -> str:
        """Reset the robot (fresh start or resume) and observe the initial state."""
        for _ in range(10):
            obs = self.backend.reset(seed=self._reset_seed())
            if self.actions.names(obs.state):
                break
        else:
            raise RuntimeError(f"the backend keeps resetting into {obs.state}, where no action is offered")
        self.state = obs.state
        if self.start_state is None:
            self.start_state = obs.state
        return obs.state

    # ------------------------------------------------------------------ policy
    def exploit_names(self, x: str) -> list[str]:
        """The actions a greedy step in x chooses among: with ``lcb_c``, the tried ones (if any).

        Why: under a lower confidence bound an untried pair is the worst case, not ``q_init``;
        a greedy step that took it because every tried pair's bound is below 0 would be an
        exploratory step in disguise (and a frozen policy would rest on it).
        """
        names = list(self.actions.names(x))
        if self.config.lcb_c:
            tried = self.model.tried(x)
            known = [a for a in names if a in tried]
            return known or names
        return names

    def greedy_action(self, x: str) -> str | None:
        """Deterministic greedy choice (ties: tried before untried, then by name) for reports and freezing."""
        names = self.exploit_names(x)
        if not names:
            return None
        tried = self.model.tried(x)
        return max(names, key=lambda a: (self.model.q(x, a), a in tried, a))

    def policy(self) -> dict[str, str]:
        """The policy to report: the frozen evaluation policy if there is one, else the greedy one."""
        states = set(self.model.states()) | set(self.actions.supervisor.states)
        pol = dict(self.frozen_policy or {})
        for s in sorted(states):
            if s not in pol:
                a = self.greedy_action(s)
                if a is not None:
                    pol[s] = a
        return pol

    def choose(self, x: str, epsilon: float, evaluating: bool) -> tuple[str, bool]:
        """(action, explored?) in state x."""
        names = self.actions.names(x)
        if evaluating:
            if self.frozen_policy is None:
                self.frozen_policy = {}
                for s in sorted(set(self.model.states()) | set(self.actions.supervisor.states)):
                    a = self.greedy_action(s)
                    if a is not None:
                        self.frozen_policy[s] = a
                if self.config.plan != "none" and self.start_state is not None and self.model.n_triples:
                    self.frozen_policy.update(self._best_long_run_policy())
            if x not in self.frozen_policy:
                self.frozen_policy[x] = self.greedy_action(x)  # type: ignore[assignment]
            return self.frozen_policy[x], False
        if self.config.explore != "egreedy":
            # optimism all the way down the ε decay, then at the floor's rate (see the module docstring)
            through = self.config.optimism_through_decay
            if (through and self.all_out_optimism()) or (
                epsilon > 0.0 and self.rng.random() < epsilon
            ):
                if self.planner.optimism is None:
                    self.plan()
                return self.planner.optimistic_choice(self.model, x, names, self.rng), True
            return self.model.greedy(x, self.exploit_names(x), self.rng), False
        if epsilon > 0.0 and self.rng.random() < epsilon:
            return names[int(self.rng.integers(len(names)))], True
        return self.model.greedy(x, self.exploit_names(x), self.rng), False

    def all_out_optimism(self) -> bool:
        """Is every step optimistic now (rmax / ucb)?  Until the ε decay ends, or the plateau."""
        return (
            self.config.schedule.decaying(self.step_index, self.config.experience)
            and self.optimism_ended_at is None
        )

    def _check_plateau(self) -> None:
        """optimism_end=plateau: end all-out optimism once the greedy rate stopped rising.

        Why: all-out optimism tries each pair about once (hundreds of pairs, every one worth
        R_max untried), so the model's best cycle rests on single, often lucky, tries until
        greedy steps re-take it; the records show the greedy rate at its final level long
        before the decay ends, and waiting for the fixed end only postpones that correction.
        """
        cfg = self.config
        if cfg.optimism_end != "plateau" or cfg.explore == "egreedy" or not self.all_out_optimism():
            return
        if plateau_reached(self.records, self.step_index, cfg.optimism_patience):
            self.optimism_ended_at = self.step_index

    # ------------------------------------------------------------------ one step
    def step(self) -> dict[str, Any]:
        """Choose, execute, learn; returns the step record (also appended to ``records``)."""
        if self.state is None:
            self.begin()
        assert self.state is not None
        t = self.step_index
        sched = self.config.schedule
        evaluating = sched.in_evaluation(t)
        ended = self.optimism_ended_at is not None and not evaluating
        eps = sched.floor if ended else sched.epsilon(t, self.config.experience)
        x = self.state
        a, explored = self.choose(x, eps, evaluating)
        res: StepResult = self.backend.execute(self.actions.composite(a))
        x_obs, y = res.state, res.next_state
        r = float(self.task.reward(res))
        # A fall is a violation even if the predicates happen to read as a supervisor state
        # (the backend knows from body height and tilt); the robot must then be reset.
        verdict = judge_step(res, self.actions.is_safe, self.config.reset_on_violation)  # the one rule
        fell, violation = verdict.fell, verdict.violation
        terminal = verdict.reset or not self.actions.names(y)
        next_value = 0.0 if terminal else self.model.max_q(y, self.actions.names(y))
        meas = {k: float(getattr(res, k)) for k in MEASUREMENTS}
        self.model.update(
            x_obs, a, y, r, next_value, self.config.alpha, self.config.gamma, meas, self.config.alpha_visits
        )
        self.own_tries[(x_obs, a)] = self.own_tries.get((x_obs, a), 0) + 1
        rec: dict[str, Any] = {
            "step": t,
            "state": x_obs,
            "action": a,
            "next_state": y,
            "reward": r,
            "epsilon": eps,
            "explored": explored,
            "evaluation": evaluating,
            "yaw_change": res.yaw_change,
            "body_height": res.body_height,
            "tilt": res.tilt,
            "converged": res.converged,
            "sim_steps": res.sim_steps,
            "wall_time": res.wall_time,
            "safety_violation": violation,
            "fell": fell,
        }
        if x_obs != x:
            rec["expected_state"] = x  # the backend observed something else at activation time
        if self.config.plan != "none" and (t + 1) % (self.config.plan_every or 1) == 0:
            self.plan(x_obs)
        rec["greedy_rate"] = self.greedy_rate([*self.records, rec])
        # Record first, reset after: an interrupt during the reset leaves a consistent state
        # (state None makes the next step reset again).
        if terminal:
            rec["reset"] = True
            self.resets += 1
        self.records.append(rec)
        self.step_index += 1
        self._check_plateau()
        self.state = None if terminal else y
        if terminal:
            self.begin()
        return rec

    def plan(self, changed: str | None = None) -> None:
        """Planning on the empirical model: Q(x, a, y) ← r̄(x, a, y) + γ V(y) (see :mod:`.planning`).

        Why: every observed transition then informs every value at once, instead of
        one TD update per step; the paper keeps the explicit model precisely so that
        it can serve "as a basis for off-line learning on the empirically derived model".
        ``changed`` is the state whose pair was just observed (prioritized sweeping
        starts there); None re-plans everything.
        """
        cfg = self.config
        if self.planner.method == "none":  # an explicit plan() without a planner: one full value iteration
            planner = Planner("vi", cfg.gamma, self._terminal, self.actions.names)
            planner.update(self.model, None, None)
            self.model.assign_q3(planner.exploitation_q3(self.model))
            return
        opt = optimism_for(cfg.explore, self.model, cfg.gamma, cfg.rmax_known, cfg.rmax_reward, cfg.ucb_c)
        self.planner.update(self.model, changed, opt, self.penalty(), self.support())
        self.model.assign_q3(self.planner.exploitation_q3(self.model))

    def penalty(self) -> float:
        """β of the exploitation's lower confidence bound r̄ − β/√n (``lcb_c`` × the reward span)."""
        return self.config.lcb_c * reward_span(self.model) if self.config.lcb_c else 0.0

    def support(self) -> dict[tuple[str, str], float] | None:
        """n(x, a) of the confidence bounds: own tries + ``transfer_weight`` × transferred ones.

        None when every observation counts fully (no transfer, or weight 1).  Why: a count
        transferred from another task's run was measured in that run's contexts (and is
        re-priced for another reward); weighting it below one of the run's own tries keeps
        pessimism from letting the greedy policy rest on it before the run re-took it.
        """
        w = self.config.transfer_weight
        if w == 1.0 or self.model.n_observations == sum(self.own_tries.values()):
            return None
        return weighted_support(self.model, self.own_tries, w)

    def _best_long_run_policy(self) -> dict[str, str]:
        """The policy with the best long-run average reward on the run's MDP (multichain policy iteration).

        Why at the freeze: the planned values are discounted (γ), and the evaluation measures a
        long-run rate; with a model to plan on, the evaluated policy should be the one that model
        rates best by that measure, not an approximation of it.  With ``lcb_c`` the rewards are
        the lower confidence bounds the greedy policy is planned on: a frozen policy must not
        rest on a pair whose one lucky try is all the model knows of it.
        """
        assert self.start_state is not None
        beta, support = self.penalty(), self.support()

        def bound(x: str, a: str, y: str) -> float:
            n = support.get((x, a), 0.0) if support is not None else self.model.count(x, a)
            return self.model.mean_reward(x, a, y) + confidence_term(0.0, beta, n)

        # Shifted so that every bound is above the 0 the MDP gives a state where nothing was tried
        # (its rules, docs/verify.md): the long-run ranking of the other policies is unchanged.
        # Without a bound (beta 0, the default) the MDP keeps the mean rewards: nothing to shift.
        reward = None
        if beta:
            shift = 1.0 - min((bound(x, a, y) for x, a, y, _ in self.model.triples()), default=0.0)

            def reward(x: str, a: str, y: str) -> float:
                return bound(x, a, y) + shift
        mdp = empirical_mdp(
            self.model, self.start_state, is_unsafe=self._terminal, allowed=self.actions.names,
            reward=reward,
            falls=fall_counts(self.records),
        )
        return {s: a for s, a in best_policy(mdp).policy.items() if self.model.count(s, a)}

    def greedy_rate(self, records: list[dict[str, Any]] | None = None) -> float | None:
        """The long-run rate on the learnt model of the policy the learner would now follow greedily."""
        if self.start_state is None or not self.model.n_triples:
            return None
        return greedy_rate_on_model(
            self.model, self.policy(), self.start_state, lambda s: not self._terminal(s), self.actions.names,
            self.records if records is None else records,
        )

    def run(
        self,
        until: int | None = None,
        on_step: StepCallback | None = None,
        on_checkpoint: Callable[[Learner], None] | None = None,
    ) -> None:
        """Step until ``until`` (default: ``config.steps``), checkpointing every N steps."""
        end = self.config.steps if until is None else until
        every = self.config.checkpoint_every
        while self.step_index < end:
            rec = self.step()
            if on_step is not None:
                on_step(self, rec)
            if on_checkpoint is not None and self.step_index % every == 0:
                on_checkpoint(self)

    def moving_average(self) -> float:
        """Mean reward over the last ``window`` steps (the progress bar's rad/step)."""
        tail = self.records[-self.config.window :]
        return float(np.mean([r["reward"] for r in tail])) if tail else 0.0

    # ------------------------------------------------------------------ checkpoints
    def state_dict(self) -> dict[str, Any]:
        return {
            "step_index": self.step_index,
            "model": self.model.to_dict(),
            "rng": self.rng.bit_generator.state,
            "records": self.records,
            "frozen_policy": self.frozen_policy,
            "start_state": self.start_state,
            "resets": self.resets,
            "resumes": self.resumes,
            "optimism_ended_at": self.optimism_ended_at,
        }

    def load_state_dict(self, data: Mapping[str, Any]) -> None:
        self.step_index = int(data["step_index"])
        self.model = TransitionModel.from_dict(data["model"])
        self.rng = np.random.default_rng()
        self.rng.bit_generator.state = data["rng"]
        self.records = list(data["records"])
        self.own_tries = {}
        for r in self.records:
            key = (str(r["state"]), str(r["action"]))
            self.own_tries[key] = self.own_tries.get(key, 0) + 1
        self.frozen_policy = dict(data["frozen_policy"]) if data.get("frozen_policy") is not None else None
        self.start_state = data.get("start_state")
        self.resets = int(data.get("resets", 0))
        self.resumes = list(data.get("resumes", []))
        self.optimism_ended_at = data.get("optimism_ended_at")
        self.state = None  # the robot must be reset: physics state is not checkpointed
