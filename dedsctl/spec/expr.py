"""Boolean expressions over predicates: a small AST, parsed, never ``eval``'d.

Grammar (lowest to highest precedence)::

    expr    := iff
    iff     := implies ( '<->' implies )*
    implies := or ( '->' implies )?          # right-associative
    or      := and ( '|' and )*
    and     := unary ( '&' unary )*
    unary   := '!' unary | atom
    atom    := NAME | 'true' | 'false' | '(' expr ')'

The AST is evaluated by whatever represents state sets (numpy bitsets today, BDDs
later) through :meth:`Expr.evaluate` with an *algebra* of four operations, so the
parser never needs to know how states are stored.  ``str(expr)`` prints the
expression back in the same syntax, fully parenthesised only where needed, for
figures and messages.
"""

from __future__ import annotations

import re
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Generic, Protocol, TypeVar

T = TypeVar("T")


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


class Expr(ABC):
    """Base of the AST."""

    precedence = 9

    @abstractmethod
    def names(self) -> frozenset[str]:
        """The predicate names the expression mentions."""

    @abstractmethod
    def evaluate(self, algebra: Algebra[T]) -> T:
        """Combine the leaves' values with ``algebra`` (sets, BDDs or booleans)."""

    def holds(self, valuation: Mapping[str, bool]) -> bool:
        """Evaluate on one assignment (used by brute-force checks and ``explain``)."""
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
    name: str

    def names(self) -> frozenset[str]:
        return frozenset({self.name})

    def evaluate(self, algebra: Algebra[T]) -> T:
        return algebra.var(self.name)

    def __str__(self) -> str:
        return self.name


@dataclass(frozen=True, eq=True)
class Not(Expr):
    operand: Expr
    precedence = 8

    def names(self) -> frozenset[str]:
        return self.operand.names()

    def evaluate(self, algebra: Algebra[T]) -> T:
        return algebra.neg(self.operand.evaluate(algebra))

    def __str__(self) -> str:
        return "!" + self._wrap(self.operand)


@dataclass(frozen=True, eq=True)
class Binary(Expr):
    left: Expr
    right: Expr
    symbol = "?"

    def names(self) -> frozenset[str]:
        return self.left.names() | self.right.names()

    def __str__(self) -> str:
        return f"{self._wrap(self.left)} {self.symbol} {self._wrap(self.right, strict=True)}"


class And(Binary):
    symbol = "&"
    precedence = 7

    def evaluate(self, algebra: Algebra[T]) -> T:
        return algebra.conj(self.left.evaluate(algebra), self.right.evaluate(algebra))


class Or(Binary):
    symbol = "|"
    precedence = 6

    def evaluate(self, algebra: Algebra[T]) -> T:
        return algebra.disj(self.left.evaluate(algebra), self.right.evaluate(algebra))


class Implies(Binary):
    symbol = "->"
    precedence = 5

    def evaluate(self, algebra: Algebra[T]) -> T:
        return algebra.disj(algebra.neg(self.left.evaluate(algebra)), self.right.evaluate(algebra))

    def __str__(self) -> str:  # right-associative: parenthesise a left operand of equal rank
        return f"{self._wrap(self.left, strict=True)} -> {self._wrap(self.right)}"


class Iff(Binary):
    symbol = "<->"
    precedence = 4

    def evaluate(self, algebra: Algebra[T]) -> T:
        a, b = self.left.evaluate(algebra), self.right.evaluate(algebra)
        return algebra.disj(algebra.conj(a, b), algebra.conj(algebra.neg(a), algebra.neg(b)))


class _BoolAlgebra:
    def __init__(self, valuation: Mapping[str, bool]) -> None:
        self.valuation = valuation

    def const(self, value: bool) -> bool:
        return value

    def var(self, name: str) -> bool:
        return bool(self.valuation[name])

    def neg(self, a: bool) -> bool:
        return not a

    def conj(self, a: bool, b: bool) -> bool:
        return a and b

    def disj(self, a: bool, b: bool) -> bool:
        return a or b


_TOKEN = re.compile(r"\s*(?:(?P<op><->|->|[!&|()])|(?P<name>[A-Za-z_][A-Za-z0-9_]*)|(?P<bad>\S))")


def _tokenize(text: str) -> list[tuple[str, str, int]]:
    tokens: list[tuple[str, str, int]] = []
    pos = 0
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None:  # only trailing white space is left
            break
        pos = m.end()
        if m.group("bad") is not None:
            ch = m.group("bad")
            hint = " (use '!', '&', '|', '->', '<->')" if ch in "~^=<>+-*/" else ""
            raise ExprSyntaxError(f"unexpected character {ch!r} in expression{hint}", m.start("bad"))
        kind = "op" if m.group("op") else "name"
        tokens.append((kind, m.group(kind), m.start(kind)))
    tokens.append(("end", "", len(text)))
    return tokens


class _Parser:
    def __init__(self, text: str) -> None:
        self.text = text
        self.tokens = _tokenize(text)
        self.i = 0

    def peek(self) -> tuple[str, str, int]:
        return self.tokens[self.i]

    def take(self, value: str) -> bool:
        kind, val, _ = self.peek()
        if kind == "op" and val == value:
            self.i += 1
            return True
        return False

    def parse(self) -> Expr:
        if self.peek()[0] == "end":
            raise ExprSyntaxError("empty expression", 0)
        e = self.iff()
        kind, val, off = self.peek()
        if kind != "end":
            raise ExprSyntaxError(f"unexpected {val!r} after a complete expression", off)
        return e

    def _chain(self, sub: Callable[[], Expr], op: str, node: type[Binary]) -> Expr:
        e = sub()
        while self.take(op):
            e = node(e, sub())
        return e

    def iff(self) -> Expr:
        return self._chain(self.implies, "<->", Iff)

    def implies(self) -> Expr:
        e = self.disjunction()
        if self.take("->"):
            return Implies(e, self.implies())
        return e

    def disjunction(self) -> Expr:
        return self._chain(self.conjunction, "|", Or)

    def conjunction(self) -> Expr:
        return self._chain(self.unary, "&", And)

    def unary(self) -> Expr:
        if self.take("!"):
            return Not(self.unary())
        return self.atom()

    def atom(self) -> Expr:
        kind, val, off = self.peek()
        if kind == "name":
            self.i += 1
            if val == "true":
                return Const(True)
            if val == "false":
                return Const(False)
            return Var(val)
        if self.take("("):
            e = self.iff()
            if not self.take(")"):
                k, v, o = self.peek()
                raise ExprSyntaxError("missing ')'" + (f" before {v!r}" if k != "end" else ""), o)
            return e
        if kind == "end":
            raise ExprSyntaxError("expression ends where an operand is expected", off)
        raise ExprSyntaxError(f"expected a predicate name, 'true', 'false', '!' or '(' but found {val!r}", off)


def parse_expr(text: str) -> Expr:
    """Parse ``text``; raise :class:`ExprSyntaxError` with the offending offset."""
    return _Parser(text).parse()
