"""Whole sets of predicate states as numpy boolean arrays, with cube quantifiers.

A state over n predicates is the integer whose bit (n-1-i) is predicate i, so
``int("10011", 2)`` is the state "10011".  A *set* of states is a boolean array
of length 2^n.  Viewing it with shape (2,)*n puts predicate i on axis i, and the
quantifiers the supervisor needs -- "for all / there exists / how many states y
that agree with x outside the effect set E" -- become one numpy reduction over
the axes of E.  That is what lets synthesis work on state sets instead of
enumerating (state, action, outcome) triples.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dedsctl.errors import UserError
from dedsctl.spec.expr import Expr

# 2^26 states are 64 MiB per boolean set; above that a BDD backend is the right tool.
MAX_PREDICATES = 26


class StateSpace:
    """The 2^n predicate states of a spec and an algebra to evaluate expressions on them."""

    def __init__(self, predicates: Sequence[str]) -> None:
        self.predicates = tuple(predicates)
        self.n = len(self.predicates)
        if self.n > MAX_PREDICATES:
            raise UserError(
                f"{self.n} predicates give 2^{self.n} states; the bitset engine handles at most {MAX_PREDICATES}"
            )
        self.size = 1 << self.n
        self.shape = (2,) * self.n
        self._index = {p: i for i, p in enumerate(self.predicates)}
        self._vars: dict[str, np.ndarray] = {}

    # --- the Algebra protocol of dedsctl.spec.expr -------------------------------------------
    def const(self, value: bool) -> np.ndarray:
        return np.full(self.size, value, dtype=bool)

    def var(self, name: str) -> np.ndarray:
        if name not in self._vars:
            i = self._index[name]
            self._vars[name] = ((np.arange(self.size, dtype=np.int64) >> (self.n - 1 - i)) & 1).astype(bool)
        return self._vars[name]

    def neg(self, a: np.ndarray) -> np.ndarray:
        return ~a

    def conj(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return a & b

    def disj(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return a | b

    # --- sets ----------------------------------------------------------------------------------
    def evaluate(self, expr: Expr | None) -> np.ndarray:
        """The set of states where ``expr`` holds (all states for ``None``)."""
        return self.const(True) if expr is None else expr.evaluate(self)

    def all_of(self, exprs: Sequence[Expr]) -> np.ndarray:
        out = self.const(True)
        for e in exprs:
            out &= self.evaluate(e)
        return out

    def axes(self, mask: int) -> tuple[int, ...]:
        """The axes (predicate indices) of the bits set in ``mask``."""
        return tuple(i for i in range(self.n) if mask >> (self.n - 1 - i) & 1)

    def forall(self, s: np.ndarray, mask: int) -> np.ndarray:
        """For each cube (states agreeing outside ``mask``): do all its states lie in ``s``?

        Returned with shape (2,)*n and size-1 axes on ``mask``, so it broadcasts over the cube.
        """
        return s.reshape(self.shape).all(axis=self.axes(mask), keepdims=True)

    def exists(self, s: np.ndarray, mask: int) -> np.ndarray:
        return s.reshape(self.shape).any(axis=self.axes(mask), keepdims=True)

    def count(self, s: np.ndarray, mask: int) -> np.ndarray:
        return s.reshape(self.shape).sum(axis=self.axes(mask), keepdims=True, dtype=np.int64)

    def broadcast(self, cube: np.ndarray) -> np.ndarray:
        """Spread a per-cube array back over all 2^n states (flat)."""
        return np.broadcast_to(cube, self.shape).reshape(self.size)

    def state(self, index: int) -> str:
        return format(index, f"0{self.n}b") if self.n else ""

    def index(self, state: str) -> int:
        if len(state) != self.n or set(state) - {"0", "1"}:
            raise UserError(f"state {state!r} is not a vector of {self.n} bits over ({', '.join(self.predicates)})")
        return int(state, 2) if self.n else 0

    def members(self, s: np.ndarray) -> list[str]:
        return [self.state(int(i)) for i in np.flatnonzero(s)]

    def valuation(self, state: str) -> dict[str, bool]:
        return {p: state[i] == "1" for i, p in enumerate(self.predicates)}
