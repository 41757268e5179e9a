"""Cross-references of a loaded spec: every name it uses refers to something it declares.

Split from :mod:`dedsctl.spec.load` (which parses and validates the structure) because these checks
are the spec language's semantics: resource pools and law signatures agree, predicates bind laws to
resources of the right type, programs and effects name what exists, and every expression (safety,
domain, guards, marked) mentions known predicates and compares only four-valued ones.  Each failure
is a :class:`~dedsctl.errors.UserError` at the offending value's ``file:line:col``.
"""

from __future__ import annotations

from dedsctl.errors import Position, UserError
from dedsctl.spec.expr import Expr, ExprSyntaxError, parse_expr
from dedsctl.spec.model import Spec
from dedsctl.spec.yamlpos import Located, PathKey


def value_position(located: Located, loc: PathKey, kind: str) -> Position:
    if kind != "extra_forbidden" and (*loc, "__value__") in located.positions:
        return located.position((*loc, "__value__"))
    return located.position(loc)


def check_references(spec: Spec, located: Located) -> None:
    def fail(message: str, *path: str | int) -> UserError:
        return UserError(message, value_position(located, path, ""))

    owner: dict[str, str] = {}
    for pool, names in spec.resources.items():
        if not names:
            raise fail(f"resource pool {pool!r} is empty", "resources", pool)
        for i, name in enumerate(names):
            if name in owner:
                raise fail(
                    f"resource {name!r} is in pools {owner[name]!r} and {pool!r}; names must be unique",
                    "resources",
                    pool,
                    i,
                )
            owner[name] = pool

    for lname, law in spec.laws.items():
        for side in ("input", "output"):
            sig = getattr(law, side)
            if sig.type not in spec.resources:
                raise fail(
                    f"law {lname!r}: unknown resource type {sig.type!r} (known: {', '.join(spec.resources)})",
                    "laws",
                    lname,
                    side,
                    "type",
                )
            if sig.size > len(spec.resources[sig.type]):
                raise fail(
                    f"law {lname!r}: {side} size {sig.size} exceeds the "
                    f"{len(spec.resources[sig.type])} resources of pool {sig.type!r}",
                    "laws",
                    lname,
                    side,
                    "size",
                )
        if law.input.from_ is not None:
            raise fail(
                f"law {lname!r}: 'from' belongs to the output signature", "laws", lname, "input", "from"
            )
        if law.output.from_ == "input":
            if law.output.type != law.input.type:
                raise fail(
                    f"law {lname!r}: output drawn from the input must have "
                    f"the input's type {law.input.type!r}",
                    "laws",
                    lname,
                    "output",
                    "type",
                )
            if law.output.size > law.input.size:
                raise fail(
                    f"law {lname!r}: output size {law.output.size} exceeds the input size {law.input.size}",
                    "laws",
                    lname,
                    "output",
                    "size",
                )

    names = set(spec.predicates)
    clash = names & {"true", "false"}
    if clash:
        raise fail(
            f"{sorted(clash)[0]!r} is reserved and cannot name a predicate", "predicates", sorted(clash)[0]
        )

    _check_programs(spec, fail)
    bound: dict[tuple[str, frozenset[str]], str] = {}
    for pname, pred in spec.predicates.items():
        if pred.program is not None:
            continue
        _check_binding(spec, fail, pred.law, pred.input, None, ("predicates", pname))
        key = (pred.law, frozenset(pred.input))
        if key in bound:
            raise fail(f"predicate {pname!r} binds law {pred.law!r} to the same input as {bound[key]!r}; "
                       "a controller has one convergence predicate", "predicates", pname)
        bound[key] = pname
    if spec.controllers is not None:
        if not spec.controllers:
            raise fail("'controllers' is empty; omit it to use the default enumeration", "controllers")
        for i, c in enumerate(spec.controllers):
            _check_binding(spec, fail, c.law, c.input, c.output, ("controllers", i))

    def compile_expr(text: str, *path: str | int) -> Expr:
        pos = value_position(located, path, "")
        try:
            expr = parse_expr(text)
        except ExprSyntaxError as err:
            col = pos.col + err.offset + _quote_offset(located, path) if pos.col is not None else None
            raise UserError(f"bad expression {clip(text)!r}: {err}",
                            Position(pos.file, pos.line, col)) from None
        def at(offset: int) -> Position:
            if pos.col is None or offset < 0:
                return pos
            return Position(pos.file, pos.line, pos.col + offset + _quote_offset(located, path))

        for atom in expr.atoms():
            if atom.name not in names:
                raise UserError(f"unknown predicate {atom.name!r} in expression {clip(text)!r} "
                                f"(known: {', '.join(spec.predicates)})", at(atom.offset))
        for cmp in expr.comparisons():
            if not spec.is_four_valued(cmp.name):
                raise UserError(f"{cmp} compares the binary predicate {cmp.name!r}; write {cmp.name!r} or "
                                f"'!{cmp.name}' (or give it 'values: four')", at(cmp.offset))
        return expr

    spec._safety = {
        k: compile_expr(v, "constraints", "safety", k) for k, v in spec.constraints.safety.items()
    }
    spec._domain = {
        k: compile_expr(v, "constraints", "domain", k) for k, v in spec.constraints.domain.items()
    }
    spec._guards = {
        k: compile_expr(law.guard, "laws", k, "guard")
        for k, law in spec.laws.items()
        if law.guard is not None
    }
    spec._marked = compile_expr(spec.marked, "marked") if spec.marked is not None else None


def clip(text: str, limit: int = 60) -> str:
    """An expression as quoted in a message: long ones shortened, so the one line stays readable."""
    return text if len(text) <= limit else text[: limit - 1] + "…"


def _check_programs(spec: Spec, fail) -> None:
    """Programs, four-valued predicates and declared effects refer to things that exist."""
    rtype = spec.resource_type()
    own: dict[str, str] = {}
    for pname, pred in spec.predicates.items():
        if pred.program is None:
            if pred.law is None or pred.input is None:
                missing = "law" if pred.law is None else "input"
                raise fail(f"predicate {pname!r}: missing key {missing!r} "
                           "(or bind it to a program with 'program')", "predicates", pname)
            continue
        if pred.law is not None or pred.input is not None:
            raise fail(f"predicate {pname!r}: give either 'law' and 'input' or 'program', not both",
                       "predicates", pname, "law" if pred.law is not None else "input")
        if pred.program not in spec.programs:
            known = (
                f" (known: {', '.join(spec.programs)})" if spec.programs else " (the spec has no programs)"
            )
            raise fail(f"predicate {pname!r}: unknown program {pred.program!r}{known}",
                       "predicates", pname, "program")
        if pred.values == "binary":
            raise fail(f"predicate {pname!r}: a program's predicate is four-valued (outcomes -, 0, 1)",
                       "predicates", pname, "values")
        if pred.program in own:
            raise fail(f"predicate {pname!r}: program {pred.program!r} already has predicate "
                       f"{own[pred.program]!r}; a program has one predicate", "predicates", pname, "program")
        own[pred.program] = pname
    for prog_name, prog in spec.programs.items():
        if prog_name in spec.laws:
            raise fail(f"program {prog_name!r} has the name of a law; actions must be named apart",
                       "programs", prog_name)
        if prog_name not in own:
            raise fail(f"program {prog_name!r} has no predicate; add one with 'program: {prog_name}' "
                       "(its outcome is the action's outcome)", "programs", prog_name)
        for i, r in enumerate(prog.resources):
            if r not in rtype:
                raise fail(f"program {prog_name!r}: unknown resource {r!r}",
                           "programs", prog_name, "resources", i)
        if len(set(prog.resources)) != len(prog.resources):
            raise fail(f"program {prog_name!r}: resources names a resource twice",
                       "programs", prog_name, "resources")
    declared = [("laws", n, law.effects) for n, law in spec.laws.items()]
    declared += [("programs", n, prog.effects) for n, prog in spec.programs.items()]
    for section, owner, effects in declared:
        for i, q in enumerate(effects or []):
            if q not in spec.predicates:
                raise fail(f"{section[:-1]} {owner!r}: effects names unknown predicate {q!r} "
                           f"(known: {', '.join(spec.predicates)})", section, owner, "effects", i)
        if effects is not None and len(set(effects)) != len(effects):
            raise fail(f"{section[:-1]} {owner!r}: effects names a predicate twice",
                       section, owner, "effects")


def _quote_offset(located: Located, path: PathKey) -> int:
    """1 if the scalar at ``path`` was written quoted (its column points at the quote)."""
    return 1 if tuple(path) in located.quoted else 0


def _check_binding(
    spec: Spec, fail, law_name: str, inp: list[str], out: list[str] | None, path: PathKey
) -> None:
    what = f"{path[0][:-1]} {path[1]!r}" if isinstance(path[1], str) else f"controller {path[1]}"
    if law_name not in spec.laws:
        raise fail(f"{what}: unknown law {law_name!r} (known: {', '.join(spec.laws)})", *path, "law")
    law = spec.laws[law_name]
    rtype = spec.resource_type()
    for side, resources, sig in (("input", inp, law.input), ("output", out, law.output)):
        if resources is None:
            continue
        for i, r in enumerate(resources):
            if r not in rtype:
                raise fail(f"{what}: unknown resource {r!r}", *path, side, i)
            if rtype[r] != sig.type:
                raise fail(
                    f"{what}: resource {r!r} is a {rtype[r]!r}, "
                    f"but law {law_name!r} takes {sig.type!r} {side}",
                    *path,
                    side,
                    i,
                )
        if len(set(resources)) != len(resources):
            raise fail(f"{what}: {side} names a resource twice", *path, side)
        if len(resources) != sig.size:
            raise fail(
                f"{what}: law {law_name!r} takes {sig.size} {sig.type!r} {side} resources, "
                f"got {len(resources)}",
                *path,
                side,
            )
    if out is not None and law.output.from_ == "input" and not set(out) <= set(inp):
        raise fail(
            f"{what}: law {law_name!r} draws its output from its input, "
            f"but {sorted(set(out) - set(inp))[0]!r} is not an input",
            *path,
            "output",
        )
