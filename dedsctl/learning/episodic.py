"""Episodic tabular Q(s, a) under the supervisor, paid by the MMI (Hart, Sen & Grupen, §V-VI).

One stage of the curriculum: 25 episodes (``episodes``), each with a reset and the experimenter's new
presentation (its own seed from the run seed: :func:`episode_seed`; whether the experimenter presents
follows a stratified schedule over the episodes by default: ``presentations``,
:func:`presentation_strata`).  In state s (the four-valued
predicate values in spec order, e.g. ``"X0-"``) the robot picks, ε-greedily (constant ε = 0.2), among
the actions the supervisor synthesized from the stage's spec enables at s and that are in the stage's
action set A_i; ties of the greedy choice are broken uniformly.  After the action the one-step update

    Q(s, a) ← Q(s, a) + α (r + γ max_{a' enabled at s'} Q(s', a') − Q(s, a))      (α 0.1, γ 0.8)

with r the level's MMI reward (:mod:`dedsctl.learning.mmi`) measured by the session.  An episode ends

* when the current level's own laws earn a new reward (the paper: "when the current level of the
  hierarchy receives a new reward not in the catalog") or its goal predicate reads 1 (absorbing: the
  update does not bootstrap from s'), or
* at the action cap (20 actions of its level; a time limit, so the last update bootstraps), or when the
  supervisor enables nothing at s.

With ``replay: experience`` (default) -- Lin's (1992) experience replay -- every episode so far is
updated once more when an episode ends, each last first, the oldest first, by the same rule and α, γ: a
transition seen in episode k is backed up 25 − k more times.  The reward of a grasp then reaches the first
action of the episode that earned it at once, and a value two steps from a rare reward (reach, then grab)
catches up with a one-step gamble beside it (grab, repeated until a handed ball arrives) instead of staying
about α behind it: stage 2 presents a graspable object in about 6 of its 25 episodes (25 %).  ``replay:
backward`` replays only the episode just ended (the former default; docs/results.md compares them);
``replay: none`` is plain on-line Q-learning, where a reward moves back one step per later visit;
``replay: model`` sets Q after every step to the update's fixpoint on the empirical model
(:mod:`dedsctl.learning.episodic_model`), which the partly hidden state defeats in stage 2 (docs/mmi.md).
The paper says Q-learning and its numbers, not how often experience is backed up.  The frozen greedy
policy (:func:`frozen_policy`) passes over actions that would hold it in their state for its whole cap
(:func:`stuck_actions`) where another valued action remains, and ranks the rest by a lower bound on
their value (``lcb_c``), so that a handful of lucky tries does not outrank a well-tried action of nearly
the same value.

``untried_goal`` (default on): in a state where the goal predicate reads 0 -- the goal law has its
stimulus and descends, so the level's reward is one action away -- a greedy step first takes an enabled
action never taken in that state (R-max with one visit, there only).  Such states are the rare ones: stage
1 reaches ``10`` (the cue in view after a saccade) in about two of its 25 episodes, and without this the
frozen policy kept whichever action was tried there first (seeds 465, 466: ``track ◁ saccade``, which
lets the saccade hold the head, and never ``track``).  ``untried_first`` does the same in every state;
it also helped stage 1 but spent stage 2's few presentations trying reach and grab where nothing is
graspable (docs/results.md), which states with a descending goal are not.

A program used as an action counts as one action of this level whatever it does inside (Fig. 1).
A safety violation is the project's one rule for Dexter (it cannot fall): a next state the supervisor
does not contain; it is counted, and the episode then ends because nothing is enabled there.
Every random choice comes from numpy Generators seeded from ``seed``.  No simulator is imported here:
the session (a DexterSession or anything with ``reset/observe/execute/programs``) brings it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dedsctl.backends.programs import Persistence
from dedsctl.errors import UserError
from dedsctl.learning.episodic_model import StageModel
from dedsctl.learning.mmi import (
    CATALOG_SCOPES,
    Catalogs,
    control_events,
    level_discovery,
    level_reward,
    pay_events,
)

#: the stream of the exploration Generator (episodes' seeds use the episode's index)
EXPLORATION_STREAM = 2**31 - 1
#: ``replay``: after each episode its transitions are updated once more, last first (``backward``), or
#: every episode so far is (``experience``: Lin's experience replay), or none is (``none``), or after every
#: step Q is the update's fixpoint on the empirical model (``model``: Dyna-Q; episodic_model.py)
REPLAYS = ("experience", "backward", "none", "model")
#: the stream of the presentation schedule (``presentations: stratified``; :func:`presentation_strata`)
STRATA_STREAM = 2**31 - 2
#: ``presentations``: each training episode's presentation decision takes its uniform from a stratified
#: schedule over the stage's episodes (``stratified``: the experimenter presents in the stated share of
#: them, as the paper's "during 25 % of these learning episodes") or draws it alone (``independent``)
PRESENTATIONS = ("stratified", "independent")
#: ``epsilon_draw``: an ε step takes an enabled action uniformly (``uniform``, the paper's ε-greedy) or
#: uniformly among those taken least often in its state so far (``least-tried``; :func:`choose`)
EPSILON_DRAWS = ("uniform", "least-tried")
#: ``posture``: a later stage's saccade draws from the posture model its learned programs carry
#: (``carried``: stage 1's Pr(θ_head | u = u₀), dedsctl/learning/posture.py) or from the uniform grid
POSTURES = ("carried", "uniform")


@dataclass(frozen=True)
class EpisodicSettings:
    """The paper's numbers (§VI) as settings."""

    alpha: float = 0.1
    gamma: float = 0.8
    epsilon: float = 0.2
    episodes: int = 25
    cap: int = 20
    catalog_scope: str = "episode"  # episode | lifetime (dedsctl.learning.mmi)
    pay_programs: bool = False  # True: a chosen program's outcome is a new entry paid to this level
    replay: str = "experience"  # experience | backward | none | model (module docstring)
    posture: str = "carried"  # carried | uniform: the saccade model of a stage after stage 1
    untried_first: bool = False  # a greedy step tries an enabled action never taken in s first (choose())
    untried_goal: bool = True  # ... only where the goal predicate reads 0 (its stimulus is there; choose())
    skip_stayed: bool = False  # a greedy step passes over actions that left this state as it was this episode
    epsilon_draw: str = "uniform"  # uniform | least-tried: which action an ε step takes (choose())
    lcb_c: float = 0.25  # the frozen program ranks Q(s, a) − c · span / √n(s, a) (greedy_policy); 0: by Q
    presentations: str = "stratified"  # stratified | independent: the experimenter's schedule (train())

    def __post_init__(self) -> None:
        for name in ("alpha", "gamma", "epsilon"):
            v = getattr(self, name)
            if (
                isinstance(v, bool)
                or not isinstance(v, (int, float))
                or not math.isfinite(v)
                or not 0 <= v <= 1
            ):
                raise UserError(f"{name} must be a number in [0, 1], not {v!r}")
        v = self.lcb_c
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise UserError(f"lcb_c must be a number ≥ 0, not {v!r}")
        for name in ("episodes", "cap"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise UserError(f"{name} must be a positive integer, not {v!r}")
        for name in ("untried_first", "untried_goal", "skip_stayed"):
            if not isinstance(getattr(self, name), bool):
                raise UserError(f"{name} must be true or false, not {getattr(self, name)!r}")
        if self.replay not in REPLAYS:
            raise UserError(f"replay is one of {', '.join(REPLAYS)}, not {self.replay!r}")
        if self.epsilon_draw not in EPSILON_DRAWS:
            raise UserError(f"epsilon_draw is one of {', '.join(EPSILON_DRAWS)}, not {self.epsilon_draw!r}")
        if self.presentations not in PRESENTATIONS:
            raise UserError(
                f"presentations is one of {', '.join(PRESENTATIONS)}, not {self.presentations!r}"
            )
        if self.posture not in POSTURES:
            raise UserError(f"posture is one of {', '.join(POSTURES)}, not {self.posture!r}")
        if self.catalog_scope not in CATALOG_SCOPES:
            raise UserError(
                f"catalog_scope is one of {', '.join(CATALOG_SCOPES)}, not {self.catalog_scope!r}"
            )


@dataclass
class EpisodeRecord:
    episode: int
    seed: int  # what session.reset() was given
    achievable: bool  # the experimenter presented what the goal needs
    actions: int
    reward: float  # the level's MMI reward summed over the episode
    rewarded: bool  # it ended in a new reward of the level's own laws
    success: bool  # the goal predicate read 1 at its end
    safety_violations: int
    steps: list[dict[str, Any]]  # state, action, next, reward, entity, events, chosen_by, safety_violation
    goal_value: str = "X"  # the goal predicate's value at its end
    presentation_u: float | None = None  # the schedule's uniform session.reset() was given (None: its own)


@dataclass
class TrainingResult:
    q: dict[str, dict[str, float]]
    greedy: dict[str, str]  # state string -> action
    episodes: list[EpisodeRecord]
    program_outcomes: dict[str, dict[str, int]]  # program action -> its outcome counts {-, 0, 1}
    goal_outcomes: dict[str, int] = field(default_factory=dict)  # the goal's final value {-, 0, 1} (X as -)
    # how the frozen program holds a state: its first action's tries in a row, its alternatives
    persistence: Persistence = field(default_factory=Persistence)


@dataclass(frozen=True)
class LearningStage:
    """What train() needs of a stage: the synthesized supervisor, the stage's predicates/actions/goal (its
    program in ``robots/dexter/programs.yaml``) and every law's and program's feedback kind."""

    number: int
    name: str  # the program this stage learns (SaccadeTrack, ReachGrab, VisualInspect)
    spec: Any  # the loaded Spec
    spec_path: Path
    predicates: tuple[Any, ...]  # PredicateBinding, in spec order
    actions: tuple[str, ...]  # A_i
    goal: str
    supervisor: Any
    feedback: dict[str, str]  # law or program name -> direct | indirect, over the stage and its programs
    features: dict[str, str] = field(default_factory=dict)  # rebinding when the learned program runs later
    cap: int = 20

    def code(self, state: Mapping[str, str]) -> str:
        return "".join(state[b.name] for b in self.predicates)

    def enabled(self, code: str) -> list[str]:
        """A_i ∩ the supervisor's enabled actions at ``code``, in the supervisor's order."""
        return [c.name for c in self.supervisor.enabled(code) if c.name in self.actions]


def episode_seed(seed: int, episode: int) -> int:
    """Episode ``episode``'s presentation seed (32 bits) from the run seed: independent streams."""
    return int(np.random.SeedSequence((int(seed), int(episode))).generate_state(1)[0])


def presentation_strata(seed: int, episodes: int) -> list[float]:
    """Episode k's uniform for the experimenter's presentation decision: (π(k) + v_k) / N, π a seeded
    permutation of the N episodes and v_k uniform on [0, 1).

    Why: the paper's experimenter presented "during 25 % of these learning episodes" (stage 2) and
    "roughly 30 % of the time" (stage 1) -- a share of the episodes.  Drawn alone, each episode's
    decision made 3 to 11 of stage 2's 25 episodes graspable in 40 runs; the runs with 5 or fewer
    learned ReachGrab below random on average and held all four collapses, those with 6 or more none
    (docs/results.md, ninth revision).
    Each u_k is still uniform on [0, 1), so an episode is distributed as before, but exactly one falls
    in each [j/N, (j + 1)/N): a decision ``u < p`` holds in ⌊pN⌋ or ⌈pN⌉ of the N episodes (stratified
    sampling), and which episodes they are stays random."""
    rng = np.random.default_rng(np.random.SeedSequence((int(seed), STRATA_STREAM)))
    order = rng.permutation(episodes)
    jitter = rng.random(episodes)
    return [float((order[k] + jitter[k]) / episodes) for k in range(episodes)]


def spec_feedback(spec: Any) -> dict[str, str]:
    out = {str(k): str(v.feedback) for k, v in spec.laws.items()}
    out.update({str(k): str(v.feedback) for k, v in spec.programs.items()})
    return out


def merged_feedback(spec: Any, programs: Mapping[str, Any], base: Path) -> dict[str, str]:
    """The feedback of the stage's laws and programs and, recursively, of its programs' specs (their
    inner events are judged by the spec they were written for); a name direct in one and indirect in
    another is an error."""
    from dedsctl.spec import load_spec

    out: dict[str, str] = {}
    seen: set[Path] = set()

    def add(spec: Any, where: str) -> None:
        for name, kind in spec_feedback(spec).items():
            if out.setdefault(name, kind) != kind:
                raise UserError(f"{where}: '{name}' is {kind} here but {out[name]} in another stage's spec")
        for pname in spec.programs:
            prog = programs.get(pname)
            if prog is None or not prog.spec:
                continue
            path = (base / prog.spec).resolve()
            if path not in seen:
                seen.add(path)
                add(load_spec(path), str(path))

    add(spec, "<stage spec>")
    return out


def load_stage(
    spec_path: str | Path, programs: Mapping[str, Any], programs_path: str | Path
) -> LearningStage:
    """The stage written for ``spec_path`` in ``programs_path`` (programs.yaml), its spec checked and its
    supervisor synthesized; ``programs`` are the session's (a learned program may replace a reference)."""
    from dedsctl.backends.episodes import check_spec, find_stage
    from dedsctl.backends.programs import load_programs
    from dedsctl.spec import load_spec
    from dedsctl.synthesis import synthesize

    spec_path, programs_path = Path(spec_path), Path(programs_path)
    stage = find_stage(load_programs(programs_path), programs_path, spec_path)
    spec = load_spec(spec_path)
    check_spec(stage, spec, str(spec_path))
    feedback = merged_feedback(spec, programs, programs_path.parent)
    prog = stage.program
    return LearningStage(
        stage.number,
        prog.name,
        spec,
        spec_path,
        prog.state,
        prog.actions,
        prog.goal,
        synthesize(spec),
        feedback,
        dict(prog.features),
        prog.cap,
    )


def greedy_policy(
    q: Mapping[str, Mapping[str, float]],
    stays: Mapping[str, set[str]] | None = None,
    tries: Mapping[tuple[str, str], int] | None = None,
    lcb_c: float = 0.0,
    span: float = 1.0,
) -> dict[str, str]:
    """The frozen program's action per state whose value is positive.  A state where every Q is 0 has
    no policy: nothing learned leads to reward from there, the value function is flat (§V: "absorbing
    states correspond to convergence events with Φ̇ = 0"), so the frozen program stops there and reports
    its goal's value, and the evaluation counts a fallback instead of replaying an arbitrary first action.

    Among the valued actions the rank is the lower bound Q(s, a) − ``lcb_c`` · ``span`` / √n(s, a), n the
    tries of a in s (``tries``; :func:`action_tries`), ``span`` the largest reward the stage paid; equal
    bounds go to the larger Q, then the more tries, then the first in the row's order (the supervisor's).

    Why a bound: the program is frozen from 25 episodes, and where the experimenter presents something
    in a quarter or a third of them a value rests on a handful of tries.  Replay drives Q to what those
    few tries paid, so one paid try of a composite outranked an action paid in three of six (stage 1 of
    seed 495 at ``1X``: ``track ◁ saccade``, whose saccade holds the head, over ``track``), and at stage
    2's start two values 0.003 apart, from 8 and 14 tries, chose to reach before anything was fixated
    (seed 492).  A small c (0.25 by default) decides only such near-ties: the chosen action's Q is never
    more than c · span below the best one's, and no action as valuable and better tried is passed over
    (tests/test_episodic.py).  It is pessimism for the policy that is kept, not for exploration, which
    stays the paper's ε-greedy.
    With ``lcb_c`` 0 the rank is argmax Q.

    ``stays`` (state → the actions that would hold a frozen program in that state for its whole cap,
    :func:`stuck_actions`) are passed over when an action of positive value that is not stuck remains: the
    program is deterministic, so while the state stays it takes the same action again.  On-line Q-learning
    keeps such an action valuable -- its update bootstraps from its own state's maximum, Q ← 0.9 Q + 0.1 ·
    0.8 Q, 2 % a visit -- long after the reward it once led to came from something else (stage 1: track at
    ``0-`` with no cue in view, which holds the head).

    Where every valued action is stuck, they all stay candidates.  "Stuck" is counted over all episodes,
    and the state code does not say what the episode hides: stage 2's ``10-`` (a target fixated, reach
    descending) holds every action in the many episodes where nothing graspable is presented, reach
    included, and reach leaves it at once where the ball is (seed 465: 341 of its 359 visits fell in
    episodes without a graspable object).  Passing over all of them left that state without a policy, so
    the frozen ReachGrab stopped there in the next stage.  Passing over a stuck action only ever meant
    preferring one that leaves."""
    return {s: row[0] for s, row in ranked_policy(q, stays, tries, lcb_c, span).items()}


def ranked_policy(
    q: Mapping[str, Mapping[str, float]],
    stays: Mapping[str, set[str]] | None = None,
    tries: Mapping[tuple[str, str], int] | None = None,
    lcb_c: float = 0.0,
    span: float = 1.0,
) -> dict[str, list[str]]:
    """Per state, its candidate actions in :func:`greedy_policy`'s rank, best first: the valued ones
    (Q > 0) that are not stuck, or all valued ones where each is; a state without one is left out.
    The frozen program takes the first and the others in turn where one leaves the state unchanged
    (:func:`persistence`)."""
    out: dict[str, list[str]] = {}
    for s, row in q.items():
        skip = stays.get(s, set()) if stays else set()
        valued = {a: v for a, v in row.items() if v > 0}
        kept = {a: v for a, v in valued.items() if a not in skip} or valued
        if kept:
            ranks = {}
            for a, v in kept.items():
                n = max(1, tries.get((s, a), 1)) if tries else 1
                ranks[a] = (v - lcb_c * span / math.sqrt(n), v, n)  # equal bounds: Q, then tries
            # a stable sort: equal ranks keep the row's order (the supervisor's), the first of them first
            out[s] = sorted(kept, key=lambda a: ranks[a], reverse=True)
    return out


def action_tries(episodes: list[EpisodeRecord]) -> dict[tuple[str, str], tuple[int, int]]:
    """(state, action) → (its recorded tries from that state, the tries that left it)."""
    tries: dict[tuple[str, str], list[int]] = {}
    for ep in episodes:
        for st in ep.steps:
            n = tries.setdefault((st["state"], st["action"]), [0, 0])
            n[0] += 1
            n[1] += st["next"] != st["state"]
    return {k: (n, left) for k, (n, left) in tries.items()}


def stuck_actions(episodes: list[EpisodeRecord], cap: int) -> dict[str, set[str]]:
    """Per state, the actions that left it in at most 1/``cap`` of their recorded tries from it.

    Why 1/cap: a frozen program repeats its action while the state stays, and an action that leaves with
    probability p takes 1/p tries on average; at p ≤ 1/cap that is the whole episode (20 actions), the
    same outcome as never leaving.  An action never tried, or tried once and left, is not stuck.
    """
    return _stuck(action_tries(episodes), cap)


def _stuck(counts: Mapping[tuple[str, str], tuple[int, int]], cap: int) -> dict[str, set[str]]:
    out: dict[str, set[str]] = {}
    for (state, action), (n, left) in counts.items():
        if left * cap <= n:
            out.setdefault(state, set()).add(action)
    return out


def repeatable(policy: Mapping[str, str], episodes: list[EpisodeRecord], cap: int) -> dict[str, int]:
    """The policy states whose action a frozen program takes again when it left the state unchanged, each
    with how many tries in a row it may take there: those where the action is not stuck (it left the state
    in more than 1/``cap`` of its recorded tries, :func:`stuck_actions`), ⌈(n + 2) / (k + 1)⌉ of them for
    n tries of which k left -- the mean number of tries to leave at Laplace's estimate of the rate training
    saw, (k + 1) / (n + 2), so an action that always left is allowed one more try after a miss (at most
    ``cap``).

    Why: a learned program stops after an action that left its state as it was (its value did not
    ascend: the convergence event of a stuck action, which repeated would spend the cap for nothing).
    But an action that leaves its state only on some of its tries (a grasp that closes on the ball in one
    try and misses it in another) is what the learner valued there, and the greedy evaluation takes it
    again until it leaves; stopped after its first miss, the program a later stage runs had cut those
    episodes short (on seeds 590–599 the program figure rose from 0.90 to 0.94 for 592 and from 0.94 to
    0.98 for 591 and 597 with this set and no bound; docs/results.md, eleventh revision).
    Why the bound: without it a program whose action rarely leaves its state retried it to its own cap on
    every call, and a later stage calls it up to its cap times an episode -- 400 actions; one stage 3
    evaluation had not finished after 73 minutes (docs/results.md, twelfth revision)."""
    counts = action_tries(episodes)
    stuck = _stuck(counts, cap)
    return {s: _in_a_row(counts, s, a, cap) for s, a in policy.items() if a not in stuck.get(s, set())}


def _in_a_row(counts: Mapping[tuple[str, str], tuple[int, int]], s: str, a: str, cap: int) -> int:
    """⌈(n + 2) / (k + 1)⌉ for n tries of ``a`` in ``s`` of which k left, at most ``cap``."""
    n, left = counts.get((s, a), (0, 0))
    return min(cap, -(-(n + 2) // (left + 1)))


def persistence(ranked: Mapping[str, list[str]], episodes: list[EpisodeRecord], cap: int,
                counts: Mapping[tuple[str, str], tuple[int, int]] | None = None) -> Persistence:
    """How the frozen program holds each state (:class:`~dedsctl.backends.programs.Persistence`): its
    first action's tries in a row where that action is not stuck (:func:`repeatable`), and the rest of the
    state's ranking as alternatives, each with its own tries in a row by the same rule (1 for a stuck
    one).  Why the same rule: an action that left the state in k of its n training tries is allowed the
    mean number of tries to leave at Laplace's estimate of that rate, whichever rank it has.
    ``counts``: :func:`action_tries` of ``episodes``, when the caller has them already."""
    counts = action_tries(episodes) if counts is None else counts
    stuck = _stuck(counts, cap)

    def tries(s: str, a: str) -> int:
        return 1 if a in stuck.get(s, set()) else _in_a_row(counts, s, a, cap)

    return Persistence(
        {s: tries(s, row[0]) for s, row in ranked.items() if row[0] not in stuck.get(s, set())},
        {s: tuple((a, tries(s, a)) for a in row[1:]) for s, row in sorted(ranked.items()) if len(row) > 1},
    )


def frozen_ranking(q: Mapping[str, Mapping[str, float]], episodes: list[EpisodeRecord],
                   settings: EpisodicSettings,
                   counts: Mapping[tuple[str, str], tuple[int, int]] | None = None) -> dict[str, list[str]]:
    """The ranking a finished stage freezes into its program: :func:`ranked_policy` with the stuck
    actions, the tries and the largest reward of ``episodes`` (``counts``: their :func:`action_tries`,
    when the caller has them already)."""
    counts = action_tries(episodes) if counts is None else counts  # the tries and the stuck actions
    tries = {k: n for k, (n, _) in counts.items()}
    span = max((st["reward"] for ep in episodes for st in ep.steps), default=0.0) or 1.0
    return ranked_policy(q, _stuck(counts, settings.cap), tries, settings.lcb_c, span)


def frozen_policy(q: Mapping[str, Mapping[str, float]], episodes: list[EpisodeRecord],
                  settings: EpisodicSettings) -> dict[str, str]:
    """The policy a finished stage freezes into its program: :func:`greedy_policy` with the stuck
    actions, the tries and the largest reward of ``episodes`` (the first of :func:`frozen_ranking`)."""
    return {s: row[0] for s, row in frozen_ranking(q, episodes, settings).items()}


def choose(
    q: dict[str, dict[str, float]], code: str, enabled: list[str], epsilon: float, rng: np.random.Generator,
    untried: set[str] | None = None, stayed: set[str] | None = None,
    tries: Mapping[str, int] | None = None,
) -> tuple[str, str]:
    """ε-greedy over ``enabled`` (uniform with probability ε, else greedy with uniform tie-breaking).

    ``tries`` (``epsilon_draw: least-tried``; train() passes the counts of every action taken in ``code`` so
    far, over all episodes): an ε step takes, uniformly, one of the enabled actions taken least often
    there instead of any enabled action.  The rate stays ε; what changes is where it goes.  Why: stage 2
    presents a graspable object in 6 or 7 of its 25 episodes, and uniform ε left actions untried in the
    few states those episodes reach (seed 591 on the curriculum of 861c2b8: plain grab never taken at
    ``11-``, the hand at the ball; 597: reach taken once at ``10-`` against grab's 11), so the frozen
    policy kept what a first success made greedy.  Least-tried ε spends the same exploratory steps on
    the gaps first, as a count-based bonus would, without making the greedy step optimistic
    (``untried_first`` does that, and spent presentations where nothing was graspable).

    ``untried`` (``untried_first``, or ``untried_goal`` where the goal reads 0; train() decides): the
    enabled actions never taken in ``code``; a greedy step takes one
    of them, uniformly, before it exploits -- an untried pair read as worth more than any tried one (R-max
    with one visit), so a rarely seen state has each of its actions tried once, not left at Q = 0.

    ``stayed`` (``skip_stayed``): the actions that have left ``code`` as it was earlier in this episode.
    A greedy step passes over them while another enabled action has not: the state did not change, so
    the world most likely answers the same action the same way again.  Why: where one state code stands
    for two situations -- stage 2's ``10-`` is "the window fixated" in the three quarters of the episodes
    that present nothing graspable and "the ball fixated, the hand not there" in the rest -- the action
    an early success made greedy was taken again and again (seed 596: grab 141 times at ``10-``, reach 20
    times and never once where the ball was), and the action that leaves the state where it can was left
    to ε's 4 % a step.  Exploration only: Q-learning is off-policy, every update is the paper's, and the
    ε branch stays uniform over every enabled action.  Opt-in: on seeds 590–599 it cost more curricula
    than it mended (docs/results.md, eleventh revision)."""
    row = q.setdefault(code, {})
    for a in enabled:
        row.setdefault(a, 0.0)
    if rng.random() < epsilon:
        pool = enabled
        if tries is not None:
            least = min(tries.get(a, 0) for a in enabled)
            pool = [a for a in enabled if tries.get(a, 0) == least]  # in the supervisor's order: seeded
        return pool[int(rng.integers(len(pool)))], "explore"
    candidates = [a for a in enabled if a not in stayed] if stayed else enabled
    if not candidates:
        candidates = enabled  # every enabled action has stayed: argmax over all of them again
    fresh = [a for a in candidates if a in untried] if untried else []  # in the supervisor's order: seeded
    if fresh:
        return fresh[int(rng.integers(len(fresh)))], "untried"
    best = max(row[a] for a in candidates)
    ties = [a for a in candidates if row[a] == best]
    return ties[int(rng.integers(len(ties)))], "greedy"


def q_update(
    q: dict[str, dict[str, float]],
    s: str,
    a: str,
    r: float,
    s2: str,
    enabled2: list[str],
    terminal: bool,
    alpha: float,
    gamma: float,
) -> float:
    """One-step Q-learning; returns the new Q(s, a).  Unvisited pairs read 0."""
    future = 0.0 if terminal or not enabled2 else max(q.get(s2, {}).get(b, 0.0) for b in enabled2)
    row = q.setdefault(s, {})
    old = row.get(a, 0.0)
    row[a] = old + alpha * (r + gamma * future - old)
    return row[a]


def _entity(result: Mapping[str, Any], payments: list[Any]) -> str | None:
    """The step's entity: that of its first paid depth-0 event, else of its first event, else of the
    action's primary controller."""
    for pick in (lambda p: p.reward > 0 and p.event.depth == 0, lambda p: p.event.depth == 0):
        for p in payments:
            if pick(p) and p.event.entity is not None:
                return p.event.entity
    ctrls = result.get("controllers") or []
    return ctrls[0].get("entity") if ctrls else None  # the primary comes first


def train(
    session: Any,
    stage: LearningStage,
    settings: EpisodicSettings,
    seed: int,
    on_episode: Callable[[EpisodeRecord], None] | None = None,
) -> TrainingResult:
    """Learn Q(s, a) for ``stage`` on ``session`` over ``settings.episodes`` episodes."""
    rng = np.random.default_rng(np.random.SeedSequence((int(seed), EXPLORATION_STREAM)))
    q: dict[str, dict[str, float]] = {}
    catalogs = Catalogs(settings.catalog_scope)
    programs = session.programs
    records: list[EpisodeRecord] = []
    program_outcomes: dict[str, dict[str, int]] = {}
    goal_outcomes = {"-": 0, "0": 0, "1": 0}
    planner = StageModel([b.name for b in stage.predicates]) if settings.replay == "model" else None
    history: list[list[tuple[str, str, float, str, list[str], bool]]] = []  # every episode's transitions
    tried: dict[str, dict[str, int]] = {}  # s -> a -> times a was taken in s so far (untried, epsilon_draw)
    strata: list[float | None] = (
        list(presentation_strata(seed, settings.episodes)) if settings.presentations == "stratified"
        else [None] * settings.episodes
    )
    for ep in range(settings.episodes):
        ep_seed = episode_seed(seed, ep)
        presentation = session.reset(ep_seed, strata[ep])
        catalogs.begin_episode()
        state = session.observe(stage.predicates)
        code = stage.code(state)
        steps: list[dict[str, Any]] = []
        transitions: list[tuple[str, str, float, str, list[str], bool]] = []
        total, rewarded, violations = 0.0, False, 0
        stayed: dict[str, set[str]] = {}  # this episode: state -> the actions that left it as it was
        while len(steps) < settings.cap and state[stage.goal] != "1":
            enabled = stage.enabled(code)
            if not enabled:
                break
            untried = settings.untried_first or (settings.untried_goal and state[stage.goal] == "0")
            taken = tried.setdefault(code, {})
            fresh = {a for a in enabled if a not in taken} if untried else None
            action, chosen_by = choose(q, code, enabled, settings.epsilon, rng, fresh,
                                       stayed.get(code) if settings.skip_stayed else None,
                                       taken if settings.epsilon_draw == "least-tried" else None)
            taken[action] = taken.get(action, 0) + 1
            result = session.execute(action)
            nxt = session.observe(stage.predicates)
            code2 = stage.code(nxt)
            events = control_events(state, nxt, result, stage.predicates, programs, stage.feedback)
            payments = pay_events(catalogs, events, settings.pay_programs)
            r = level_reward(payments)
            discovered = level_discovery(payments)
            unsafe = not stage.supervisor.is_admissible(code2)
            violations += unsafe
            terminal = discovered or nxt[stage.goal] == "1"
            enabled2 = [] if terminal else stage.enabled(code2)
            q_update(q, code, action, r, code2, enabled2, terminal, settings.alpha, settings.gamma)
            transitions.append((code, action, r, code2, enabled2, terminal))
            if planner is not None:
                planner.observe(code, action, r, code2, terminal)
                for (ps, pa), value in planner.plan(settings.gamma, stage.enabled).items():
                    q.setdefault(ps, {})[pa] = value
            if "program" in result:
                counts = program_outcomes.setdefault(str(result["program"]), {"-": 0, "0": 0, "1": 0})
                counts[str(result["outcome"])] = counts.get(str(result["outcome"]), 0) + 1
            steps.append(
                {
                    "state": code,
                    "action": action,
                    "next": code2,
                    "reward": r,
                    "entity": _entity(result, payments),
                    "chosen_by": chosen_by,
                    "safety_violation": unsafe,
                    "events": [
                        {
                            "configuration": p.event.configuration,
                            "entity": p.event.entity,
                            "depth": p.event.depth,
                            "reward": p.reward,
                        }
                        for p in payments
                    ],
                    **(
                        {"outcome": result["outcome"]}
                        if "program" in result
                        else {"converged": bool(result.get("converged", False))}
                    ),
                }
            )
            total += r
            if code2 == code:
                stayed.setdefault(code, set()).add(action)
            state, code = nxt, code2
            if discovered:
                rewarded = True
                break
        history.append(transitions)
        replayed = {"backward": history[-1:], "experience": history}.get(settings.replay, [])
        for episode in replayed:
            for s, a, r, s2, en2, term in reversed(episode):
                q_update(q, s, a, r, s2, en2, term, settings.alpha, settings.gamma)
        final = state[stage.goal]
        goal_outcomes["-" if final == "X" else final] += 1
        record = EpisodeRecord(
            ep,
            ep_seed,
            bool(presentation.achievable),
            len(steps),
            total,
            rewarded,
            final == "1",
            violations,
            steps,
            final,
            strata[ep],
        )
        records.append(record)
        if on_episode is not None:
            on_episode(record)  # before the next reset: the session still shows the episode's end
    counts = action_tries(records)  # one pass over every step, for the ranking and how it holds a state
    ranking = frozen_ranking(q, records, settings, counts)
    return TrainingResult(q, {s: row[0] for s, row in ranking.items()}, records, program_outcomes,
                          goal_outcomes, persistence(ranking, records, settings.cap, counts))
