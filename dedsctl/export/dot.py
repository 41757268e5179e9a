"""Figures of an automaton like Fig. 4 of Huber & Grupen: states by predicate vector,
edges aggregated per (state, successor) and labelled with how many actions lead there.

Rendering prefers Debian's ``dot`` (through the ``graphviz`` package) and falls back to
``pygraphviz``, whose wheels bundle Graphviz, so a user without root still gets SVG/PNG.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

from dedsctl.errors import UserError
from dedsctl.export.files import atomic_write_bytes
from dedsctl.synthesis.automaton import Automaton

FORMATS = ("dot", "svg", "png")


def _quote(s: str) -> str:
    """A DOT string literal; real newlines become DOT's centred line breaks."""
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def figure_dot(automaton: Automaton, max_edges: int | None = None, title: str | None = None) -> str:
    """DOT source of the aggregated figure; keeps the ``max_edges`` heaviest edges if given."""
    counts = automaton.edge_counts()
    edges = sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))
    omitted = 0
    if max_edges is not None and len(edges) > max_edges:
        omitted = len(edges) - max_edges
        edges = edges[:max_edges]
    heaviest = max((c for _, c in edges), default=1)
    preds = ", ".join(automaton.predicates)
    label = title or automaton.name
    label += f"\nstates ({preds}); edge label = number of enabled actions that may lead there"
    if automaton.filter:
        label += f"\nstates where {automaton.filter}"
    if omitted:
        label += f"\n{omitted} lighter edges omitted (--max-edges {max_edges})"
    lines = [
        f"digraph {_quote(automaton.name)} {{",
        f"  graph [label={_quote(label)}, labelloc=t, fontname=Helvetica, fontsize=12, layout=circo, mindist=1.4];",
        "  node [shape=circle, fontname=Courier, fontsize=11, width=0.75, fixedsize=true];",
        "  edge [fontname=Helvetica, fontsize=8, arrowsize=0.6, color=\"#33333399\"];",
    ]
    for s in automaton.states:
        n_actions = len(automaton.actions.get(s, ()))
        lines.append(f"  {_quote(s)} [tooltip={_quote(f'{s}: {n_actions} enabled actions')}];")
    shown = set(automaton.states)
    for y in sorted({y for (_x, y), _c in edges} - shown):
        lines.append(f"  {_quote(y)} [style=dashed, color=gray50, fontcolor=gray40, tooltip={_quote(y + ': outside the selection')}];")
    for (x, y), c in edges:
        width = 0.4 + 2.6 * c / heaviest
        lines.append(f"  {_quote(x)} -> {_quote(y)} [label={c}, penwidth={width:.2f}];")
    lines.append("}")
    return "\n".join(lines) + "\n"


def render(dot_source: str, fmt: str, path: str | Path) -> None:
    """Write ``dot_source`` to ``path`` as ``fmt`` (dot, svg or png), atomically."""
    if fmt not in FORMATS:
        raise UserError(f"unknown figure format {fmt!r} (choose from {', '.join(FORMATS)})")
    if fmt == "dot":
        atomic_write_bytes(path, dot_source.encode())
        return
    atomic_write_bytes(path, render_bytes(dot_source, fmt))


def render_bytes(dot_source: str, fmt: str) -> bytes:
    exe = shutil.which("dot")
    if exe is not None:
        try:
            return subprocess.run([exe, f"-T{fmt}"], input=dot_source.encode(), capture_output=True, check=True,
                                  timeout=120).stdout
        except subprocess.CalledProcessError as err:
            raise UserError(f"graphviz failed: {err.stderr.decode(errors='replace').strip()}") from None
    try:
        import pygraphviz
    except ImportError:
        raise UserError(
            "no Graphviz found to render figures: install Debian's 'graphviz' or `pip install pygraphviz`"
        ) from None
    graph = pygraphviz.AGraph(string=dot_source)
    layout = graph.graph_attr.get("layout") or "dot"
    return graph.draw(format=fmt, prog=layout)
