"""Expressions over predicates: a small AST, parsed without recursion, never ``eval``'d.

Grammar (lowest to highest precedence)::

    expr    := iff
    iff     := implies ( '<->' implies )*            # left-associative
    implies := or ( '->' or )*                       # right-associative
    or      := and ( '|' and )*
    and     := unary ( '&' unary )*
    unary   := '!' unary | atom
    atom    := NAME [ ('==' | '!=') VALUE ] | 'true' | 'false' | '(' expr ')'
    VALUE   := 'X' | '-' | '0' | '1'

A bare ``p`` means ``p == 1`` (for a binary predicate: p is true).  Comparisons are
only meaningful on four-valued predicates; :mod:`dedsctl.spec.load` checks that.

The parser (:mod:`dedsctl.spec.exprparse`) is an operator-precedence (shunting-yard)
loop with explicit stacks, so a flat chain of any length (``p1 | p1 | …`` with 100,000
terms) costs no recursion depth, and chains become one n-ary node.  Only *nesting* -- parentheses and ``!`` --
deepens the tree; it is limited to :data:`MAX_NESTING` levels, which keeps every
recursive walk of the tree (evaluation, printing, equality) far from Python's stack
limit, and exceeding it is an ordinary :class:`ExprSyntaxError` at the offending
character.

The AST is evaluated by whatever represents state sets through :meth:`Expr.evaluate`
with an *algebra* (constants, variables, comparisons, not, and, or), so the parser
never needs to know how states are stored.  ``str(expr)`` prints the expression back
in the same syntax, parenthesised only where needed.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Generic, Protocol, TypeVar

T = TypeVar("T")

#: How deep parentheses and ``!`` may nest (together) in one expression.
MAX_NESTING = 50
#: The four values of a predicate (Hart, Sen & Grupen III-B): unknown, no reference, converging, converged.
VALUES = ("X", "-", "0", "1")


class ExprSyntaxError(ValueError):
    """A malformed expression; ``offset`` is the 0-based character index of the problem."""

    def __init__(self, message: str, offset: int) -> None:
        super().__init__(message)
        self.offset = offset


class Algebra(Protocol, Generic[T]):
    """How to combine values of the type an expression evaluates to."""

    def const(self, value: bool) -> T: ...
    def var(self, name: str) -> T: ...
    def neg(self, a: T) -> T: ...
    def conj(self, a: T, b: T) -> T: ...
    def disj(self, a: T, b: T) -> T: ...

    def compare(self, name: str, value: str) -> T:
        """Where ``name == value`` holds, for a four-valued predicate.  A two-valued algebra raises
        ``TypeError`` (the loader only lets comparisons reach algebras of four-valued specs)."""
        ...


class Expr(ABC):
    """Base of the AST."""

    precedence = 9

    @abstractmethod
    def names(self) -> frozenset[str]:
        """The predicate names the expression mentions."""

    @abstractmethod
    def evaluate(self, algebra: Algebra[T]) -> T:
        """Combine the leaves' values with ``algebra`` (sets, BDDs or booleans)."""

    def comparisons(self) -> list[Compare]:
        """Every comparison in the expression (load checks they name four-valued predicates)."""
        return []

    def atoms(self) -> list[Var | Compare]:
        """Every predicate occurrence, in text order (for positioned messages)."""
        return []

    def holds(self, valuation: Mapping[str, bool | str]) -> bool:
        """Evaluate on one assignment: values are booleans or one of ``X - 0 1``."""
        return self.evaluate(_BoolAlgebra(valuation))

    def _wrap(self, child: Expr, strict: bool = False) -> str:
        s = str(child)
        if child.precedence < self.precedence or (strict and child.precedence == self.precedence):
            return f"({s})"
        return s


@dataclass(frozen=True, eq=True)
class Const(Expr):
    value: bool

    def names(self) -> frozenset[str]:
        return frozenset()

    def evaluate(self, algebra: Algebra[T]) -> T:
        return algebra.const(self.value)

    def __str__(self) -> str:
        return "true" if self.value else "false"


@dataclass(frozen=True, eq=True)
class Var(Expr):
    """A bare predicate name: ``p`` means ``p == 1``."""

    name: str
    offset: int = field(default=-1, compare=False, repr=False)

    def names(self) -> frozenset[str]:
        return frozenset({self.name})

    def atoms(self) -> list[Var | Compare]:
        return [self]

    def evaluate(self, algebra: Algebra[T]) -> T:
        return algebra.var(self.name)

    def __str__(self) -> str:
        return self.name


@dataclass(frozen=True, eq=True)
class Compare(Expr):
    """``name == value`` or ``name != value`` for a four-valued predicate."""

    name: str
    op: str  # "==" or "!="
    value: str  # one of VALUES
    offset: int = field(default=-1, compare=False, repr=False)

    def names(self) -> frozenset[str]:
        return frozenset({self.name})

    def comparisons(self) -> list[Compare]:
        return [self]

    def atoms(self) -> list[Var | Compare]:
        return [self]

    def evaluate(self, algebra: Algebra[T]) -> T:
        eq = algebra.compare(self.name, self.value)
        return eq if self.op == "==" else algebra.neg(eq)

    def __str__(self) -> str:
        return f"{self.name} {self.op} {self.value}"


@dataclass(frozen=True, eq=True)
class Not(Expr):
    operand: Expr
    precedence = 8

    def names(self) -> frozenset[str]:
        return self.operand.names()

    def comparisons(self) -> list[Compare]:
        return self.operand.comparisons()

    def atoms(self) -> list[Var | Compare]:
        return self.operand.atoms()

    def evaluate(self, algebra: Algebra[T]) -> T:
        return algebra.neg(self.operand.evaluate(algebra))

    def __str__(self) -> str:
        return "!" + self._wrap(self.operand)


class Nary(Expr):
    """A chain ``a op b op c …`` of one operator: one node however long the chain (no depth)."""

    __slots__ = ("operands",)
    symbol = "?"

    def __init__(self, *operands: Expr) -> None:
        if len(operands) < 2:
            raise ValueError(f"{type(self).__name__} needs at least two operands")
        self.operands: tuple[Expr, ...] = tuple(operands)

    def __eq__(self, other: object) -> bool:
        return type(self) is type(other) and self.operands == other.operands  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash((type(self).__name__, self.operands))

    def __repr__(self) -> str:
        return f"{type(self).__name__}{self.operands!r}"

    def names(self) -> frozenset[str]:
        out: set[str] = set()
        for e in self.operands:
            out |= e.names()
        return frozenset(out)

    def comparisons(self) -> list[Compare]:
        return [c for e in self.operands for c in e.comparisons()]

    def atoms(self) -> list[Var | Compare]:
        return [a for e in self.operands for a in e.atoms()]

    @property
    def left(self) -> Expr:
        """The first operand (of a two-operand chain, its left side)."""
        return self.operands[0]

    @property
    def right(self) -> Expr:
        """The rest of the chain as an expression."""
        rest = self.operands[1:]
        return rest[0] if len(rest) == 1 else type(self)(*rest)

    @classmethod
    def of(cls, left: Expr, right: Expr) -> Expr:
        """``left op right``, merged into an existing chain where that keeps the meaning."""
        if cls.associative:
            a = left.operands if type(left) is cls else (left,)  # type: ignore[attr-defined]
            b = right.operands if type(right) is cls else (right,)  # type: ignore[attr-defined]
            return cls(*a, *b)
        return cls(left, right)

    associative = True

    def __str__(self) -> str:
        return f" {self.symbol} ".join(self._wrap(e) for e in self.operands)


class And(Nary):
    __slots__ = ()
    symbol = "&"
    precedence = 7

    def evaluate(self, algebra: Algebra[T]) -> T:
        acc = self.operands[0].evaluate(algebra)
        for e in self.operands[1:]:
            acc = algebra.conj(acc, e.evaluate(algebra))
        return acc


class Or(Nary):
    __slots__ = ()
    symbol = "|"
    precedence = 6

    def evaluate(self, algebra: Algebra[T]) -> T:
        acc = self.operands[0].evaluate(algebra)
        for e in self.operands[1:]:
            acc = algebra.disj(acc, e.evaluate(algebra))
        return acc


class Implies(Nary):
    """``a -> b -> c`` is ``a -> (b -> c)``: right-associative, folded from the right."""

    __slots__ = ()
    symbol = "->"
    precedence = 5
    associative = False

    @classmethod
    def of(cls, left: Expr, right: Expr) -> Expr:
        b = right.operands if type(right) is cls else (right,)  # type: ignore[attr-defined]
        return cls(left, *b)

    def evaluate(self, algebra: Algebra[T]) -> T:
        acc = self.operands[-1].evaluate(algebra)
        for e in reversed(self.operands[:-1]):
            acc = algebra.disj(algebra.neg(e.evaluate(algebra)), acc)
        return acc

    def __str__(self) -> str:  # an implication as a left operand needs parentheses
        return " -> ".join(self._wrap(e, strict=True) for e in self.operands)


class Iff(Nary):
    """``a <-> b <-> c`` is ``(a <-> b) <-> c``: left-associative, folded from the left."""

    __slots__ = ()
    symbol = "<->"
    precedence = 4
    associative = False

    @classmethod
    def of(cls, left: Expr, right: Expr) -> Expr:
        a = left.operands if type(left) is cls else (left,)  # type: ignore[attr-defined]
        return cls(*a, right)

    def evaluate(self, algebra: Algebra[T]) -> T:
        acc = self.operands[0].evaluate(algebra)
        for e in self.operands[1:]:
            b = e.evaluate(algebra)
            acc = algebra.disj(algebra.conj(acc, b), algebra.conj(algebra.neg(acc), algebra.neg(b)))
        return acc

    def __str__(self) -> str:  # an equivalence as a right operand needs parentheses
        head, *rest = self.operands
        return " <-> ".join([self._wrap(head), *(self._wrap(e, strict=True) for e in rest)])


def _char(v: bool | str) -> str:
    if isinstance(v, bool):
        return "1" if v else "0"
    return str(v)


class _BoolAlgebra:
    def __init__(self, valuation: Mapping[str, bool | str]) -> None:
        self.valuation = valuation

    def const(self, value: bool) -> bool:
        return value

    def var(self, name: str) -> bool:
        return _char(self.valuation[name]) == "1"

    def compare(self, name: str, value: str) -> bool:
        return _char(self.valuation[name]) == value

    def neg(self, a: bool) -> bool:
        return not a

    def conj(self, a: bool, b: bool) -> bool:
        return a and b

    def disj(self, a: bool, b: bool) -> bool:
        return a or b


from dedsctl.spec.exprparse import parse_expr  # noqa: E402  (the parser builds the nodes above)

__all__ = ["MAX_NESTING", "VALUES", "And", "Compare", "Const", "Expr", "ExprSyntaxError", "Iff", "Implies",
           "Nary", "Not", "Or", "Var", "parse_expr"]
