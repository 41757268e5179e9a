"""Sets of predicate states, and the cube quantifiers synthesis needs, on two engines.

A state over n predicates is the integer whose bit (n-1-i) is predicate i, so
``int("10011", 2)`` is the state "10011".  The supervisor fixpoint only ever asks
for boolean operations on whole sets and for three *cube quantifiers* over an effect
set E -- for all / there exists / how many states y agree with x outside E -- so it
runs unchanged on either engine:

* :class:`BitsetStates`: numpy boolean arrays of shape (2,)*n, predicate i on axis i.
  A quantifier over E is one reduction over E's axes with ``keepdims``, so its result
  broadcasts back over the cube for free.  Exact and fast up to ~2^26 states.
* :class:`BddStates` (:mod:`dedsctl.synthesis.bddset`): binary decision diagrams with
  ``dd``, for specs whose 2^n states no array can hold.

:func:`make_state_sets` picks one.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any, Protocol

import numpy as np

from dedsctl.errors import UserError
from dedsctl.spec.expr import Expr

# 2^26 states are 64 MiB per boolean set; above that (or on request) we use BDDs.
MAX_BITSET_PREDICATES = 26
AUTO_BITSET_PREDICATES = 16
MAX_LISTED_STATES = 1_000_000

StateSet = Any  # an engine's native set (a numpy array or a BDD node)


class StateSets(Protocol):
    """What synthesis needs of a representation of predicate-state sets."""

    predicates: tuple[str, ...]
    n: int
    engine: str

    # the Algebra protocol of dedsctl.spec.expr
    def const(self, value: bool) -> StateSet: ...
    def var(self, name: str) -> StateSet: ...
    def neg(self, a: StateSet) -> StateSet: ...
    def conj(self, a: StateSet, b: StateSet) -> StateSet: ...
    def disj(self, a: StateSet, b: StateSet) -> StateSet: ...

    def forall(self, s: StateSet, mask: int) -> StateSet: ...
    def exists(self, s: StateSet, mask: int) -> StateSet: ...
    def equal(self, a: StateSet, b: StateSet) -> bool: ...
    def is_empty(self, s: StateSet) -> bool: ...
    def count(self, s: StateSet) -> int: ...
    def contains(self, s: StateSet, x: int) -> bool: ...
    def iter_members(self, s: StateSet) -> Iterator[int]: ...
    def count_outcomes(self, enabled: StateSet, domain: StateSet, mask: int) -> int: ...


class _Common:
    """Conversions shared by both engines."""

    predicates: tuple[str, ...]
    n: int

    def _setup(self, predicates: Sequence[str]) -> None:
        self.predicates = tuple(predicates)
        self.n = len(self.predicates)
        self.size = 1 << self.n
        self._index = {p: i for i, p in enumerate(self.predicates)}

    def evaluate(self, expr: Expr | None) -> StateSet:
        """The set of states where ``expr`` holds (all states for ``None``)."""
        return self.const(True) if expr is None else expr.evaluate(self)  # type: ignore[attr-defined]

    def all_of(self, exprs: Sequence[Expr]) -> StateSet:
        out = self.const(True)  # type: ignore[attr-defined]
        for e in exprs:
            out = out & self.evaluate(e)
        return out

    def axes(self, mask: int) -> tuple[int, ...]:
        """The predicate indices of the bits set in ``mask``."""
        return tuple(i for i in range(self.n) if mask >> (self.n - 1 - i) & 1)

    def state(self, index: int) -> str:
        return format(index, f"0{self.n}b") if self.n else ""

    def index(self, state: str) -> int:
        if len(state) != self.n or set(state) - {"0", "1"}:
            raise UserError(f"state {state!r} is not a vector of {self.n} bits over ({', '.join(self.predicates)})")
        return int(state, 2) if self.n else 0

    def valuation(self, state: str) -> dict[str, bool]:
        return {p: state[i] == "1" for i, p in enumerate(self.predicates)}

    def members(self, s: StateSet, limit: int = MAX_LISTED_STATES) -> list[str]:
        """The states of ``s`` as vectors; refuses (one line) beyond ``limit``."""
        k = self.count(s)  # type: ignore[attr-defined]
        if k > limit:
            raise UserError(f"the set has {k:,} states; listing is limited to {limit:,} (select states with --states EXPR)")
        return [self.state(x) for x in self.iter_members(s)]  # type: ignore[attr-defined]


class BitsetStates(_Common):
    """State sets as numpy boolean arrays of shape (2,)*n (or broadcastable to it)."""

    engine = "bitset"

    def __init__(self, predicates: Sequence[str]) -> None:
        self._setup(predicates)
        if self.n > MAX_BITSET_PREDICATES:
            raise UserError(
                f"{self.n} predicates give 2^{self.n} states; the bitset engine handles at most "
                f"{MAX_BITSET_PREDICATES} (use the BDD engine: --engine bdd)"
            )
        self.shape = (2,) * self.n
        self._vars: dict[str, np.ndarray] = {}

    def const(self, value: bool) -> np.ndarray:
        return np.full(self.shape, value, dtype=bool)

    def var(self, name: str) -> np.ndarray:
        if name not in self._vars:
            i = self._index[name]
            shape = [1] * self.n
            shape[i] = 2
            self._vars[name] = np.broadcast_to(np.array([False, True]).reshape(shape), self.shape).copy()
        return self._vars[name]

    def neg(self, a: np.ndarray) -> np.ndarray:
        return ~a

    def conj(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return a & b

    def disj(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return a | b

    def forall(self, s: np.ndarray, mask: int) -> np.ndarray:
        """Per cube (states agreeing outside ``mask``): do all its states lie in ``s``?

        The result keeps size-1 axes on ``mask``, so it broadcasts over each cube.
        """
        return np.broadcast_to(s, self.shape).all(axis=self.axes(mask), keepdims=True)

    def exists(self, s: np.ndarray, mask: int) -> np.ndarray:
        return np.broadcast_to(s, self.shape).any(axis=self.axes(mask), keepdims=True)

    def full(self, s: np.ndarray) -> np.ndarray:
        return np.broadcast_to(s, self.shape)

    def equal(self, a: np.ndarray, b: np.ndarray) -> bool:
        return bool(np.array_equal(self.full(a), self.full(b)))

    def is_empty(self, s: np.ndarray) -> bool:
        return not bool(s.any())

    def count(self, s: np.ndarray) -> int:
        return int(np.count_nonzero(self.full(s)))

    def _cell(self, s: np.ndarray, x: int) -> tuple[int, ...]:
        bits = [(x >> (self.n - 1 - i)) & 1 for i in range(self.n)]
        return tuple(b if s.shape[i] == 2 else 0 for i, b in enumerate(bits))

    def contains(self, s: np.ndarray, x: int) -> bool:
        return bool(s[self._cell(s, x)])

    def iter_members(self, s: np.ndarray) -> Iterator[int]:
        return (int(i) for i in np.flatnonzero(self.full(s)))

    def count_outcomes(self, enabled: np.ndarray, domain: np.ndarray, mask: int) -> int:
        """Σ over x in ``enabled`` of the number of domain states in x's cube."""
        per_cube = np.broadcast_to(domain, self.shape).sum(axis=self.axes(mask), keepdims=True, dtype=np.int64)
        return int(np.broadcast_to(per_cube, self.shape)[self.full(enabled)].sum())


def make_state_sets(predicates: Sequence[str], engine: str = "auto") -> StateSets:
    """The engine for these predicates: ``bitset``, ``bdd``, or ``auto`` (bitsets up to 2^16 states).

    Bitsets cost 2^n whatever the constraints; BDDs cost what the constraints' structure costs,
    which for walkers is tiny (benchmarks/synthesis.py), so beyond 16 predicates BDDs are the default.
    """
    if engine == "auto":
        engine = "bitset" if len(predicates) <= AUTO_BITSET_PREDICATES else "bdd"
    if engine == "bitset":
        return BitsetStates(predicates)
    if engine == "bdd":
        from dedsctl.synthesis.bddset import BddStates

        return BddStates(predicates)
    raise UserError(f"unknown engine {engine!r} (choose auto, bitset or bdd)")
