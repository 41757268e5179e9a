"""The spec room: pydantic models, YAML loading with positions, boolean expressions."""

from dedsctl.spec.expr import Expr, parse_expr
from dedsctl.spec.load import load_spec, loads_spec, parse_selection, spec_from_data
from dedsctl.spec.model import Spec

__all__ = ["Expr", "Spec", "load_spec", "loads_spec", "parse_expr", "parse_selection", "spec_from_data"]
