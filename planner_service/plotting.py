"""Matplotlib drawings of maps and plans (east to the right, north up, equal axes)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from planner_service.maps import HarbourMap  # noqa: E402
from sim.vessel import POSE

KIND_COLOURS = {"land": "#c9b98f", "quay": "#a89a7a", "pontoon": "#8a8f99", "vessel": "#7f6a9a"}


def draw_map(ax, harbour: HarbourMap, around=None, radius=None, labels=False) -> None:
    ax.set_facecolor("#dceaf5")
    for p in harbour.polygons:
        v = p.vertices
        ax.fill(v[:, 1], v[:, 0], color=KIND_COLOURS.get(p.kind, "#c9b98f"), ec="k", lw=0.4)
        if labels:
            c = p.shape.representative_point()
            if around is None or np.hypot(c.x - around[0], c.y - around[1]) < radius:
                ax.text(c.y, c.x, p.id, fontsize=6, ha="center")
    for b in harbour.berths:  # the fenders along the quay edge and the berth's name at the moored pose
        f = b.geometry.fender_polygon()
        ax.fill(f[:, 1], f[:, 0], color="#d62728", lw=0)
        ax.plot(b.east, b.north, marker="o", ms=3, color="#d62728")
        ax.text(b.east, b.north, f" {b.id}", fontsize=7, color="#d62728")
    if around is not None and radius is not None:
        ax.set_xlim(around[1] - radius, around[1] + radius)
        ax.set_ylim(around[0] - radius, around[0] + radius)
    ax.set_aspect("equal")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.grid(True, lw=0.3)


def draw_pose(ax, outline_ne: np.ndarray, colour: str, lw: float = 1.0, fill: bool = False) -> None:
    """Draw a hull outline given as (k, 2) [north, east] vertices."""
    ring = np.vstack([outline_ne, outline_ne[:1]])
    if fill:
        ax.fill(ring[:, 1], ring[:, 0], color=colour, alpha=0.5, lw=0)
    ax.plot(ring[:, 1], ring[:, 0], color=colour, lw=lw)


def save_figure(fig, path) -> None:
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def new_figure(size=(8, 8)):
    return plt.subplots(figsize=size)


def plot_plan(
    path, harbour: HarbourMap, params, t, x, astar_path, title: str = "", every_s: float = 15.0
) -> None:
    """Map, A* guess, planned trajectory and hull poses every `every_s` seconds."""
    from sim.vessel import hull_in_ned

    fig, ax = new_figure((9, 9))
    pts = np.c_[x[0], x[1]]
    centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    radius = 0.5 * float((pts.max(axis=0) - pts.min(axis=0)).max()) + 25.0
    draw_map(ax, harbour, centre, radius)
    ax.plot(astar_path[:, 1], astar_path[:, 0], "o--", color="tab:blue", ms=3, lw=1, label="A* guess")
    ax.plot(x[1], x[0], "-", color="tab:red", lw=1.5, label="planned trajectory")
    for tk in np.arange(0.0, t[-1] + 1e-9, every_s):
        st = np.array([np.interp(tk, t, x[i]) for i in range(3)])
        draw_pose(ax, hull_in_ned(params, *st), "tab:red", lw=0.8)
    draw_pose(ax, hull_in_ned(params, *x[POSE, 0]), "tab:blue", lw=1.2, fill=True)
    draw_pose(ax, hull_in_ned(params, *x[POSE, -1]), "tab:green", lw=1.2, fill=True)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title or "plan")
    save_figure(fig, path)
