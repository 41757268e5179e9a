"""A stage run's figures: the learned policy (Figs. 3, 6, 9), the episode curve, the posture distribution
(Fig. 4b), a camera snapshot (Fig. 4a) and a GIF of one greedy episode.

* ``policy.svg`` (+ ``policy.dot``): states labelled with their four-valued predicate values
  (``X0-``), the greedy action of each, and the next states training observed after it with their
  frequencies.  A program used as an action is drawn as in Fig. 1 of the paper -- the abstract
  transition icon: the state's edge enters a box named after the program, out of which its outcomes
  (−, 0, 1 of the program's predicate) lead to the next states;
* ``episodes.png``: actions and reward per training episode;
* ``posture.png`` (stage 1): Pr(θ_head | u = u₀) over the head's pan/tilt grid after training, the
  presentation direction marked;
* ``camera.png`` and ``greedy.gif``: one greedy episode (an evaluation seed) rendered headless --
  a side view and the left camera's view; the PNG is its last frame.

Every file is written atomically; a figure that cannot be made is a warning in metrics.json, not an error.
"""

from __future__ import annotations

import io
from collections import Counter
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dedsctl.fileio import atomic_write_bytes

GIF_EVERY = 6  # control ticks (60 Hz) between GIF frames: 10 frames per simulated second (real time)
GIF_MAX_FRAMES = 120  # 12 s of simulated time
FRAME = (200, 150)  # each half of a frame (side view, left camera), px


def write_all(out: Path, metrics: Mapping[str, Any], episodes: Sequence[Any], steps: Sequence[dict[str, Any]],
              session: Any, stage: Any, greedy: Mapping[str, str], seed: int, render: bool,
              held: Any = None) -> list[str]:
    """Every figure of a stage run; returns the warnings of those that could not be made."""
    warnings = []
    programs = set(session.programs)
    w = policy_graph(out / "policy.svg", out / "policy.dot", greedy, steps, programs,
                     f"{metrics['program']} (stage {metrics['stage']}): "
                     f"({', '.join(metrics['predicates'])})", "X" * len(metrics["predicates"]),
                     metrics["predicates"].index(stage.program.goal))
    if w:
        warnings.append(w)
    episode_curve(out / "episodes.png", episodes, f"{metrics['program']}: training episodes")
    if "posture" in metrics:
        posture_figure(out / "posture.png", metrics["posture"])
    if render:
        try:
            greedy_gif(out / "greedy.gif", out / "camera.png", session, stage, greedy, metrics, seed,
                       held=held)
        except Exception as err:  # rendering is an extra: the run's results stand without it
            warnings.append(f"greedy.gif/camera.png not written: {type(err).__name__}: {err}")
    return warnings


def _html(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def policy_graph(svg: Path, dot: Path, greedy: Mapping[str, str], steps: Sequence[dict[str, Any]],
                 programs: set[str], title: str, start: str, goal_index: int | None = None) -> str | None:
    """Write the policy automaton; a warning if Graphviz could not render the SVG.

    The start state is double-ringed, goal states (the goal predicate 1) are double circles, states
    the policy has no action for are grey."""
    import graphviz

    nexts: dict[tuple[str, str], Counter[str]] = {}
    for s in steps:
        nexts.setdefault((s["state"], s["action"]), Counter())[s["next"]] += 1
    g = graphviz.Digraph("policy", graph_attr={"rankdir": "LR", "label": title, "labelloc": "t",
                                               "fontsize": "12"})
    g.attr("node", shape="circle", fontname="monospace", fontsize="11")
    g.attr("edge", fontname="monospace", fontsize="9")
    states = sorted(set(greedy) | {y for (x, a), c in nexts.items() if greedy.get(x) == a for y in c})
    for s in states:
        attrs = {"peripheries": "2"} if s == start else {}
        if goal_index is not None and s[goal_index] == "1":
            attrs["shape"] = "doublecircle"
        if s not in greedy:
            attrs.update(style="filled", fillcolor="gray92")
        g.node(s, s, **attrs)
    for k, x in enumerate(sorted(greedy)):
        a = greedy[x]
        outcomes = nexts.get((x, a), Counter())
        total = sum(outcomes.values())
        if a in programs:  # Fig. 1: the abstract-transition icon of a program run as one action
            icon = f"program-{k}"  # no ':' in an edge's node id: DOT reads it as a port
            g.node(icon, f"<<B>{_html(a)}</B><BR/><FONT POINT-SIZE='8'>program: - | 0 | 1</FONT>>",
                   shape="box", style="rounded,filled", fillcolor="lightyellow", fontname="Helvetica")
            g.edge(x, icon, arrowhead="none", penwidth="2")
            for y, n in sorted(outcomes.items()):
                g.edge(icon, y, label=f"{100 * n / total:.0f}%")
            continue
        for i, (y, n) in enumerate(sorted(outcomes.items())):  # the action named on its first edge
            g.edge(x, y, label=(_html(a) + "\n" if i == 0 else "") + f"{100 * n / total:.0f}%")
    atomic_write_bytes(dot, g.source.encode())
    from dedsctl.errors import UserError
    from dedsctl.export.dot import render_bytes

    try:
        atomic_write_bytes(svg, render_bytes(g.source, "svg"))
    except UserError as err:
        return f"policy.svg not written: {err.message}; policy.dot is there"
    return None


def _png(fig: Any, path: Path) -> None:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def episode_curve(path: Path, episodes: Sequence[Any], title: str) -> None:
    """Actions (bars) and reward (line) per training episode."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = np.arange(1, len(episodes) + 1)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.bar(n, [e.actions for e in episodes], color=["C0" if e.achievable else "0.75" for e in episodes],
           label="actions (grey: goal not achievable)")
    ax.set_xlabel("training episode")
    ax.set_ylabel("actions")
    ax2 = ax.twinx()
    ax2.plot(n, [e.reward for e in episodes], "o-", color="C3", lw=1.2, ms=4, label="MMI reward")
    ax2.set_ylabel("reward", color="C3")
    ax2.set_ylim(bottom=0)
    ax.set_title(title)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, fontsize=8)
    fig.tight_layout()
    _png(fig, path)


def posture_figure(path: Path, posture: Mapping[str, Any]) -> None:
    """Fig. 4b: the learned distribution over the head's pan/tilt grid."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    nx, ny = posture["grid"]
    w = np.asarray(posture["weights"]).reshape(nx, ny)  # postures are pan-major
    (p0, p1), (t0, t1) = posture["pan_range"], posture["tilt_range"]
    fig, ax = plt.subplots(figsize=(6, 4))
    im = ax.imshow(w.T, origin="lower", aspect="auto", cmap="viridis",
                   extent=(p0 - (p1 - p0) / (2 * (nx - 1)), p1 + (p1 - p0) / (2 * (nx - 1)),
                           t0 - (t1 - t0) / (2 * (ny - 1)), t1 + (t1 - t0) / (2 * (ny - 1))))
    fig.colorbar(im, ax=ax, label="Pr(θ_head | u = u₀)")
    d = posture.get("presentation_direction")
    if d is not None:
        ax.plot([d[0]], [d[1]], "r+", ms=14, mew=2, label="presentation direction")
        ax.legend(loc="lower left", fontsize=8)
    ax.set_xlabel("pan (rad)")
    ax.set_ylabel("tilt (rad, + looks down)")
    ax.set_title(f"after {posture['observations']} converged tracks: entropy "
                 f"{posture['entropy_bits_before']:.2f} → {posture['entropy_bits_after']:.2f} bits")
    fig.tight_layout()
    _png(fig, path)


def _frame(session: Any) -> np.ndarray:
    from dedsctl.backends.pybullet._pb import pb

    world = session.world
    c = world.client
    view = pb.computeViewMatrixFromYawPitchRoll([0.2, 0.0, 0.9], 1.9, 130, -25, 0, 2, physicsClientId=c)
    proj = pb.computeProjectionMatrixFOV(45, FRAME[0] / FRAME[1], 0.05, 8, physicsClientId=c)
    _, _, rgba, _, _ = pb.getCameraImage(FRAME[0], FRAME[1], view, proj, renderer=pb.ER_TINY_RENDERER,
                                         physicsClientId=c)
    side = np.reshape(np.asarray(rgba, dtype=np.uint8), (FRAME[1], FRAME[0], 4))[:, :, :3]
    q_head = world.q_measured()[session.body.cols["head"]]
    eye, _ = world.camera_image(world.stereo(q_head), 0, FRAME)
    return np.concatenate([side, eye], axis=1)


def greedy_gif(gif: Path, png: Path, session: Any, stage: Any, greedy: Mapping[str, str],
               metrics: Mapping[str, Any], seed: int, chooser: Any = None, held: Any = None) -> None:
    """Play the greedy policy on the first evaluation seed, rendering every ``GIF_EVERY`` control ticks
    (``chooser``: the evaluation's own greedy chooser of that episode; else one seeded by ``seed``)."""
    from PIL import Image

    from dedsctl.backends.episodes import play_episode
    from dedsctl.learning.episode_eval import Enabled, GreedyChooser

    seeds = metrics["greedy_eval"].get("seeds") or [None]
    frames: list[np.ndarray] = []
    ticks = [0]

    def hook(world: Any) -> None:
        ticks[0] += 1
        if ticks[0] % GIF_EVERY == 0 and len(frames) < GIF_MAX_FRAMES:
            frames.append(_frame(session))

    if seeds[0] is not None:
        session.reset(int(seeds[0]))
    frames.append(_frame(session))
    prog = stage.program
    if chooser is None:
        chooser = GreedyChooser(greedy, Enabled(prog.actions, [b.name for b in prog.state], None), seed, held)
    session.world.tick_hooks.append(hook)
    try:
        for _ in play_episode(session, stage, chooser, 0, prog.cap):
            pass
    finally:
        session.world.tick_hooks.remove(hook)
    frames.append(_frame(session))
    images = [Image.fromarray(f) for f in frames]
    buf = io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], duration=100, loop=0)
    atomic_write_bytes(gif, buf.getvalue())
    buf = io.BytesIO()
    images[-1].save(buf, format="PNG")
    atomic_write_bytes(png, buf.getvalue())


class BackgroundGif:
    """``greedy.gif`` and ``camera.png`` rendered in a forked process while the evaluation runs.

    The child opens a fresh session (``opener``) and plays the evaluation's first greedy episode --
    its seed and its chooser, so the GIF shows that episode as evaluation plays it -- then writes both
    files atomically and reports a warning (or nothing) through a pipe.  Rendering is the slowest
    figure (two TinyRenderer images per frame), and this way it costs no wall time of its own."""

    def __init__(self, out: Path, opener: Any, stage: Any, greedy: Mapping[str, str], eval_seed: int,
                 chooser: Any) -> None:
        import os

        self.read, write = os.pipe()
        self.pid = os.fork()
        if self.pid == 0:
            code = 0
            try:
                os.close(self.read)
                message = b""
                try:
                    session = opener()
                    metrics = {"greedy_eval": {"seeds": [eval_seed]}}
                    greedy_gif(out / "greedy.gif", out / "camera.png", session, stage, greedy, metrics, 0,
                               chooser)
                    session.close()
                except Exception as err:  # rendering is an extra: reported as a warning
                    message = f"greedy.gif/camera.png not written: {type(err).__name__}: {err}".encode()
                with os.fdopen(write, "wb") as pipe:
                    pipe.write(message)
            except BaseException:  # noqa: BLE001
                code = 1
            finally:
                os._exit(code)
        os.close(write)

    def wait(self) -> list[str]:
        """The warnings of the child (none when both files were written)."""
        import os

        with os.fdopen(self.read, "rb") as pipe:
            message = pipe.read().decode()
        _, status = os.waitpid(self.pid, 0)
        if status != 0 and not message:
            message = f"greedy.gif/camera.png not written: the renderer exited with status {status}"
        return [message] if message else []
