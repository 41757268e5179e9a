"""Checking a checkpoint before a resumed run trusts it: a schema, then the invariants it must keep.

A checkpoint is the learner's whole state (:meth:`Learner.state_dict` plus a format
number).  It is plain JSON that a user, an editor or a half-failed disk can change,
and a resumed run builds on it: a wrong step index would duplicate step records,
counts that do not match the records would make p̂ and every figure lie.  So before
anything is loaded, :func:`validate_checkpoint` checks

* the structure (pydantic, strict types: a count is an integer, not ``true`` or ``"3"``);
* the format number is one this version writes;
* ``step_index`` = the number of step records, and record *i* is step *i*;
* the counts of every (x, a, y) are the records' counts (plus, for a transfer run, the
  counts it started from: then at least the records'), ``resets`` = records marked reset;
* every state is a predicate vector of this spec, every action one this supervisor offers;
* the RNG state is one numpy accepts;

and refuses the first violation in one line naming the file.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    StrictFloat,
    StrictInt,
    StrictStr,
    ValidationError,
)

from dedsctl.errors import Position, UserError

FORMAT = 1
STATE_VALUES = frozenset("01X-")  # what a predicate reads: 0, 1, and for four-valued ones X and -
Number = StrictInt | StrictFloat


class _Open(BaseModel):
    model_config = ConfigDict(extra="allow")


class _Closed(BaseModel):
    model_config = ConfigDict(extra="forbid")


class _Row(_Closed):
    state: StrictStr
    action: StrictStr
    next_state: StrictStr
    count: StrictInt = Field(ge=1)
    p: Number
    q: Number
    reward_sum: Number = 0.0
    measurement_sums: dict[StrictStr, Number] = Field(default_factory=dict)


class _Pair(_Closed):
    state: StrictStr
    action: StrictStr
    q: Number


class _Model(_Closed):
    predicates: list[StrictStr]
    q_init: Number = 0.0
    transitions: list[_Row]
    q: list[_Pair] = Field(default_factory=list)


class _Record(_Open):
    step: StrictInt = Field(ge=0)
    state: StrictStr
    action: StrictStr
    next_state: StrictStr
    reward: Number
    reset: StrictBool = False


class _Checkpoint(_Closed):
    format: Literal[1]
    step_index: StrictInt = Field(ge=0)
    model: _Model
    rng: dict[StrictStr, Any]
    records: list[_Record]
    frozen_policy: dict[StrictStr, StrictStr] | None = None
    start_state: StrictStr | None = None
    resets: StrictInt = Field(0, ge=0)
    resumes: list[StrictInt] = Field(default_factory=list)
    optimism_ended_at: StrictInt | None = Field(None, ge=0)


def validate_checkpoint(
    data: Any,
    file: str | Path,
    predicates: tuple[str, ...],
    is_action: Callable[[str], bool],
    transferred: bool = False,
) -> None:
    """Refuse (one :class:`UserError`) a checkpoint that is malformed or breaks an invariant."""
    where = Position(str(file))

    def bad(msg: str) -> UserError:
        return UserError(f"{msg}; the checkpoint was edited or is damaged", where)

    if isinstance(data, dict) and data.get("format") != FORMAT and "format" in data:
        raise UserError(
            f"checkpoint format {data['format']!r} is not one this dedsctl reads ({FORMAT})", where
        )
    try:
        ck = _Checkpoint.model_validate(data)
    except ValidationError as err:
        e = err.errors()[0]
        loc = ".".join(str(p) for p in e["loc"]) or "checkpoint"
        raise bad(f"{loc}: {e['msg']}") from None
    if tuple(ck.model.predicates) != tuple(predicates):
        raise bad(
            f"its model is over predicates {', '.join(ck.model.predicates)}, "
            f"the spec has {', '.join(predicates)}"
        )
    if ck.step_index != len(ck.records):
        raise bad(f"step_index is {ck.step_index} but there are {len(ck.records)} step records")
    for i, rec in enumerate(ck.records):
        if rec.step != i:
            raise bad(f"step record {i} says step {rec.step}")
        if not math.isfinite(float(rec.reward)):
            raise bad(f"step record {i} has a reward that is not a finite number")
    n = len(predicates)
    _states(
        bad, n, ((f"step record {i}", s) for i, r in enumerate(ck.records) for s in (r.state, r.next_state))
    )
    _states(bad, n, (("model transition", s) for r in ck.model.transitions for s in (r.state, r.next_state)))
    _states(bad, n, (("frozen policy", s) for s in (ck.frozen_policy or {})))
    if ck.start_state is not None:
        _states(bad, n, [("start_state", ck.start_state)])
    actions = {r.action for r in ck.records} | {r.action for r in ck.model.transitions}
    actions |= set((ck.frozen_policy or {}).values())
    unknown = sorted(a for a in actions if not is_action(a))
    if unknown:
        raise bad(f"action {unknown[0]!r} is not one this supervisor offers")
    seen = Counter((r.state, r.action, r.next_state) for r in ck.records)
    counts: dict[tuple[str, str, str], int] = {}
    for r in ck.model.transitions:
        key = (r.state, r.action, r.next_state)
        if key in counts:
            raise bad(f"transition {' '.join(key)} appears twice in the model")
        counts[key] = r.count
    for key, k in seen.items():
        if counts.get(key, 0) < k:
            raise bad(f"the model counts {counts.get(key, 0)} of {' '.join(key)}, the step records {k}")
        if not transferred and counts[key] != k:
            raise bad(f"the model counts {counts[key]} of {' '.join(key)}, the step records {k}")
    if not transferred:
        extra = sorted(set(counts) - set(seen))
        if extra:
            raise bad(f"the model counts {' '.join(extra[0])}, which no step record shows")
    resets = sum(1 for r in ck.records if r.reset)
    if ck.resets != resets:
        raise bad(f"resets is {ck.resets} but {resets} step records end in a reset")
    if any(not 0 <= s <= ck.step_index for s in ck.resumes) or ck.resumes != sorted(ck.resumes):
        raise bad("resumes are not increasing steps of this run")
    try:
        np.random.default_rng().bit_generator.state = ck.rng
    except (TypeError, ValueError, KeyError, OverflowError):
        raise bad("the random generator state is malformed") from None


def _states(bad: Callable[[str], UserError], n: int, items: Iterable[tuple[str, str]]) -> None:
    for what, s in items:
        if len(s) != n or set(s) - STATE_VALUES:
            raise bad(f"{what}: {s!r} is not a state of this spec ({n} predicates, each 0, 1, X or -)")


class _Spec(_Open):
    path: StrictStr | None = None
    sha256: StrictStr | None = None
    supervisor_fingerprint: StrictStr | None = None


class _RobotFiles(_Open):
    sha256: StrictStr | None = None
    model_sha256: StrictStr | None = None


class _Transfer(_Open):
    run: StrictStr
    offline: StrictBool = False


class _Config(_Open):
    kind: Literal["learn"]
    format: Literal[1]
    robot: StrictStr
    task: StrictStr
    spec: _Spec
    learner: dict[StrictStr, Any]
    transfer: _Transfer | None = None
    robot_description: _RobotFiles | None = None


def validate_config(data: Any, file: str | Path) -> None:
    """Refuse a ``config.json`` that is not a learning run's (edited, truncated, another tool's)."""
    if not isinstance(data, dict) or data.get("kind") != "learn":
        raise UserError("not the config of a dedsctl learning run", Position(str(file)))
    try:
        _Config.model_validate(data)
    except ValidationError as err:
        e = err.errors()[0]
        loc = ".".join(str(p) for p in e["loc"]) or "config"
        raise UserError(
            f"{loc}: {e['msg']}; the run's config was edited or is damaged", Position(str(file))
        ) from None


def validate_model(data: Any, file: str | Path, predicates: tuple[str, ...]) -> None:
    """Refuse a transferred model (``--model RUN``) that is malformed or over other predicates."""
    where = Position(str(file))
    if isinstance(data, dict):  # model.json also carries the policy, the task, the central cycle
        data = {k: v for k, v in data.items() if k in _Model.model_fields}
    try:
        model = _Model.model_validate(data)
    except ValidationError as err:
        e = err.errors()[0]
        loc = ".".join(str(p) for p in e["loc"]) or "model"
        raise UserError(f"not a transition model: {loc}: {e['msg']}", where) from None
    if tuple(model.predicates) != tuple(predicates):
        raise UserError(f"its model is over predicates {', '.join(model.predicates)}, "
                        f"this robot's spec has {', '.join(predicates)}", where)
    n = len(predicates)
    for r in model.transitions:
        for s in (r.state, r.next_state):
            if len(s) != n or set(s) - STATE_VALUES:
                raise UserError(
                    f"{s!r} is not a state of this spec ({n} predicates, each 0, 1, X or -)", where
                )
