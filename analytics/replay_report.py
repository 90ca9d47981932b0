"""What `dock replay` and `dock identify` show: the error table, figures of predicted vs measured
per window, and the same in Rerun."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from analytics.replay import DOF_KEYS, ReplayResult

UNITS = {"u": "m/s", "v": "m/s", "r": "deg/s", "north": "m", "east": "m", "heading": "deg"}
LABELS = {
    "model": "model",
    "base": "base vessel",
    "compare": "compare",
    "constant_velocity": "constant velocity",
}
SHOWN_WINDOWS = 6  # per log in the figures: spread over the log


def error_table(errors: dict, title: str):
    """A rich Table: one row per DOF, median and p90 of each model's window RMSE."""
    from rich.markup import escape
    from rich.table import Table

    t = Table(title=escape(title))
    t.add_column(escape("DOF [unit]"))
    for key in errors:
        t.add_column(f"{LABELS.get(key, key)} median", justify="right")
        t.add_column(f"{LABELS.get(key, key)} p90", justify="right")
    for dof in DOF_KEYS:
        cells = []
        for e in errors.values():
            cells += [_num(e[dof]["median"]), _num(e[dof]["p90"])]
        t.add_row(escape(f"{dof} [{UNITS[dof]}]"), *cells)
    return t


def _num(v) -> str:
    return "–" if v is None or not math.isfinite(v) else f"{v:.3g}"


def _shown(n: int) -> np.ndarray:
    return np.unique(np.linspace(0, n - 1, min(n, SHOWN_WINDOWS)).round().astype(int))


def write_figures(result: ReplayResult, out_dir: Path) -> list[Path]:
    """One PNG per log: each DOF's measurement and, for a few windows, every model's prediction."""
    import matplotlib.pyplot as plt

    from planner_service.plotting import save_figure

    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    colours = {"model": "tab:blue", "compare": "tab:green", "constant_velocity": "tab:gray"}
    for n, (trial, win, preds) in enumerate(result.series):
        fig, axes = plt.subplots(6, 1, figsize=(10, 13), sharex=True)
        order = (3, 4, 5, 0, 1, 2)
        scale = (1.0, 1.0, math.degrees(1.0), 1.0, 1.0, math.degrees(1.0))
        for ax, d, s, dof in zip(axes, order, scale, DOF_KEYS):
            ax.plot(trial.t_nav, trial.state[d] * s, color="black", lw=0.8, label="measured")
            for w in _shown(len(win.start)):
                t0 = trial.t_nav[win.start[w]]
                for key, (grid, pred) in preds.items():
                    label = LABELS[key] if w == _shown(len(win.start))[0] else None
                    ax.plot(t0 + grid, pred[d, w] * s, color=colours.get(key, "tab:red"), lw=1.2, label=label)
            ax.set_ylabel(f"{dof} [{UNITS[dof]}]")
        axes[0].legend(loc="upper right", fontsize=8)
        axes[0].set_title(f"{trial.path.name}: replay over {win.horizon_s:g} s windows")
        axes[-1].set_xlabel("t [s from the log's first pose]")
        path = out_dir / f"replay-{n + 1}-{trial.path.stem}.png"
        save_figure(fig, path)
        written.append(path)
    return written


def record_rerun(result: ReplayResult, rrd: Path) -> None:
    """The measurements and the shown windows' predictions as Rerun time series (time: s from
    each log's first pose), one entity per log, DOF and model."""
    import rerun as rr

    rec = rr.RecordingStream("ferry-dock", recording_id=f"replay-{rrd.stem}")
    with rec:
        rr.save(str(rrd))
        for n, (trial, win, preds) in enumerate(result.series):
            base = f"replay/{n + 1}_{trial.path.stem}"
            for d, dof in zip((3, 4, 5, 0, 1, 2), DOF_KEYS):
                s = math.degrees(1.0) if d in (2, 5) else 1.0
                _scalars(
                    rr, f"{base}/{dof}/measured", trial.t_nav, trial.state[d] * s, f"{dof} [{UNITS[dof]}]"
                )
                for w in _shown(len(win.start)):
                    t0 = trial.t_nav[win.start[w]]
                    for key, (grid, pred) in preds.items():
                        _scalars(rr, f"{base}/{dof}/{key}/window_{w}", t0 + grid, pred[d, w] * s, LABELS[key])
        rec.flush()
    rec.disconnect()


def _scalars(rr, entity: str, t: np.ndarray, values: np.ndarray, name: str) -> None:
    rr.log(entity, rr.SeriesLines(names=[name]), static=True)
    rr.send_columns(
        entity,
        indexes=[rr.TimeColumn("t", duration=np.asarray(t, dtype=float))],
        columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)),
    )
