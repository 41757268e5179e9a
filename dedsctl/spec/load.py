"""Load a spec file: YAML with positions -> pydantic structure -> cross-references.

Every problem becomes a :class:`~dedsctl.errors.UserError` carrying the
``file:line:col`` of the offending value, so ``dedsctl validate`` can print one
clear line.  The result is a :class:`~dedsctl.spec.model.Spec` whose expressions
are parsed and whose names are known to be consistent.
"""

from __future__ import annotations

import difflib
import math
import re
import typing
from collections.abc import Collection
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from dedsctl.errors import Position, UserError, note
from dedsctl.spec.expr import Expr, ExprSyntaxError, parse_expr
from dedsctl.spec.model import NAME, Spec
from dedsctl.spec.references import check_references, clip, value_position
from dedsctl.spec.yamlpos import Located, PathKey, load_yaml, loads_yaml


def load_spec(path: str | Path) -> Spec:
    """Load and validate the spec at ``path``."""
    return _build(load_yaml(path))


def loads_spec(text: str, file: str = "<string>") -> Spec:
    """Load and validate a spec given as YAML text."""
    return _build(loads_yaml(text, file))


def spec_from_data(data: dict[str, Any], file: str = "<data>") -> Spec:
    """Validate a spec given as plain Python data (positions are then unknown)."""
    return _build(Located(data=data, file=file))


def parse_selection(text: str, predicates: tuple[str, ...] | list[str], source: str = "--states",
                    four_valued: Collection[str] | None = None) -> Expr:
    """Parse a state-selection expression given on the command line, checking its names.

    With ``four_valued`` (the spec's four-valued predicates), a comparison of any other
    predicate is refused as in a spec; without it comparisons are not checked.
    """
    try:
        expr = parse_expr(text)
    except ExprSyntaxError as err:
        raise UserError(f"bad expression {clip(text)!r}: {err}",
                        Position(source, 1, err.offset + 1)) from None
    for atom in expr.atoms():
        if atom.name not in predicates:
            raise UserError(f"unknown predicate {atom.name!r} (known: {', '.join(predicates)})",
                            Position(source, 1, atom.offset + 1))
    for cmp in expr.comparisons():
        if four_valued is not None and cmp.name not in four_valued:
            raise UserError(f"{cmp} compares the binary predicate {cmp.name!r}; write {cmp.name!r} or "
                            f"'!{cmp.name}'", Position(source, 1, cmp.offset + 1))
    return expr


def _build(located: Located) -> Spec:
    data = located.data
    if not isinstance(data, dict):
        raise UserError(
            "a spec is a mapping with 'name', 'resources', 'laws', 'predicates', …", located.position(())
        )
    try:
        spec = Spec.model_validate(data)
    except ValidationError as err:
        errors = err.errors()
        # an unknown key is usually the cause of a "missing" one beside it (a typo): report it first
        first = min(errors, key=lambda e: (e["type"] != "extra_forbidden", len(e["loc"])))
        loc: PathKey = tuple(first["loc"])
        raise UserError(_pydantic_message(first), value_position(located, loc, first["type"])) from None
    spec._source = located.file
    _check_names(spec, located)
    check_references(spec, located)
    return _clamp_concurrency(spec, located)


def _check_names(spec: Spec, located: Located) -> None:
    """Every name matches its pattern (docs/spec.md), reported at the name's own position."""
    def check(name: str, what: str, pattern: str, *path: str | int) -> None:
        if not re.fullmatch(pattern, name):
            shown = name if len(name) <= 40 else name[:40] + "…"
            raise UserError(
                f"{what} name {shown!r} is not a name: names match {pattern}", located.position(path)
            )

    for pool, names in spec.resources.items():
        check(pool, "resource pool", NAME, "resources", pool)
        for i, r in enumerate(names):
            check(r, "resource", NAME, "resources", pool, i)
    for law in spec.laws:
        check(law, "law", NAME, "laws", law)
    for pred in spec.predicates:
        check(pred, "predicate", NAME, "predicates", pred)
    for kind in ("safety", "domain"):
        for c in getattr(spec.constraints, kind):
            check(c, "constraint", NAME, "constraints", kind, c)
    for prog in spec.programs:
        check(prog, "program", NAME, "programs", prog)


def controller_count(spec: Spec) -> int:
    """How many distinct controllers the spec has (as synthesis enumerates them), without listing them."""
    if spec.controllers is not None:
        return len({(c.law, frozenset(c.input), frozenset(c.output)) for c in spec.controllers})
    total = 0
    for p in spec.predicates.values():
        if p.law is None:  # a program's predicate: programs are never part of a subject-to chain
            continue
        law = spec.laws[p.law]
        pool = len(p.input) if law.output.from_ == "input" else len(spec.resources[law.output.type])
        total += math.comb(pool, law.output.size)
    return total


def _clamp_concurrency(spec: Spec, located: Located) -> Spec:
    """A chain has distinct controllers: a concurrency above their number means exactly that number."""
    m = max(controller_count(spec), 1)
    if spec.concurrency <= m:
        return spec
    shown = (
        str(spec.concurrency)
        if len(str(spec.concurrency)) <= 20
        else f"of {len(str(spec.concurrency))} digits"
    )
    note(f"concurrency {shown} exceeds the number of controllers ({m}); using {m}",
         value_position(located, ("concurrency",), ""))
    return spec.model_copy(update={"concurrency": m})


def _pydantic_message(error: dict[str, Any]) -> str:
    loc = ".".join(str(p) for p in error["loc"])
    kind = error["type"]
    if kind == "extra_forbidden":
        where = f" in {'.'.join(map(str, error['loc'][:-1]))}" if len(error["loc"]) > 1 else ""
        return f"unknown key {error['loc'][-1]!r}{where}{_did_you_mean(error['loc'])}"
    if kind == "missing":
        return f"missing key {loc!r}"
    return f"{loc}: {error['msg']}"


def _did_you_mean(loc: tuple) -> str:
    """Suggest the schema key closest to an unknown one."""
    model: type[BaseModel] | None = Spec
    for part in loc[:-1]:
        if model is None:
            return ""
        field = model.model_fields.get(str(part))
        if field is None:  # a dict key (a law or predicate name) or a list index: descend into the value type
            continue
        ann = field.annotation
        args = typing.get_args(ann)
        candidates = [
            a
            for a in (ann, *args, *[b for a in args for b in typing.get_args(a)])
            if isinstance(a, type) and issubclass(a, BaseModel)
        ]
        model = candidates[0] if candidates else None
    if model is None:
        return ""
    keys = [f.alias or name for name, f in model.model_fields.items()]
    close = difflib.get_close_matches(str(loc[-1]), keys, n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""
