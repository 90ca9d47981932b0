"""`dock envelope`: a crossing's operating envelope — up to which wind, per direction, it is safe.

Every wind speed x direction x seed is flown in closed loop on Dask (as `dock sweep`: a LocalCluster or
any scheduler; the results in DIR/envelope.duckdb, so a second run does only what is missing), each
planned with its condition's mean wind as the forecast (a plan outside the vessel's estimated
envelope is planned anyway: the envelope measures it). A run is safe when every criterion holds:

- `contact`: no contact with land outside the berth phase;
- `impact`: the berthing impact at most IMPACT_MAX_MPS;
- `slide`: the slide along the quay during the hold at most SLIDE_MAX_M;
- `hold`: the hold reached and kept for HOLD_KEPT_S.

Per direction the envelope is the highest speed below the lowest failing one (every seed of every
speed up to it safe): a noisy pass above a failure does not count. docs/design.md §10 has the
formats (envelope.json, the `--json` object).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import typer

from planner_service.envelope import ENVELOPE_FORMAT
from sim.errors import InputError, field_error
from sim.provenance import sha256_bytes

CRITERIA = ("contact", "impact", "slide", "hold")
IMPACT_MAX_MPS = 0.1
SLIDE_MAX_M = 0.2
HOLD_KEPT_S = 60.0
MAX_CELLS = 20_000  # runs: a grid larger than this is a typo in a list, not an envelope
MAX_WIND_MPS = 30.0


@dataclass(frozen=True)
class EnvelopeGrid:
    from_berth: str
    to_berth: str
    wind_mps: tuple[float, ...]
    wind_from_deg: tuple[float, ...]
    seeds: int = 1
    current: str = ""  # SPEED@TO_DEG, one current for every run ("" = none)
    vessel_toml: str = ""  # "" = the bundled default

    def validate(self) -> None:
        for v in self.wind_mps:
            if not (math.isfinite(v) and 0.0 <= v <= MAX_WIND_MPS):
                raise field_error("wind_mps", f"{v:g}: speeds must be in [0, {MAX_WIND_MPS:g}] m/s")
        if len(set(self.wind_mps)) < len(self.wind_mps):
            raise InputError(f"wind_mps: a speed repeats ({', '.join(f'{v:g}' for v in self.wind_mps)})", ("wind_mps",))
        seen = {}
        for d in self.wind_from_deg:
            if not math.isfinite(d):
                raise field_error("wind_from_deg", f"{d}: directions must be finite degrees")
            if d % 360.0 in seen:
                raise field_error("wind_from_deg", f"{d:g}: the same direction as {seen[d % 360.0]:g}")
            seen[d % 360.0] = d
        if not 1 <= self.seeds <= 1000:
            raise field_error("seeds", f"{self.seeds}: must be in [1, 1000]")
        n = len(self.wind_mps) * len(self.wind_from_deg) * self.seeds  # counted before they are built
        if not self.wind_mps or not self.wind_from_deg or not 0 < n <= MAX_CELLS:
            raise InputError(f"the envelope has {n:,} runs: it needs 1 to {MAX_CELLS:,}")

    def tasks(self) -> list[EnvelopeTask]:
        return [EnvelopeTask(self, w, d % 360.0, s) for d in self.wind_from_deg for w in self.wind_mps
                for s in range(self.seeds)]  # fmt: skip

    def identity(self) -> dict:
        return {"from_berth": self.from_berth, "to_berth": self.to_berth, "current": self.current,
                "vessel_sha256": sha256_bytes(self.vessel_toml.encode()) if self.vessel_toml else ""}  # fmt: skip


@dataclass(frozen=True)
class EnvelopeTask:
    grid: EnvelopeGrid
    wind_mps: float
    wind_from_deg: float
    seed: int

    @property
    def plan_key(self) -> str:
        forecast = (self.wind_mps, self.wind_from_deg if self.wind_mps else 0.0)  # calm: one plan
        return sha256_bytes(json.dumps({**self.grid.identity(), "forecast": forecast}).encode())

    @property
    def key(self) -> str:
        import sim

        doc = {"plan": self.plan_key, "wind": [self.wind_mps, self.wind_from_deg], "seed": self.seed,
               "tool_version": sim.__version__}  # fmt: skip
        return sha256_bytes(json.dumps(doc).encode())


# --- the work of one run (in a Dask worker) --------------------------------------------------------


def make_plan(task: EnvelopeTask, plans_dir: str) -> str:
    """The crossing planned for the run's mean wind (cached by its key); its path."""
    from planner_service import DEFAULT_MAP
    from planner_service.berths import find_berth
    from planner_service.crossing import Crossing
    from planner_service.maps import load_map
    from planner_service.messages import plan_trajectory
    from planner_service.planner import Conditions, PlanOptions
    from planner_service.trajectory import write_trajectory
    from sim.environment import parse_forecast
    from sim.vessel import load_vessel, parse_vessel

    path = Path(plans_dir) / f"crossing-{task.plan_key[:16]}.traj.json"
    if path.is_file():
        return str(path)
    g = task.grid
    harbour = load_map(DEFAULT_MAP)
    crossing = Crossing(find_berth(harbour, g.from_berth, "--from-berth"), find_berth(harbour, g.to_berth, "--to-berth"))
    wind = f"{task.wind_mps:g}@{task.wind_from_deg:g}" if task.wind_mps else None
    params = parse_vessel(g.vessel_toml, "--vessel") if g.vessel_toml else load_vessel()
    traj, result = plan_trajectory(params, harbour, None, None, PlanOptions(), Conditions(forecast=parse_forecast(wind, g.current or None), crossing=crossing))
    if not result.ok:
        raise RuntimeError(f"plan for {wind or 'calm'} failed: {result.reason}")
    tmp = path.with_name(path.name + ".tmp")
    write_trajectory(traj, tmp)
    tmp.replace(path)
    return str(path)


def run_task(task: EnvelopeTask, plan_path: str) -> dict:
    """Fly one run; its criteria. Never raises: a failure is a result."""
    from dock.pipeline import FlightOptions, fly_trajectory_file
    from sim.berth import BerthConfig
    from sim.environment import parse_current, parse_wind
    from sim.loop import SimConfig
    from sim.vessel import parse_vessel

    row = {"key": task.key, "wind_mps": task.wind_mps, "wind_from_deg": task.wind_from_deg, "seed": task.seed,
           "status": "ok", "error": "", "failed": ""}  # fmt: skip
    started = time.perf_counter()
    try:
        g = task.grid
        cfg = SimConfig(seed=task.seed, wind=parse_wind(f"{task.wind_mps:g}@{task.wind_from_deg:g}"),
                        **({"current": parse_current(g.current)} if g.current else {}))  # fmt: skip
        vessel = parse_vessel(g.vessel_toml, "--vessel") if g.vessel_toml else None
        flight, _ = fly_trajectory_file(
            Path(plan_path),
            cfg,
            flight=FlightOptions(berth_cfg=BerthConfig(hold_s=HOLD_KEPT_S)),
            vessel=vessel,
            allow_unsafe=True,
        )
        row.update(judge(flight.log, flight.params))
    except Exception as exc:  # noqa: BLE001 - the run's error is its result
        row.update(status="failed", error=f"{type(exc).__name__}: {' '.join(str(exc).split())}"[:300])
    row["elapsed_s"] = time.perf_counter() - started
    return row


def judge(log, params) -> dict:
    """The run's crossing metrics and the criteria it fails (CRITERIA, comma-separated)."""
    import numpy as np

    s = log.summary(np.array([t.max_rpm for t in params.thrusters]), params)
    events = log.phase_events or []
    hold_from = next((t for t, name in reversed(events) if name == "hold"), None)
    kept = float(log.t[-1] - hold_from) if hold_from is not None and events[-1][1] == "hold" else 0.0
    failed = []
    if (s.get("contacts_outside_berth") or 0) > 0:
        failed.append("contact")
    if s.get("berth_impact_speed_mps") is not None and s["berth_impact_speed_mps"] > IMPACT_MAX_MPS:
        failed.append("impact")
    if s.get("hold_slide_m") is not None and s["hold_slide_m"] > SLIDE_MAX_M:
        failed.append("slide")
    if kept < HOLD_KEPT_S - 0.5:
        failed.append("hold")
    keys = ("contacts_outside_berth", "berth_impact_speed_mps", "hold_slide_m", "hold_missing_force_n")
    return {**{k: s.get(k) for k in keys}, "hold_kept_s": kept, "failed": ",".join(failed)}


# --- the campaign ----------------------------------------------------------------------------------

COLUMNS = {"key": "VARCHAR PRIMARY KEY", "wind_mps": "DOUBLE", "wind_from_deg": "DOUBLE", "seed": "INTEGER",
           "status": "VARCHAR", "error": "VARCHAR", "failed": "VARCHAR", "contacts_outside_berth": "INTEGER",
           "berth_impact_speed_mps": "DOUBLE", "hold_slide_m": "DOUBLE", "hold_missing_force_n": "DOUBLE",
           "hold_kept_s": "DOUBLE", "elapsed_s": "DOUBLE"}  # fmt: skip


def run_envelope(
    grid: EnvelopeGrid, out_dir: Path, workers: int = 2, scheduler: str | None = None, progress=None
) -> dict:
    """Fly the grid's missing runs on Dask, store each as it arrives; the envelope (`summarize`)."""
    from distributed import as_completed

    from analytics.ingest import connect, run_sql
    from dock.sweep import cluster_client

    grid.validate()
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "plans").mkdir(exist_ok=True)
    con = connect(out_dir / "envelope.duckdb")
    try:
        run_sql(
            con,
            "CREATE TABLE IF NOT EXISTS envelope_runs ("
            + ", ".join(f"{k} {v}" for k, v in COLUMNS.items())
            + ")",
        )
        done = {r[0] for r in run_sql(con, "SELECT key FROM envelope_runs WHERE status = 'ok'", [])}
        tasks = grid.tasks()
        todo = [t for t in tasks if t.key not in done]
        if todo:
            with cluster_client(scheduler, workers) as (client, _):
                plans = {t.plan_key: t for t in todo}
                planned = {k: client.submit(make_plan, t, str(out_dir / "plans"), key=f"plan-{k}", pure=False)
                           for k, t in plans.items()}  # fmt: skip
                futures = {
                    client.submit(run_task, t, planned[t.plan_key], key=f"run-{t.key}", pure=False): t
                    for t in todo
                }
                for n, fut in enumerate(as_completed(futures), start=1):
                    try:
                        row = fut.result()
                    except Exception as exc:  # noqa: BLE001 - its plan failed: the run fails
                        t = futures[fut]
                        row = {"key": t.key, "wind_mps": t.wind_mps, "wind_from_deg": t.wind_from_deg, "seed": t.seed,
                               "status": "failed", "error": f"{type(exc).__name__}: {exc}"[:300], "failed": "plan"}  # fmt: skip
                    _store(con, row)
                    if progress:
                        progress(n, len(futures))
        keys = [t.key for t in tasks]
        rows = run_sql(con, f"SELECT {', '.join(COLUMNS)} FROM envelope_runs", [])
        rows = [dict(zip(COLUMNS, r)) for r in rows if r[0] in set(keys)]
    finally:
        con.close()
    return summarize(grid, rows, ran=len(todo))


def _store(con, row: dict) -> None:
    from analytics.ingest import run_sql

    values = [row.get(k) for k in COLUMNS]
    run_sql(con, "DELETE FROM envelope_runs WHERE key = ?", [row["key"]])
    run_sql(con, f"INSERT INTO envelope_runs VALUES ({', '.join('?' for _ in COLUMNS)})", values)


def summarize(grid: EnvelopeGrid, rows: list[dict], ran: int = 0) -> dict:
    """{"directions": [{"wind_from_deg", "max_wind_mps", "max_wind_reason"?, "cells": [...]}], ...}."""
    out = []
    for d in sorted({r["wind_from_deg"] for r in rows}):
        cells = []
        for w in sorted(grid.wind_mps):
            runs = [r for r in rows if r["wind_from_deg"] == d and r["wind_mps"] == w]
            failed: dict = {}
            for r in runs:
                for c in (
                    [r["failed"] or "run"]
                    if r["status"] != "ok"
                    else [c for c in (r["failed"] or "").split(",") if c]
                ):
                    failed[c] = failed.get(c, 0) + 1
            ok = sum(1 for r in runs if r["status"] == "ok" and not r["failed"])
            cells.append({"wind_mps": w, "runs": len(runs), "ok_runs": ok, "failed": failed})
        entry = {"wind_from_deg": d, "max_wind_mps": None, "cells": cells}
        for cell in cells:
            if cell["ok_runs"] < cell["runs"] or not cell["runs"]:
                if entry["max_wind_mps"] is None:
                    why = ", ".join(f"{k} ({n} of {cell['runs']} runs)" for k, n in cell["failed"].items())
                    entry["max_wind_reason"] = f"fails at {cell['wind_mps']:g} m/s: {why}"
                break
            entry["max_wind_mps"] = cell["wind_mps"]
        out.append(entry)
    from planner_service import DEFAULT_MAP
    from sim.vessel import load_vessel

    spec = {k: v for k, v in asdict(grid).items() if k != "vessel_toml"}
    vessel_sha = grid.identity()["vessel_sha256"] or load_vessel().sha256
    return {"format": ENVELOPE_FORMAT, **spec, **grid.identity(), "vessel_sha256": vessel_sha,
            "map_sha256": sha256_bytes(DEFAULT_MAP.read_bytes()), "runs": len(rows), "ran_now": ran,
            "directions": out}  # fmt: skip


def envelope_figure(summary: dict, path: Path) -> Path:
    """DIR/envelope.png: direction around (where the wind comes from, north up, clockwise), speed
    out; the safe region shaded, every failing cell marked by the criterion that failed most."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig = plt.figure(figsize=(6.5, 6.5))
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)
    dirs = summary["directions"]
    theta = np.radians([d["wind_from_deg"] for d in dirs])
    safe = np.array([d["max_wind_mps"] if d["max_wind_mps"] is not None else 0.0 for d in dirs])
    if len(dirs) > 1:
        ax.fill(np.r_[theta, theta[:1]], np.r_[safe, safe[:1]], color="tab:green", alpha=0.3, label="safe")
    else:
        ax.bar(theta, safe, width=0.3, color="tab:green", alpha=0.3, label="safe")
    markers = {"contact": ("x", "tab:red"), "impact": ("v", "tab:orange"), "slide": ("s", "tab:purple"),
               "hold": ("o", "tab:blue"), "plan": ("*", "black"), "run": ("*", "black")}  # fmt: skip
    shown = set()
    for d in dirs:
        for cell in d["cells"]:
            if cell["failed"]:
                worst = max(cell["failed"], key=cell["failed"].get)
                m, c = markers.get(worst, ("*", "black"))
                ax.scatter(np.radians(d["wind_from_deg"]), cell["wind_mps"], marker=m, color=c,
                           label=None if worst in shown else f"fails: {worst}")  # fmt: skip
                shown.add(worst)
    ax.set_rlim(0, max(max(summary["wind_mps"]), 1.0) * 1.05)
    ax.set_title(
        f"operating envelope {summary['from_berth']} -> {summary['to_berth']}\nwind speed [m/s] by the direction it comes from"
    )
    ax.legend(loc="lower left", bbox_to_anchor=(-0.1, -0.12), fontsize=8)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


# --- the command -------------------------------------------------------------------------------------


def envelope_command(
    from_berth: str = typer.Option(
        ..., "--from-berth", help="The berth the crossing leaves (a berth id of the map)."
    ),
    to_berth: str = typer.Option(..., "--to-berth", help="The berth it goes to."),
    vessel: Path = typer.Option(None, "--vessel", help="Vessel TOML or bundled name (default: milliampere)."),
    wind: str = typer.Option(
        "0,4,6,8,10,12", "--wind", help="Mean wind speeds \\[m/s], comma-separated (with gusts)."
    ),
    wind_from: str = typer.Option(
        "0,45,90,135,180,225,270,315", "--wind-from", help="Directions the wind comes from \\[deg]."
    ),
    current: str = typer.Option(
        None, "--current", help="One current for every run: SPEED@TO_DEG \\[m/s, deg]."
    ),
    seeds: int = typer.Option(3, "--seeds", help="Seeds (gusts, sensor noise) per cell: 0..N-1."),
    out: Path = typer.Option(
        ..., "--out", help="Folder: envelope.duckdb, envelope.json, envelope.png, plans/."
    ),
    workers: int = typer.Option(2, "--workers", help="Worker processes of the local Dask cluster."),
    scheduler: str = typer.Option(
        None, "--scheduler", help="A running Dask scheduler, e.g. tcp://10.0.0.5:8786."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """A crossing's operating envelope: every wind speed x direction x seed flown in closed loop on Dask
    (planned for its mean wind), and per direction the highest wind at which every run keeps off the
    land, berths at <= 0.1 m/s, slides <= 0.2 m and holds for 60 s. Re-running does only what is missing.

    Example: dock envelope --from-berth ravnkloa --to-berth canal-north --wind 0,6,10 --wind-from 0,90,180,270 --seeds 2 --out env
    """
    from dock.sweep import parse_numbers, vessel_text
    from planner_service import DEFAULT_MAP
    from planner_service.berths import find_berth
    from planner_service.maps import load_map
    from sim.errors import output_path
    from sim.jsonout import dumps

    harbour = load_map(DEFAULT_MAP)
    find_berth(harbour, from_berth, "--from-berth"), find_berth(harbour, to_berth, "--to-berth")
    if current is not None:
        from sim.environment import parse_current

        parse_current(current)
    grid = EnvelopeGrid(from_berth, to_berth, parse_numbers(wind, "--wind"), parse_numbers(wind_from, "--wind-from"),
                        seeds, current or "", vessel_text(vessel))  # fmt: skip
    grid.validate()
    out = output_path(out, "--out", "folder")
    from rich.progress import Progress

    with Progress(transient=True, console=_console(stderr=True)) as bar:
        job = bar.add_task("envelope", total=len(grid.tasks()))
        summary = run_envelope(
            grid, out, workers, scheduler, lambda n, total: bar.update(job, completed=n, total=total)
        )
    (out / "envelope.json").write_text(dumps(summary) + "\n")
    envelope_figure(summary, out / "envelope.png")
    if as_json:
        typer.echo(dumps(summary))
        return
    _console().print(envelope_table(summary))
    typer.echo(f"written: {out / 'envelope.json'}, {out / 'envelope.png'}")


def _console(stderr: bool = False):
    from rich.console import Console

    return Console(stderr=stderr, width=None if typer.get_text_stream("stdout").isatty() else 200)


def envelope_table(summary: dict):
    from rich.table import Table

    t = Table(
        title=f"operating envelope {summary['from_berth']} -> {summary['to_berth']} ({summary['runs']} runs)"
    )
    t.add_column("wind from [deg]", justify="right")
    t.add_column("safe up to [m/s]", justify="right")
    for w in summary["wind_mps"]:
        t.add_column(f"{w:g} m/s: ok / runs", justify="right")
    for d in summary["directions"]:
        cells = [
            f"{c['ok_runs']}/{c['runs']}" + (f" ({', '.join(c['failed'])})" if c["failed"] else "")
            for c in d["cells"]
        ]
        top = "none" if d["max_wind_mps"] is None else f"{d['max_wind_mps']:g}"
        t.add_row(f"{d['wind_from_deg']:g}", top, *cells)
    return t
