"""Figures of one analysed run, like thesis Figures 5.26-5.33 (matplotlib PNGs)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from planner_service.plotting import draw_map, draw_pose, new_figure, save_figure
from sim.vessel import hull_in_ned

PLOT_POINTS = 4000  # a time series longer than this is drawn as its min/max envelope in this many points
TRACK_POINTS = 20_000  # a longer track is drawn through every k-th pose
MAX_HULLS = 200  # hull outlines drawn along a track at most (every 15 s, or sparser on long runs)


def envelope(t: np.ndarray, y: np.ndarray, points: int = PLOT_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) as drawn: a long series' minimum and maximum in each of points/2 time buckets, in time
    order, which a figure cannot tell from the whole series (a 139-hour run is 1 M samples: drawing
    them all took over 1 GB in matplotlib)."""
    if len(y) <= points:
        return t, y
    buckets = points // 2
    edges = np.linspace(0, len(y), buckets + 1).astype(int)
    lo = np.minimum.reduceat(y, edges[:-1])
    hi = np.maximum.reduceat(y, edges[:-1])
    ti = np.repeat(t[edges[:-1]], 2)
    yi = np.column_stack([lo, hi]).ravel()
    return ti, yi


def write_plots(a, harbour, params, out_dir: str | Path, every_s: float = 15.0) -> list[Path]:
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    s, t = a.series, a.t
    name = f"run{a.run['run_id']}"
    if "north" in s:
        fig, ax = new_figure((8, 8))
        pts = np.c_[s["north"], s["east"]]
        centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
        radius = 0.5 * float(np.ptp(pts, axis=0).max()) + 20.0
        if harbour is not None:
            draw_map(ax, harbour, centre, radius)
        else:
            ax.set_aspect("equal")
        k_track = max(1, -(-len(t) // TRACK_POINTS))
        if "ref_north" in s:
            ax.plot(s["ref_east"][::k_track], s["ref_north"][::k_track], "r--", lw=1, label="reference")
        ax.plot(s["east"][::k_track], s["north"][::k_track], "b-", lw=1.2, label="vessel")
        for tk in np.arange(0.0, t[-1] + 1e-9, max(every_s, float(t[-1]) / MAX_HULLS)):
            k = int(np.searchsorted(t, tk))
            k = min(k, len(t) - 1)
            draw_pose(
                ax, hull_in_ned(params, s["north"][k], s["east"][k], s["heading"][k]), "tab:blue", lw=0.7
            )
        ax.legend(fontsize=8)
        ax.set_title(f"{name}: trajectory")
        written.append(out / f"{name}_trajectory.png")
        save_figure(fig, written[-1])

        fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
        for ax, key, label, scale in zip(
            axes,
            ("north", "east", "heading"),
            ("north [m]", "east [m]", "heading [deg]"),
            (1, 1, 180 / np.pi),
        ):
            ax.plot(*envelope(t, s[key] * scale), "b-", label="vessel")
            if f"ref_{key}" in s:
                ax.plot(*envelope(t, s[f"ref_{key}"] * scale), "r--", label="reference")
            ax.set_ylabel(label)
            ax.grid(True, lw=0.3)
        axes[0].legend(fontsize=8)
        axes[-1].set_xlabel("time [s]")
        written.append(out / f"{name}_pose.png")
        save_figure(fig, written[-1])
    for key, label in (
        ("DNO_m", "DNO [m]"),
        ("clearance_m", "hull clearance [m]"),
        ("E_elec_kJ", "E_elec [kJ]"),
        ("E_mech", "E_mech"),
        ("IAE", "IAE"),
        ("IAEW", "IAEW"),
        ("C", "C"),
        ("AWT", "AWT"),
    ):
        if key not in s:
            continue
        fig, ax = plt.subplots(figsize=(8, 3.2))
        ax.plot(*envelope(t, s[key]), "b-")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(label)
        ax.grid(True, lw=0.3)
        ax.set_title(f"{name}: {label}")
        written.append(out / f"{name}_{key}.png")
        save_figure(fig, written[-1])
    return written
