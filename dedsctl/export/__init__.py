"""The export room: the automaton as DOT/SVG/PNG figures, JSON and libFAUDES ``.gen`` files."""

from dedsctl.export.dot import figure_dot, render
from dedsctl.export.faudes import to_faudes_gen
from dedsctl.fileio import atomic_write_bytes, atomic_write_text, check_new

__all__ = ["atomic_write_bytes", "atomic_write_text", "check_new", "figure_dot", "render", "to_faudes_gen"]
