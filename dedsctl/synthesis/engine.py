"""The state-set engine contract: exactly what the supervisor fixpoint and its queries ask of a set of states.

A *state* over n boolean variables is the integer whose bit (n-1-i) is variable i, so
``int("10011", 2)`` is the state "10011"; an *effect mask* uses the same bits.  Today every
variable is a binary predicate; a four-valued predicate is two variables (its unused code
excluded by a domain constraint), so nothing here speaks of predicate values.

A native set (:data:`StateSet`) supports ``a & b``, ``a | b`` and ``~a`` -- whole-set
boolean operations, nothing else is assumed of it.  Everything else goes through the
engine (:class:`StateSets`):

* the :class:`~dedsctl.spec.expr.Algebra` of expressions (``const``, ``var``, ``neg``,
  ``conj``, ``disj``), so constraints, guards and ``marked`` evaluate to sets;
* two **cube quantifiers** over an effect mask E.  The *cube* of x is the set of states
  that agree with x outside E; ``forall(s, E)`` is the set of x whose whole cube lies in s,
  ``exists(s, E)`` the set of x whose cube meets s.  The fixpoint builds its
  **controllable predecessor** from them: an action with effect E and outcome
  restriction ``post`` (a state set; default every state) is safe at x w.r.t. Z iff
  every y in x's cube with ``domain ∧ post`` lies in Z::

      pre(Z) = ∀E. ((domain ∧ post) → Z) = forall(~(domain & post) | Z, E)

  and it *may reach* a target R iff ``exists(domain & post & R, E)`` holds at x; since
  pre(Z) does not depend on E's variables, "safe and may reach" is one relational product
  ``and_exists(pre, domain & post & R, E)`` = ∃E.(pre ∧ domain ∧ post ∧ R).  (The
  outcome restriction is how a four-valued spec says "a controller's own predicate never
  reads X after activation", or "a program's predicate ends in −, 0 or 1".)
* ``equal`` and ``is_empty``, the only tests the fixpoint makes;
* exact counts as Python integers: ``count(s)`` and ``count_outcomes(enabled, outcomes, E)``
  = |{(x, y) : x ∈ enabled, y ∈ outcomes, y in x's cube}| (transitions are counted with it,
  never listed; figures beyond 2^53 stay exact);
* point queries for one state: ``contains(s, x)``, ``cube_members(s, x, E)`` (the members
  of s in x's cube, ascending: an action's outcomes) and ``iter_members(s)`` (ascending);
* ``reorder()``: called once the constraint sets are built; an engine may improve its
  variable order for them (CUDD sifts once; the others do nothing);
* ``nodes(s)``: the size of the representation (BDD nodes; array cells for bitsets),
  for benchmarks and ``--json``.

:class:`StateSpace` holds the conversions every engine shares (vectors ↔ integers,
expression evaluation, bounded listing).  Engines: :mod:`~dedsctl.synthesis.bitset`
(numpy), :mod:`~dedsctl.synthesis.bddset` (``dd.autoref``), :mod:`~dedsctl.synthesis.cuddset`
(``dd.cudd``); :func:`dedsctl.synthesis.stateset.make_state_sets` chooses one.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any, Protocol

from dedsctl.errors import UserError
from dedsctl.spec.expr import Expr

MAX_LISTED_STATES = 1_000_000

StateSet = Any  # an engine's native set: a numpy array, a dd.autoref or a dd.cudd Function


class StateSets(Protocol):
    """What synthesis needs of a representation of sets of states (see the module docstring)."""

    predicates: tuple[str, ...]  # the variables, in state-bit order
    n: int
    engine: str  # "bitset", "bdd" or "cudd"

    # the Algebra protocol of dedsctl.spec.expr
    def const(self, value: bool) -> StateSet: ...
    def var(self, name: str) -> StateSet: ...
    def neg(self, a: StateSet) -> StateSet: ...
    def conj(self, a: StateSet, b: StateSet) -> StateSet: ...
    def disj(self, a: StateSet, b: StateSet) -> StateSet: ...
    def compare(self, name: str, value: str) -> StateSet: ...

    # cube quantifiers over an effect mask
    def forall(self, s: StateSet, mask: int) -> StateSet: ...
    def exists(self, s: StateSet, mask: int) -> StateSet: ...
    def and_exists(self, a: StateSet, b: StateSet, mask: int) -> StateSet: ...

    # the fixpoint's tests
    def equal(self, a: StateSet, b: StateSet) -> bool: ...
    def is_empty(self, s: StateSet) -> bool: ...

    # exact counts (Python integers)
    def count(self, s: StateSet) -> int: ...
    def count_outcomes(self, enabled: StateSet, outcomes: StateSet, mask: int) -> int: ...

    # point queries
    def contains(self, s: StateSet, x: int) -> bool: ...
    def cube_members(self, s: StateSet, x: int, mask: int) -> list[int]: ...
    def iter_members(self, s: StateSet) -> Iterator[int]: ...

    def reorder(self) -> None: ...
    def nodes(self, s: StateSet) -> int: ...

    # shared conversions (StateSpace)
    def evaluate(self, expr: Expr | None) -> StateSet: ...
    def all_of(self, exprs: Sequence[Expr]) -> StateSet: ...
    def axes(self, mask: int) -> tuple[int, ...]: ...
    def state(self, index: int) -> str: ...
    def index(self, state: str) -> int: ...
    def valuation(self, state: str) -> dict[str, bool]: ...
    def members(self, s: StateSet, limit: int = MAX_LISTED_STATES) -> list[str]: ...


class StateSpace:
    """Conversions shared by every engine: vectors, masks, expressions, bounded listing."""

    predicates: tuple[str, ...]
    n: int

    def _setup(self, predicates: Sequence[str]) -> None:
        self.predicates = tuple(predicates)
        self.n = len(self.predicates)
        self.size = 1 << self.n
        self._index = {p: i for i, p in enumerate(self.predicates)}

    def compare(self, name: str, value: str) -> StateSet:
        """Two-valued engines have no four-valued comparisons: a four-valued spec is synthesized through
        :mod:`dedsctl.synthesis.encoding`, which defines this over the predicate's two bits."""
        raise TypeError(f"the {type(self).__name__} engine cannot compare four-valued predicates "
                        f"({name} == {value}); use the four-valued encoding")

    def evaluate(self, expr: Expr | None) -> StateSet:
        """The set of states where ``expr`` holds (all states for ``None``)."""
        return self.const(True) if expr is None else expr.evaluate(self)  # type: ignore[attr-defined]

    def all_of(self, exprs: Sequence[Expr]) -> StateSet:
        out = self.const(True)  # type: ignore[attr-defined]
        for e in exprs:
            out = out & self.evaluate(e)
        return out

    def axes(self, mask: int) -> tuple[int, ...]:
        """The variable indices of the bits set in ``mask``."""
        return tuple(i for i in range(self.n) if mask >> (self.n - 1 - i) & 1)

    def state(self, index: int) -> str:
        return format(index, f"0{self.n}b") if self.n else ""

    def index(self, state: str) -> int:
        if len(state) != self.n or set(state) - {"0", "1"}:
            raise UserError(
                f"state {state!r} is not a vector of {self.n} bits over ({', '.join(self.predicates)})"
            )
        return int(state, 2) if self.n else 0

    def valuation(self, state: str) -> dict[str, bool]:
        return {p: state[i] == "1" for i, p in enumerate(self.predicates)}

    def members(self, s: StateSet, limit: int = MAX_LISTED_STATES) -> list[str]:
        """The states of ``s`` as vectors; refuses (one line) beyond ``limit``."""
        k = self.count(s)  # type: ignore[attr-defined]
        if k > limit:
            raise UserError(f"the set has {k:,} states; listing is limited to {limit:,} "
                            "(select states with --states EXPR)")
        return [self.state(x) for x in self.iter_members(s)]  # type: ignore[attr-defined]
