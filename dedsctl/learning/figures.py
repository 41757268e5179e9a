"""The run's figures: the learning curve (paper Fig. 5) and the learned policy (Fig. 6).

* ``learning_curve.png``: the moving average of the reward (rad/step) against
  steps, ε on a second axis, the evaluation phase shaded; a second panel shows
  the evaluation phase alone, as the paper's right-hand graph does.
* ``policy.svg``: the learned policy as a nondeterministic automaton -- every
  state reachable from the start state under the policy on the learnt model, each
  edge labelled with p̂; the central gait cycle bold, transitions below 2 % dashed,
  unsafe states red; the cycle's controllers listed beside it, as in Fig. 6.

Matplotlib runs on the Agg backend (no display); the SVG is rendered like every
other figure (:func:`dedsctl.export.dot.render_bytes`: Debian's ``dot`` if present,
else the Graphviz that pygraphviz's wheels bundle).  Without either the DOT source is
still written and the caller is told why the SVG is missing.  All files are written
atomically.
"""

from __future__ import annotations

import io
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dedsctl.fileio import atomic_write_bytes
from dedsctl.learning.metrics import moving_average
from dedsctl.learning.model import TransitionModel

DASHED_BELOW = 0.02


def learning_curve(
    records: Sequence[dict[str, Any]],
    path: Path,
    window: int,
    title: str = "",
    eval_rate: float | None = None,
) -> None:
    """Write the learning-curve PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rewards = [r["reward"] for r in records]
    steps = np.arange(1, len(records) + 1)
    ma = moving_average(rewards, window)
    eps = [r["epsilon"] for r in records]
    ev_start = next((i for i, r in enumerate(records) if r.get("evaluation")), None)
    has_eval = ev_start is not None
    fig, axes = plt.subplots(
        1, 2 if has_eval else 1, figsize=(11 if has_eval else 7, 4), squeeze=False,
        gridspec_kw={"width_ratios": [2, 1]} if has_eval else None,
    )
    ax = axes[0][0]
    ax.plot(steps, rewards, color="0.8", lw=0.5, label="per step")
    ax.plot(steps, ma, color="C0", lw=1.8, label=f"moving average ({window} steps)")
    if has_eval:
        ax.axvspan(ev_start + 0.5, len(records) + 0.5, color="C2", alpha=0.12, label="evaluation (ε = 0)")
    if eval_rate is not None:
        ax.axhline(eval_rate, color="C2", ls=":", lw=1, label=f"evaluation mean {eval_rate:.3f}")
    viol = [i + 1 for i, r in enumerate(records) if r["safety_violation"]]
    if viol:
        ax.plot(viol, [ma[i - 1] for i in viol], "rx", ms=5, label=f"safety violations ({len(viol)})")
    ax.set_xlabel("step (controller activations)")
    ax.set_ylabel("reward (rad/step)")
    ax.set_xlim(0, len(records) + 1)
    ax2 = ax.twinx()
    ax2.plot(steps, eps, color="C1", lw=1, ls="--")
    ax2.set_ylabel("ε (exploration)", color="C1")
    ax2.set_ylim(0, 1.05)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(title or "learning curve")
    if has_eval:
        axe = axes[0][1]
        es = steps[ev_start:]
        axe.plot(es, rewards[ev_start:], color="0.7", lw=0.6)
        axe.plot(es, moving_average(rewards[ev_start:], min(window, len(es))), color="C2", lw=1.8)
        axe.set_title("evaluation phase (fixed policy)")
        axe.set_xlabel("step")
        axe.set_ylabel("rad/step")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def _reachable(
    model: TransitionModel, policy: dict[str, str], start: str, is_terminal: Callable[[str], bool]
) -> list[str]:
    """States reachable from ``start`` under the policy, then every other state whose policy
    action was tried (Fig. 6 shows how the policy leads those back to the cycle)."""
    seen = [start] + sorted(s for s, a in policy.items() if s != start and model.count(s, a))
    queued = list(seen)
    while queued:
        x = queued.pop()
        if is_terminal(x) or x not in policy:
            continue
        for y in model.p_hat(x, policy[x]):
            if y not in seen:
                seen.append(y)
                queued.append(y)
    return seen


def policy_graph(
    model: TransitionModel,
    policy: dict[str, str],
    start: str,
    cycle_states: Sequence[str] | None,
    is_terminal: Callable[[str], bool],
    svg_path: Path,
    dot_path: Path,
    title: str = "",
) -> str | None:
    """Write the policy automaton (DOT always, SVG when Graphviz can render); returns a warning or None."""
    import graphviz

    attrs = {"rankdir": "LR", "label": title, "labelloc": "t", "fontsize": "12"}
    g = graphviz.Digraph("policy", graph_attr=attrs)
    g.attr("node", shape="circle", fontname="monospace", fontsize="10")
    g.attr("edge", fontname="monospace", fontsize="9")
    cyc = list(cycle_states or [])
    cyc_edges = {(cyc[i], cyc[(i + 1) % len(cyc)]) for i in range(len(cyc))} if cyc else set()
    for s in _reachable(model, policy, start, is_terminal):
        attrs = {}
        if is_terminal(s):
            attrs = {"color": "red", "fontcolor": "red", "shape": "octagon"}
        elif s in cyc:
            attrs = {"penwidth": "2.5"}
        if s == start:
            attrs["peripheries"] = "2"
        g.node(s, s, **attrs)
        a = policy.get(s)
        if a is None or is_terminal(s):
            continue
        for y, p in sorted(model.p_hat(s, a).items()):
            e = {"label": f"{100 * p:.0f}%" if p >= 0.005 else f"{100 * p:.1f}%"}
            if (s, y) in cyc_edges and p == max(model.p_hat(s, a).values()):
                e.update(penwidth="3", style="bold")
            elif p < DASHED_BELOW:
                e.update(style="dashed", color="gray40")
            g.edge(s, y, **e)
    if cyc:
        rows = "".join(
            f'<TR><TD ALIGN="LEFT">{s}</TD><TD ALIGN="LEFT">{_html(policy[s])}</TD></TR>' for s in cyc
        )
        g.node(
            "legend",
            '<<TABLE BORDER="0" CELLBORDER="1" CELLSPACING="0">'
            f'<TR><TD COLSPAN="2"><B>central gait cycle</B></TD></TR>{rows}</TABLE>>',
            shape="plaintext",
        )
    atomic_write_bytes(dot_path, g.source.encode())
    from dedsctl.errors import UserError
    from dedsctl.export.dot import render_bytes

    try:  # Debian's dot if installed, else pygraphviz's bundled Graphviz (the export room's renderer)
        svg = render_bytes(g.source, "svg")
    except UserError as err:
        return f"policy.svg not written: {err.message}; policy.dot is there"
    atomic_write_bytes(svg_path, svg)
    return None


def _html(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
