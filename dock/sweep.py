"""`dock sweep`: Monte-Carlo robustness campaigns on Dask, from a laptop to a cluster.

A sweep is a grid: scenarios x methods x wind speed x wind direction x current speed x current
direction x seeds. Each plan is made once per (scenario, method, forecast) and shared by every run
that flies it; each condition x seed is one simulation task whose metrics are computed in the task
(analytics.pipeline.analyze_simulated: the signals a log of the run would carry, not re-read).

Resumable: every task is keyed by the SHA-256 of its inputs (the plan's key, the condition, the
seed, the tool version); the results go to DIR/sweep.duckdb as they arrive, and a re-run does only
the keys it lacks. A task that raises is stored as failed with its error and the sweep goes on;
Dask retries the tasks of a worker that dies. Runs on a LocalCluster by default, or on any running
Dask scheduler (`--scheduler tcp://HOST:8786`), e.g. one that dask-jobqueue started on Slurm.

The sweep lives in the top-level app: it plans (planner_service), flies (sim, dock.pipeline) and
analyses (analytics), which only the app may all import (docs/design.md §2).
"""

from __future__ import annotations

import datetime as dt
import functools
import json
import math
import sys
import time
import traceback
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path

import typer

from analytics.tables import METRIC_KEYS
from sim.errors import InputError
from sim.jsonout import dumps
from sim.provenance import provenance_record, sha256_bytes

DB_NAME = "sweep.duckdb"
LOG_MODES = ("none", "failures", "all")
FEEDFORWARDS = ("full", "thesis")
METHODS = ("ocp", "trf", "app", "mpc")
METRICS = METRIC_KEYS  # every metric of analyze, one column each
MAX_TASKS = 100_000  # a grid larger than this is refused (a typo in a list, not a campaign)
SCHEDULER_TIMEOUT_S = 10.0


# --- the grid ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepGrid:
    """The inputs of a sweep: every combination of these is flown `seeds` times."""

    scenarios: tuple[str, ...] = ("s1",)
    methods: tuple[str, ...] = ("ocp",)
    wind_mps: tuple[float, ...] = (0.0,)
    wind_from_deg: tuple[float, ...] = (0.0,)
    current_mps: tuple[float, ...] = (0.0,)
    current_towards_deg: tuple[float, ...] = (0.0,)
    seeds: int = 1
    feedforward: str = "full"
    forecast_aware: bool = False  # plan each condition for its own mean wind and current
    vessel_toml: str = ""  # the vessel file planned for and flown ("" = the bundled vessel)

    def validate(self) -> None:
        from planner_service import SCENARIOS_DIR

        for name, values in asdict(self).items():
            if isinstance(values, tuple) and not values:
                raise InputError(f"--{name.replace('_', '-')}: empty list")
        for s in self.scenarios:
            if (
                not (SCENARIOS_DIR / f"{s}.toml").is_file()
                or not s.replace("-", "").replace("_", "").isalnum()
            ):
                known = ", ".join(sorted(p.stem for p in SCENARIOS_DIR.glob("*.toml")))
                raise InputError(f"--scenarios: unknown scenario {s!r} (bundled: {known})")
        for m in self.methods:
            if m not in METHODS:
                raise InputError(f"--methods: unknown method {m!r} (one of {', '.join(METHODS)})")
        for flag, values, top in (("--wind", self.wind_mps, 30.0), ("--current", self.current_mps, 3.0)):
            for v in values:
                if not (math.isfinite(v) and 0.0 <= v <= top):
                    raise InputError(f"{flag} {v:g}: speeds must be in [0, {top:g}] m/s")
        for flag, values in (
            ("--wind-from", self.wind_from_deg),
            ("--current-towards", self.current_towards_deg),
        ):
            for v in values:
                if not math.isfinite(v):
                    raise InputError(f"{flag} {v}: directions must be finite degrees")
        if not 1 <= self.seeds <= 10_000:
            raise InputError(f"--seeds {self.seeds}: must be in [1, 10000]")
        if self.feedforward not in FEEDFORWARDS:
            raise InputError(f"--feedforward {self.feedforward!r}: must be one of {', '.join(FEEDFORWARDS)}")
        if self.forecast_aware and "mpc" in self.methods:
            raise InputError("--forecast-aware plans for the wind; the MPC plans as it goes (leave out mpc)")
        n = len(self.scenarios) * len(self.methods) * len(set(self.conditions())) * self.seeds  # before building them
        if n > MAX_TASKS:
            raise InputError(f"the grid has {n:,} runs, more than {MAX_TASKS:,}")

    def conditions(self) -> list[Condition]:
        return [
            Condition(w, wf % 360.0, c, ct % 360.0)
            for w in self.wind_mps
            for wf in self.wind_from_deg
            for c in self.current_mps
            for ct in self.current_towards_deg
        ]

    def tasks(self) -> list[Task]:
        out = []
        for sc in self.scenarios:
            for m in self.methods:
                for cond in dict.fromkeys(self.conditions()):  # calm directions collapse
                    plan = PlanKey(sc, m, cond if self.forecast_aware else Condition(), self.vessel_toml)
                    out += [Task(plan, cond, seed, self.feedforward) for seed in range(self.seeds)]
        return list(dict.fromkeys(out))


@dataclass(frozen=True)
class Condition:
    """Weather of one run: mean wind (with gusts) and a constant current."""

    wind_mps: float = 0.0
    wind_from_deg: float = 0.0
    current_mps: float = 0.0
    current_towards_deg: float = 0.0

    def __post_init__(self):  # a calm wind or current has no direction: one condition, not four
        if self.wind_mps == 0.0:
            object.__setattr__(self, "wind_from_deg", 0.0)
        if self.current_mps == 0.0:
            object.__setattr__(self, "current_towards_deg", 0.0)

    @property
    def wind(self) -> str:
        return f"{self.wind_mps:g}@{self.wind_from_deg:g}"

    @property
    def current(self) -> str:
        return f"{self.current_mps:g}@{self.current_towards_deg:g}"


@dataclass(frozen=True)
class PlanKey:
    """One plan shared by the runs that fly it: a scenario, a method and the weather it is made for."""

    scenario: str
    method: str
    forecast: Condition = Condition()
    vessel_toml: str = ""  # "" = the bundled vessel (and the keys of sweeps made before vessels)

    @property
    def key(self) -> str:
        identity = {"scenario": self.scenario, "method": self.method, "forecast": asdict(self.forecast)}
        if self.vessel_toml:
            identity["vessel_sha256"] = sha256_bytes(self.vessel_toml.encode())
        return _digest(identity)

    def vessel(self):
        """The vessel of this plan (None: the bundled one)."""
        from sim.vessel import parse_vessel

        return parse_vessel(self.vessel_toml, "--vessel") if self.vessel_toml else None

    @property
    def file_name(self) -> str:
        return f"{self.scenario}-{self.method}-{self.key[:12]}.traj.json"


@dataclass(frozen=True)
class Task:
    plan: PlanKey
    condition: Condition
    seed: int
    feedforward: str = "full"

    @property
    def key(self) -> str:
        """The SHA-256 of everything the run's result depends on (and the tool version)."""
        import sim

        return _digest(
            {
                "plan": self.plan.key,
                "condition": asdict(self.condition),
                "seed": self.seed,
                "feedforward": self.feedforward,
                "tool_version": sim.__version__,
            }
        )

    def inputs(self) -> dict:
        return {
            "key": self.key,
            "scenario": self.plan.scenario,
            "method": self.plan.method,
            "forecast_aware": self.plan.forecast != Condition(),
            **asdict(self.condition),
            "seed": self.seed,
            "feedforward": self.feedforward,
        }


def _digest(doc: dict) -> str:
    return sha256_bytes(json.dumps(doc, sort_keys=True).encode())


# --- the work of one task (runs in a Dask worker) ------------------------------------------------


def vessel_text(path: Path | None) -> str:
    """The vessel file's text, checked (exit 2 naming the key), to travel with the tasks."""
    if path is None:
        return ""
    from sim.errors import read_text
    from sim.vessel import load_vessel, vessel_path

    load_vessel(path)
    return read_text(vessel_path(path), "vessel file")  # a file, or a bundled vessel's name


def make_plan(plan: PlanKey, plans_dir: str) -> str:
    """Plan once and write the trajectory file (reused when it is already there); returns its path,
    or "" for the MPC (which plans as it goes). Raises when the plan is not safe to fly."""
    from dock.pipeline import plan_scenario
    from planner_service import SCENARIOS_DIR
    from planner_service.trajectory import write_trajectory
    from sim.environment import parse_forecast

    if plan.method == "mpc":
        return ""
    path = Path(plans_dir) / plan.file_name
    stamp = path.with_name(
        path.name + ".sha256"
    )  # written with the plan: a cached file is reused only intact
    if path.is_file() and stamp.is_file() and stamp.read_text().strip() == sha256_bytes(path.read_bytes()):
        return str(path)
    f = plan.forecast
    forecast = parse_forecast(f.wind if f.wind_mps else None, f.current if f.current_mps else None)
    planned = plan_scenario(
        SCENARIOS_DIR / f"{plan.scenario}.toml", plan.method, forecast, vessel=plan.vessel()
    )
    if not planned.result.ok:
        raise RuntimeError(f"plan {plan.scenario}/{plan.method} failed: {planned.result.reason}")
    write_trajectory(planned.trajectory, path)
    stamp.write_text(sha256_bytes(path.read_bytes()) + "\n")
    return str(path)


def run_task(task: Task, plan_path: str, out_dir: str, logs: str = "failures", fail: bool = False) -> dict:
    """Fly one run and compute its metrics in the task; never raises (a failure is a result).
    `fail` forces a failure (for the tests of the failure path)."""
    import socket

    from analytics.analyze import Window
    from analytics.pipeline import analyze_simulated
    from planner_service import SCENARIOS_DIR
    from planner_service.scenarios import load_scenario

    started = time.perf_counter()
    row = {
        **task.inputs(),
        "status": "ok",
        "error": "",
        "log": "",
        "plan_file": plan_path,
        "worker": socket.gethostname(),
        **dict.fromkeys(METRICS),
    }
    try:
        if fail:
            raise RuntimeError("forced failure (--fail-every, a test of the failure path)")
        flight, record, harbour = _fly(task, plan_path)
        sc = load_scenario(SCENARIOS_DIR / f"{task.plan.scenario}.toml")
        analysis = analyze_simulated(
            flight.log,
            harbour,
            Window(start=0.0, end_at_arrival=True),
            labels={"scenario": sc.name, "method": task.plan.method},
        )
        row.update({k: analysis.metrics.get(k) for k in METRICS})
        row["duration_s"] = float(flight.log.t[-1] - flight.log.t[0])
        if logs == "all" or (
            logs == "failures" and (row["contacts"] or 0) + (row["vessel_contacts"] or 0) > 0
        ):
            row["log"] = _write_log(flight, record, task, out_dir)
    except Exception as exc:  # noqa: BLE001 - the task's error is its result; the sweep goes on
        row.update(
            status="failed",
            error=f"{type(exc).__name__}: {' '.join(str(exc).split())}",
            traceback=traceback.format_exc(limit=4),
        )
    row["elapsed_s"] = time.perf_counter() - started
    return row


def sim_config(task: Task):
    """The run's closed-loop settings: those `dock simulate --wind --current --seed --feedforward`
    makes, so the command in the report reproduces the run exactly."""
    from sim.environment import CurrentConfig, WindConfig, parse_current, parse_wind
    from sim.loop import SimConfig

    c = task.condition
    return SimConfig(
        seed=task.seed,
        feedforward=task.feedforward,
        wind=parse_wind(c.wind) if c.wind_mps else WindConfig(),
        current=parse_current(c.current) if c.current_mps else CurrentConfig(),
    )


def _fly(task: Task, plan_path: str):
    from dock.pipeline import FlightOptions, fly_checked, fly_mpc
    from planner_service import SCENARIOS_DIR
    from planner_service.scenarios import load_checked, load_scenario

    cfg = sim_config(task)
    if task.plan.method == "mpc":
        flight, record = fly_mpc(SCENARIOS_DIR / f"{task.plan.scenario}.toml", cfg, vessel=task.plan.vessel())
        return flight, record, load_checked(SCENARIOS_DIR / f"{task.plan.scenario}.toml")[1]
    plan = _checked_plan(plan_path, task.plan.vessel_toml)
    truth = load_scenario(
        SCENARIOS_DIR / f"{task.plan.scenario}.toml"
    ).true_traffic_path  # a traffic scenario's
    flight, record = fly_checked(plan, cfg, flight=FlightOptions(traffic_file=truth))
    return flight, record, plan.harbour


@functools.lru_cache(maxsize=64)
def _checked_plan(plan_path: str, vessel_toml: str = ""):
    """A plan read and re-verified once per worker process, then flown by every task that shares it."""
    from planner_service.checked import check_trajectory_file
    from sim.vessel import parse_vessel

    vessel = parse_vessel(vessel_toml, "--vessel") if vessel_toml else None
    return check_trajectory_file(Path(plan_path), vessel=vessel, strict_vessel=True)


def _write_log(flight, record: dict, task: Task, out_dir: str) -> str:
    from dock.pipeline import write_log

    path = Path(out_dir) / "logs" / f"{task.plan.scenario}-{task.plan.method}-{task.key[:12]}.mcap"
    path.parent.mkdir(parents=True, exist_ok=True)
    record = {**record, "tool": "dock sweep", "sweep_task": task.key}
    write_log(flight, path, record, mode="mpc" if task.plan.method == "mpc" else f"{task.plan.method}-tp")
    return str(path)


# --- results -------------------------------------------------------------------------------------

COLUMNS = {
    "key": "VARCHAR PRIMARY KEY",
    "scenario": "VARCHAR",
    "method": "VARCHAR",
    "forecast_aware": "BOOLEAN",
    "wind_mps": "DOUBLE",
    "wind_from_deg": "DOUBLE",
    "current_mps": "DOUBLE",
    "current_towards_deg": "DOUBLE",
    "seed": "INTEGER",
    "feedforward": "VARCHAR",
    "status": "VARCHAR",
    "error": "VARCHAR",
    **dict.fromkeys(METRICS, "DOUBLE"),
    "duration_s": "DOUBLE",
    "elapsed_s": "DOUBLE",
    "log": "VARCHAR",
    "plan_file": "VARCHAR",
    "worker": "VARCHAR",
    "finished_utc": "VARCHAR",
}


def grid_spec(grid: SweepGrid) -> dict:
    """The grid as stored: its vessel by the file's SHA-256 (absent for the bundled vessel, as in
    sweeps made before vessel files)."""
    spec = asdict(grid)
    vessel = spec.pop("vessel_toml")
    if vessel:
        spec["vessel_sha256"] = sha256_bytes(vessel.encode())
    return spec


def open_results(out_dir: Path, grid: SweepGrid, resume: bool):
    """DIR/sweep.duckdb with its `sweep_runs` table; a database made for another grid is refused
    unless `resume` (its rows are kept, the new grid's missing tasks added)."""
    from analytics.ingest import connect, run_sql
    from analytics.sql import ident

    con = connect(out_dir / DB_NAME)
    cols = ", ".join(f"{name} {kind}" for name, kind in COLUMNS.items())
    run_sql(con, f"CREATE TABLE IF NOT EXISTS sweep_runs ({cols})")
    for name, kind in COLUMNS.items():  # a sweep made before a metric existed gains its column
        if "PRIMARY" not in kind:
            run_sql(con, f"ALTER TABLE sweep_runs ADD COLUMN IF NOT EXISTS {ident(name)} {kind}")
    run_sql(
        con, "CREATE TABLE IF NOT EXISTS sweep_meta (grid VARCHAR, grid_sha256 VARCHAR, provenance VARCHAR)"
    )
    spec = json.dumps(grid_spec(grid), sort_keys=True)
    digest = sha256_bytes(spec.encode())
    have = run_sql(con, "SELECT grid_sha256 FROM sweep_meta")
    if have and digest not in {r[0] for r in have} and not resume:
        con.close()
        raise InputError(
            f"{out_dir}: holds the results of another sweep (a different grid); pass --resume to "
            "add this grid's runs to it, or choose another --out"
        )
    if digest not in {r[0] for r in have}:
        prov = provenance_record("dock sweep", parameters={"grid": grid_spec(grid)})
        run_sql(con, "INSERT INTO sweep_meta VALUES (?, ?, ?)", [spec, digest, json.dumps(prov)])
    return con


def store_row(con, row: dict) -> None:
    from analytics.ingest import run_sql

    row = {**row, "finished_utc": dt.datetime.now(dt.UTC).isoformat(timespec="seconds")}
    names = list(COLUMNS)
    run_sql(
        con,
        f"INSERT OR REPLACE INTO sweep_runs ({', '.join(names)}) VALUES ({', '.join('?' * len(names))})",
        [row.get(n) for n in names],
    )


def first_error(result) -> str:
    """The error of the first failed run of this invocation (or of the database's, when none ran now)."""
    failed = [r for r in result.rows if r.get("status") != "ok"]
    return failed[0].get("error", "") if failed else "stored in sweep.duckdb"


def done_keys(con, retry_failed: bool = False) -> set[str]:
    """Tasks already stored (only the ok ones with `retry_failed`: the failed run again)."""
    from analytics.ingest import run_sql

    sql = "SELECT key FROM sweep_runs" + (" WHERE status = 'ok'" if retry_failed else "")
    return {r[0] for r in run_sql(con, sql)}


# --- the campaign ----------------------------------------------------------------------------------


@dataclass
class SweepResult:
    out_dir: Path
    total: int  # tasks in the grid
    new: int  # tasks run now (the others were in the database)
    failed: int  # failed tasks now in the database
    dashboard: str = ""
    report: Path | None = None
    rows: list[dict] = field(default_factory=list)  # this run's rows


def _scheduler_client(Client, scheduler: str):
    """A client on a running scheduler within SCHEDULER_TIMEOUT_S of wall clock, whatever the peer
    does (a peer that accepts and never answers held Dask's own timeout past 60 s; one that answers
    with HTTP raised its own errors): else an InputError naming the address."""
    import queue
    import threading

    answer: queue.Queue = queue.Queue()

    def attempt() -> None:
        try:
            answer.put(Client(scheduler, timeout=f"{SCHEDULER_TIMEOUT_S:g}s"))
        except Exception as exc:  # noqa: BLE001 - whatever the peer made Dask raise, it is not a scheduler
            answer.put(exc)

    # a daemon thread: one stuck on a silent peer does not hold the process at exit
    threading.Thread(target=attempt, name="dock-scheduler", daemon=True).start()
    try:
        got = answer.get(timeout=SCHEDULER_TIMEOUT_S + 2.0)
    except queue.Empty:
        got = None
    if got is not None and not isinstance(got, Exception):
        return got
    why = "no answer" if got is None else f"{type(got).__name__}: {' '.join(str(got).split())[:120]}"
    raise InputError(
        f"--scheduler {scheduler}: no Dask scheduler answered within {SCHEDULER_TIMEOUT_S:g} s ({why})"
    )


def connect_cluster(scheduler: str | None, workers: int):
    """A Dask client: on the scheduler at `scheduler` (InputError within 10 s if none answers),
    else on a LocalCluster of `workers` single-threaded processes bound to 127.0.0.1."""
    from distributed import Client, LocalCluster

    if scheduler:
        return _scheduler_client(Client, scheduler), None
    if not 1 <= workers <= 256:
        raise InputError(f"--workers {workers}: must be in [1, 256]")
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address="127.0.0.1:0",
        memory_limit=0,
        silence_logs=50,
    )
    return Client(cluster), cluster


@contextmanager
def cluster_client(scheduler: str | None, workers: int):
    """connect_cluster's (client, local cluster or None), closed when the block ends."""
    client, cluster = connect_cluster(scheduler, workers)
    try:
        yield client, cluster
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def dashboard_of(client, local: bool) -> str:
    """The scheduler's dashboard address, or "" when there is none: a local one serves its pages
    only with bokeh installed (`pip install bokeh`); a remote scheduler's is its own business."""
    import importlib.util

    if "dashboard" not in (client.scheduler_info().get("services") or {}):
        return ""
    if local and importlib.util.find_spec("bokeh") is None:
        return ""
    return client.dashboard_link or ""


def run_sweep(
    grid: SweepGrid,
    out_dir: Path,
    *,
    workers: int = 2,
    scheduler: str | None = None,
    logs: str = "failures",
    resume: bool = False,
    fail_every: int = 0,
    progress: Callable[[int, int], None] | None = None,
    on_client: Callable[[object], None] | None = None,
    retry_failed: bool = False,
) -> SweepResult:
    """Run the grid's missing tasks on Dask, store each result as it arrives, write the report.
    `fail_every` K > 0 forces every K-th new task to fail (tests of the failure path)."""
    from distributed import as_completed

    grid.validate()
    if logs not in LOG_MODES:
        raise InputError(f"--logs {logs!r}: must be one of {', '.join(LOG_MODES)}")
    if not 0 <= fail_every <= 10**6:
        raise InputError(f"--fail-every {fail_every}: must be >= 0")
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "plans").mkdir(exist_ok=True)
    con = open_results(out_dir, grid, resume)
    try:
        tasks = grid.tasks()
        done = done_keys(con, retry_failed)
        todo = [t for t in tasks if t.key not in done]
        result = SweepResult(out_dir, len(tasks), len(todo), 0)
        if todo:
            with cluster_client(scheduler, workers) as (client, cluster):
                result.dashboard = dashboard_of(client, local=cluster is not None)
                if on_client:
                    on_client(client)
                plans = {
                    p: client.submit(make_plan, p, str(out_dir / "plans"), key=f"plan-{p.key}", pure=False)
                    for p in dict.fromkeys(t.plan for t in todo)
                }
                futures = [
                    client.submit(
                        run_task,
                        t,
                        plans[t.plan],
                        str(out_dir),
                        logs,
                        bool(fail_every and (k + 1) % fail_every == 0),
                        key=f"run-{t.key}",
                        pure=False,
                    )
                    for k, t in enumerate(todo)
                ]
                by_future = dict(zip(futures, todo))
                for n, fut in enumerate(as_completed(futures), start=1):
                    try:
                        row = fut.result()
                    except Exception as exc:  # noqa: BLE001 - its plan failed: every run of it fails
                        row = {
                            **by_future[fut].inputs(),
                            "status": "failed",
                            **dict.fromkeys(METRICS),
                            "error": f"{type(exc).__name__}: {' '.join(str(exc).split())}",
                        }
                    store_row(con, row)
                    result.rows.append(row)
                    if progress:
                        progress(n, len(futures))
        from analytics.ingest import run_sql

        result.failed = run_sql(con, "SELECT count(*) FROM sweep_runs WHERE status <> 'ok'")[0][0]
        export_parquet(con, out_dir / "sweep_runs.parquet")
        result.report = write_report(con, out_dir)
    finally:
        con.close()
    return result


def export_parquet(con, path: Path) -> None:
    from analytics.ingest import run_sql
    from analytics.sql import literal

    tmp = path.with_name(path.name + ".tmp")
    run_sql(
        con, f"COPY (SELECT * FROM sweep_runs ORDER BY key) TO {literal(tmp.as_posix())} (FORMAT PARQUET)"
    )
    tmp.replace(path)


# --- the report ------------------------------------------------------------------------------------


def reproduce_command(row: dict) -> str:
    """The `dock simulate` command that flies this run again, bit for bit (same plan, weather, seed)."""
    if row["method"] == "mpc":
        from planner_service import SCENARIOS_DIR

        head = f"dock simulate --method mpc --scenario {SCENARIOS_DIR / (row['scenario'] + '.toml')}"
    else:
        head = f"dock simulate {row['plan_file']}"
    parts = [head, f"-o {row['scenario']}-{row['method']}-seed{row['seed']}.mcap"]
    if row["wind_mps"]:
        parts.append(f"--wind {row['wind_mps']:g}@{row['wind_from_deg']:g}")
    if row["current_mps"]:
        parts.append(f"--current {row['current_mps']:g}@{row['current_towards_deg']:g}")
    parts += [f"--seed {row['seed']}", f"--feedforward {row['feedforward']}"]
    return " ".join(parts)


def write_report(con, out_dir: Path) -> Path:
    """DIR/report.md: contact probability and impact speed by wind speed and direction, E_elec and
    IAE distributions (box plots), the worst runs with the command that reproduces each."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from analytics.ingest import run_sql

    cols = list(COLUMNS)
    rows = [
        dict(zip(cols, r)) for r in run_sql(con, f"SELECT {', '.join(cols)} FROM sweep_runs ORDER BY key")
    ]
    ok = [r for r in rows if r["status"] == "ok"]
    lines = [
        "# dock sweep",
        "",
        f"{len(rows)} runs ({len(ok)} ok, {len(rows) - len(ok)} failed); "
        f"made by dock sweep {provenance_record('dock sweep')['tool_version']} on "
        f"{dt.datetime.now(dt.UTC):%Y-%m-%d %H:%M} UTC. Results: `sweep.duckdb` (table `sweep_runs`) and "
        "`sweep_runs.parquet` beside this file. IAE is integrated from 0 s to arrival (0.5 m, 5 deg), as in "
        "`dock study` (`analyze --window 0:arrival`).",
        "",
        "## Contact with the quay by wind",
        "",
        "| scenario | method | wind [m/s] | from [deg] | runs | contact probability | max impact [m/s] |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    groups: dict[tuple, list[dict]] = {}
    for r in ok:
        groups.setdefault((r["scenario"], r["method"], r["wind_mps"], r["wind_from_deg"]), []).append(r)
    for (sc, me, w, wf), rs in sorted(groups.items()):
        touched = [r for r in rs if (r["contacts"] or 0) > 0]
        impact = max((r["impact_speed_max_mps"] or 0.0 for r in rs), default=0.0)
        lines.append(
            f"| {sc} | {me} | {w:g} | {wf:g} | {len(rs)} | {len(touched) / len(rs):.2f} | {impact:.3f} |"
        )
    figure = out_dir / "distributions.png"
    if ok:
        fig, axes = plt.subplots(1, 2, figsize=(10, 4))
        by_wind = sorted({r["wind_mps"] for r in ok})
        for ax, key, label in ((axes[0], "E_elec_kJ", "E_elec [kJ]"), (axes[1], "IAE", "IAE [s]")):
            data = [[r[key] for r in ok if r["wind_mps"] == w and r[key] is not None] for w in by_wind]
            ax.boxplot(data)
            ax.set_xticks(range(1, len(by_wind) + 1), [f"{w:g}" for w in by_wind])
            ax.set_xlabel("mean wind [m/s]")
            ax.set_ylabel(label)
        fig.tight_layout()
        fig.savefig(figure, dpi=100)
        plt.close(fig)
        lines += ["", "## E_elec and IAE by wind speed", "", f"![E_elec and IAE]({figure.name})"]
    worst = sorted(ok, key=lambda r: (-(r["impact_speed_max_mps"] or 0.0), r["clearance_min_m"] or 0.0))[:5]
    lines += ["", "## The worst runs (highest impact speed, then least clearance)", ""]
    for r in worst:
        lines += [
            f"- {r['scenario']}/{r['method']}, wind {r['wind_mps']:g} m/s from {r['wind_from_deg']:g} deg, "
            f"current {r['current_mps']:g} m/s, seed {r['seed']}: {int(r['contacts'] or 0)} contact(s), "
            f"impact {r['impact_speed_max_mps'] or 0.0:.3f} m/s, clearance {r['clearance_min_m'] or 0.0:.2f} m, "
            f"E_elec {r['E_elec_kJ'] or 0.0:.1f} kJ",
            f"  `{reproduce_command(r)}`",
        ]
    failed = [r for r in rows if r["status"] != "ok"]
    if failed:
        lines += ["", "## Failed runs", ""] + [
            f"- {r['key'][:12]} ({r['scenario']}/{r['method']}, seed {r['seed']}): {r['error']}"
            for r in failed[:20]
        ]
    path = out_dir / "report.md"
    tmp = path.with_name("report.md.tmp")
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(path)
    return path


def parse_numbers(text: str, flag: str) -> tuple[float, ...]:
    """`0,4,8` -> (0.0, 4.0, 8.0); one line saying what is wrong otherwise."""
    parts = [p.strip() for p in (text or "").split(",")]
    if not text or not all(parts):
        raise InputError(f"{flag} {text!r}: give a comma-separated list of numbers, e.g. 0,4,8")
    try:
        return tuple(float(p) for p in parts)
    except ValueError:
        raise InputError(f"{flag} {text!r}: not a list of numbers") from None


def parse_names(text: str, flag: str) -> tuple[str, ...]:
    parts = tuple(p.strip() for p in (text or "").split(","))
    if not text or not all(parts):
        raise InputError(f"{flag} {text!r}: give a comma-separated list, e.g. s1,s3")
    return parts


# --- the command -----------------------------------------------------------------------------------


def sweep_command(
    scenarios: str = typer.Option("s1", "--scenarios", help="Bundled scenarios, comma-separated."),
    methods: str = typer.Option("ocp", "--methods", help=f"Methods, comma-separated ({', '.join(METHODS)})."),
    wind: str = typer.Option("0", "--wind", help="Mean wind speeds in m/s, comma-separated (with gusts)."),
    wind_from: str = typer.Option("0", "--wind-from", help="Directions the wind blows from, in degrees."),
    current: str = typer.Option("0", "--current", help="Current speeds in m/s, comma-separated."),
    current_towards: str = typer.Option(
        "0", "--current-towards", help="Directions the current flows towards, in degrees."
    ),
    seeds: int = typer.Option(1, "--seeds", help="Seeds (gusts, sensor noise) per condition: 0..N-1."),
    feedforward: str = typer.Option("full", "--feedforward", help="DP feed-forward: full or thesis."),
    forecast_aware: bool = typer.Option(
        False, "--forecast-aware", help="Plan each condition for its own wind."
    ),
    out: Path = typer.Option(
        ..., "--out", help="Folder of the results (sweep.duckdb, report.md, plans/, logs/)."
    ),
    workers: int = typer.Option(2, "--workers", help="Worker processes of the local Dask cluster."),
    scheduler: str = typer.Option(
        None, "--scheduler", help="A running Dask scheduler, e.g. tcp://10.0.0.5:8786."
    ),
    logs: str = typer.Option(
        "failures", "--logs", help="MCAP logs to keep: none, failures (runs with contact), all."
    ),
    resume: bool = typer.Option(False, "--resume", help="Add to a folder that holds another grid's sweep."),
    retry_failed: bool = typer.Option(
        False, "--retry-failed", help="Run the failed runs of an earlier sweep again."
    ),
    fail_every: int = typer.Option(
        0, "--fail-every", hidden=True, help="Force every K-th task to fail (tests)."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print a JSON summary."),
    vessel: Path = typer.Option(
        None, "--vessel", help="Vessel TOML or bundled name (milliampere-4az) planned for and flown (default: milliampere)."
    ),
) -> None:
    """Monte-Carlo robustness campaign on Dask: every condition x seed flown in closed loop, metrics
    in the task, results in DIR/sweep.duckdb, DIR/sweep_runs.parquet and DIR/report.md.

    Examples:
      dock sweep --scenarios s1 --wind 0,4 --seeds 2 --out sweep-s1
      dock sweep --scenarios s1,s3 --methods ocp,app --wind 0,4,8 --wind-from 0,90,180,270 --current 0,0.3 --current-towards 90 --seeds 5 --out campaign
      dock sweep --scenarios s3 --wind 6 --wind-from 315 --seeds 20 --forecast-aware --scheduler tcp://127.0.0.1:8786 --out s3-wind

    Re-running the same command does only the runs that are missing. A run that fails is stored with its error; the others go on (exit 0; the summary counts the failures).
    """
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    grid = SweepGrid(
        parse_names(scenarios, "--scenarios"),
        parse_names(methods, "--methods"),
        parse_numbers(wind, "--wind"),
        parse_numbers(wind_from, "--wind-from"),
        parse_numbers(current, "--current"),
        parse_numbers(current_towards, "--current-towards"),
        seeds,
        feedforward,
        forecast_aware,
        vessel_text(vessel),
    )
    from sim.errors import output_path

    out = output_path(out, "--out", kind="folder")  # before any work: '' , a file, an unwritable parent
    err = Console(stderr=True)
    with Progress(
        TextColumn("sweep"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=err,
        transient=True,
        disable=not sys.stderr.isatty(),
    ) as bar:
        task = bar.add_task("runs", total=None)
        result = run_sweep(
            grid,
            out,
            workers=workers,
            scheduler=scheduler,
            logs=logs,
            resume=resume,
            fail_every=fail_every,
            retry_failed=retry_failed,
            progress=lambda n, total: bar.update(task, completed=n, total=total),
            on_client=lambda c: (
                err.print(f"Dask dashboard: {dashboard_of(c, local=not scheduler)}")
                if dashboard_of(c, local=not scheduler)
                else None
            ),
        )
    summary = {
        "out": str(out),
        "runs": result.total,
        "new": result.new,
        "failed": result.failed,
        "report": str(result.report),
        "dashboard": result.dashboard,
    }
    if as_json:
        typer.echo(dumps(summary))
    else:
        typer.echo(
            f"sweep: {result.total} runs, {result.new} run now ({result.total - result.new} already done), "
            f"{result.failed} failed; report {result.report}"
        )
    if result.total and result.failed == result.total:
        typer.echo(
            f"dock sweep: every run failed (first: {first_error(result)}); see {result.report}", err=True
        )
        raise typer.Exit(3)
