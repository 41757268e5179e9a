"""State sets as binary decision diagrams (``dd``), for specs with too many predicates for arrays.

Same contract as :class:`~dedsctl.synthesis.stateset.BitsetStates`.  We use ``dd.autoref``
(pure Python) because its model counts are exact integers -- the transition counts of
large walkers exceed 2^53, where CUDD's floating-point counts would round.  Each
predicate p has a primed copy p' (interleaved in the variable order) so that
:meth:`count_outcomes` can count (state, outcome) pairs exactly.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

from dd import autoref

from dedsctl.synthesis.stateset import _Common


class BddStates(_Common):
    """State sets as BDD nodes over one variable per predicate."""

    engine = "bdd"

    def __init__(self, predicates: Sequence[str]) -> None:
        self._setup(predicates)
        self.bdd = autoref.BDD()
        self._names = [f"v{i}" for i in range(self.n)]
        self._primed = [f"w{i}" for i in range(self.n)]
        for v, w in zip(self._names, self._primed, strict=True):
            self.bdd.declare(v, w)

    def const(self, value: bool):
        return self.bdd.true if value else self.bdd.false

    def var(self, name: str):
        return self.bdd.var(self._names[self._index[name]])

    def neg(self, a):
        return ~a

    def conj(self, a, b):
        return a & b

    def disj(self, a, b):
        return a | b

    def _vars(self, mask: int) -> set[str]:
        return {self._names[i] for i in self.axes(mask)}

    def forall(self, s, mask: int):
        return self.bdd.forall(self._vars(mask), s) if mask else s

    def exists(self, s, mask: int):
        return self.bdd.exist(self._vars(mask), s) if mask else s

    def equal(self, a, b) -> bool:
        return a == b

    def is_empty(self, s) -> bool:
        return s == self.bdd.false

    def count(self, s) -> int:
        return int(self.bdd.count(s, nvars=self.n))

    def _assignment(self, x: int) -> dict[str, bool]:
        return {v: bool((x >> (self.n - 1 - i)) & 1) for i, v in enumerate(self._names)}

    def contains(self, s, x: int) -> bool:
        return self.bdd.let(self._assignment(x), s) == self.bdd.true

    def iter_members(self, s) -> Iterator[int]:
        out = []
        for model in self.bdd.pick_iter(s, care_vars=set(self._names)):
            out.append(sum(1 << (self.n - 1 - i) for i, v in enumerate(self._names) if model[v]))
        return iter(sorted(out))

    def count_outcomes(self, enabled, domain, mask: int) -> int:
        """|{(x, y): x enabled, y a domain state agreeing with x outside ``mask``}|, exactly."""
        axes = self.axes(mask)
        if domain == self.bdd.true:
            return self.count(enabled) << len(axes)
        renamed = self.bdd.let({self._names[i]: self.bdd.var(self._primed[i]) for i in axes}, domain)
        return int(self.bdd.count(enabled & renamed, nvars=self.n + len(axes)))
