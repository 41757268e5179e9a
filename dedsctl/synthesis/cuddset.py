"""State sets as BDDs in CUDD (``dd.cudd``, compiled into dd's wheels): the engine for dense specs.

Same contract as every engine (:mod:`dedsctl.synthesis.engine`).  Boolean operations and
cube quantifiers run in C.  Counts never use CUDD's ``Cudd_CountMinterm``, a double that
rounds beyond 2^53: :meth:`CuddStates.count` is a memoised traversal of the diagram with
Python integers -- unless the count provably fits a double (:data:`EXACT_DOUBLE_VARIABLES`).
Over all M variables of the manager a node's model count is
``(|low| + |high|) / 2`` whatever its level and whatever levels its children skip, and a
complemented edge denotes ``2^M − |node|``; so counts do not depend on the variable order
and survive dynamic reordering.  As in :mod:`~dedsctl.synthesis.bddset`, each variable has
a primed copy just below it for counting (state, outcome) pairs.
"""

from __future__ import annotations

from collections.abc import Sequence

from dd import cudd

from dedsctl.synthesis.diagram import DiagramStates

# Dynamic reordering (group sifting) on by default: off, dense specs of 40 predicates take 1.2-3.8x as long
# (seeds 11, 12, 14, 33, 37: 5.3-13.1 CPU s off, 3.2-4.6 on), the reachable sets outgrowing the order chosen
# for the constraints.  Each sifting lets a variable wander while the diagram stays within SIFT_MAX_GROWTH of
# its size; CUDD's 1.2 let single siftings of ~200k live nodes cost 10-15 s (dense-40 seeds 11, 12, 14),
# 1.1 is slower on four of those five, 1.02 faster on most seeds (dense-40 seeds 1-40: 44.6 CPU s in
# all against 48.5) but 1.4x slower on the worst (seed 14: 6.0 s against 4.4), so 1.05.  Sifting up to
# three times (growth 1.2) after round 1's predecessors, then freezing the order, is slower too (52.8 s
# in all, worst 6.6 s).  Measured with the reachability on Q = R v ~Z (fixpoint.py) on a shared machine,
# CPU seconds.
REORDERING_DEFAULT = True
SIFT_MAX_GROWTH = 1.05
_MEMO_LIMIT = 1 << 20  # counted nodes kept between counts (each pins its node)
# Cudd_CountMinterm over k variables gives every node the value sum over its paths to `true` of
# 2^(k - path length): integers below 2^k throughout, sums of them and 2^k minus them for
# complemented edges.  A double holds every integer below 2^53 exactly, so for k <= 52 every
# intermediate and the result are exact; beyond, the memoised traversal with Python integers.
EXACT_DOUBLE_VARIABLES = 52


class CuddStates(DiagramStates):
    """State sets as ``dd.cudd`` Functions over one variable per predicate (and its primed copy)."""

    engine = "cudd"

    def __init__(self, predicates: Sequence[str], order: Sequence[int] | None = None,
                 reordering: bool | None = None) -> None:
        self._setup(predicates)
        self.bdd = cudd.BDD()
        self.reordering = REORDERING_DEFAULT if reordering is None else reordering
        self.bdd.configure(reordering=False, max_growth=SIFT_MAX_GROWTH)
        self._names = [f"v{i}" for i in range(self.n)]
        self._primed = [f"w{i}" for i in range(self.n)]
        for i in order if order is not None else range(self.n):
            self.bdd.declare(self._names[i], self._primed[i])
        self.bdd.configure(reordering=self.reordering)
        self._vars = [self.bdd.var(v) for v in self._names]
        self._true, self._false = self.bdd.true, self.bdd.false
        self._full = 1 << (2 * self.n)  # models of `true` over every manager variable
        self._memo: dict[int, tuple[int, object]] = {}

    def const(self, value: bool):
        return self._true if value else self._false

    def var(self, name: str):
        return self._vars[self._index[name]]

    def and_exists(self, a, b, mask: int):
        return cudd.and_exists(a, b, self._quantified(mask)) if mask else a & b

    def reorder(self) -> None:
        """Sift once, now that the constraints are built: they are what ties predicates together."""
        cudd.reorder(self.bdd)

    def equal(self, a, b) -> bool:
        return a == b

    def is_empty(self, s) -> bool:
        return s == self._false

    # --- exact counting ------------------------------------------------------------------------
    def _models(self, u) -> int:
        """Models of ``u`` over all 2n manager variables, as a Python integer (iterative, memoised)."""
        if len(self._memo) > _MEMO_LIMIT:
            self._memo.clear()
        memo, full, succ, true, false = self._memo, self._full, self.bdd.succ, self._true, self._false

        def known(f) -> int | None:
            if f == true:
                return full
            if f == false:
                return 0
            hit = memo.get(int(~f if f.negated else f))
            if hit is None:
                return None
            return full - hit[0] if f.negated else hit[0]

        done = known(u)
        if done is not None:
            return done
        stack = [~u if u.negated else u]
        while stack:
            node = stack[-1]  # a regular (uncomplemented) node
            if int(node) in memo:
                stack.pop()
                continue
            _, low, high = succ(node)
            a, b = known(low), known(high)
            if a is None or b is None:
                stack.extend(~f if f.negated else f for f, c in ((low, a), (high, b)) if c is None)
                continue
            memo[int(node)] = ((a + b) >> 1, node)  # keeps `node` alive, so its id stays its own
            stack.pop()
        return known(u)  # type: ignore[return-value]

    def _count_over(self, u, k: int) -> int:
        """Models of ``u`` over ``k`` variables holding its support (C speed while a double is exact)."""
        if k <= EXACT_DOUBLE_VARIABLES:
            return int(self.bdd.count(u, k))
        return self._models(u) >> (2 * self.n - k)

    def count(self, s) -> int:
        return self._count_over(s, self.n)  # the primed copies are free in s

    def count_outcomes(self, enabled, outcomes, mask: int) -> int:
        """|{(x, y): x ∈ enabled, y ∈ outcomes agreeing with x outside ``mask``}|, exactly."""
        axes = self.axes(mask)
        if outcomes == self._true:
            return self.count(enabled) << len(axes)
        renamed = self.bdd.let({self._names[i]: self._primed[i] for i in axes}, outcomes)
        return self._count_over(enabled & renamed, self.n + len(axes))

    def nodes(self, s) -> int:
        return s.dag_size

    def statistics(self) -> dict[str, int]:
        """The manager's live and peak node counts (for benchmarks)."""
        st = self.bdd.statistics()
        return {"live_nodes": int(st["n_nodes"]), "peak_nodes": int(st["peak_live_nodes"]),
                "reorderings": int(st["n_reorderings"])}
