import pytest
from hypothesis import given
from hypothesis import strategies as st
from strategies import expressions

from dedsctl.spec.expr import And, ExprSyntaxError, Implies, Not, Or, Var, parse_expr


def test_precedence_not_and_or_implies_iff():
    e = parse_expr("!a & b | c -> d <-> e")
    assert str(e) == "!a & b | c -> d <-> e"
    assert e.left == Implies(Or(And(Not(Var("a")), Var("b")), Var("c")), Var("d"))


def test_implication_is_right_associative():
    assert parse_expr("a -> b -> c") == Implies(Var("a"), Implies(Var("b"), Var("c")))
    assert str(parse_expr("(a -> b) -> c")) == "(a -> b) -> c"


def test_holds_truth_table():
    e = parse_expr("!(p1 & p3) & !(p2 & p4)")
    assert e.holds({"p1": True, "p2": True, "p3": False, "p4": False})
    assert not e.holds({"p1": True, "p2": False, "p3": True, "p4": False})
    assert e.names() == {"p1", "p2", "p3", "p4"}


@pytest.mark.parametrize(
    ("text", "offset"),
    [("a &", 3), ("(a", 2), ("a b", 2), ("a ~ b", 2), ("", 0), ("& a", 0), ("a | | b", 4)],
)
def test_syntax_errors_point_at_the_problem(text, offset):
    with pytest.raises(ExprSyntaxError) as err:
        parse_expr(text)
    assert err.value.offset == offset


@given(expressions(["p", "q", "r"], depth=5), st.fixed_dictionaries({v: st.booleans() for v in "pqr"}))
def test_printing_round_trips_and_preserves_meaning(text, val):
    e = parse_expr(text)
    again = parse_expr(str(e))
    assert again == e
    assert again.holds(val) == e.holds(val)
