"""The analytics pipeline as one library call: a log in, its run and metrics stored, the analysis out.

`analyze_log` is what `analyze`, `dock view`, `dock demo` and `dock study` call, and what tests
call without a CLI. It owns two rules so they exist once:

- the map: the caller's, else the bundled map when the log's frame is the bundled map's frame,
  else none (DNO and clearance are then unavailable, with the reason);
- atomicity: the run and its metrics are stored in one transaction, or neither is.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from analytics.analyze import RunAnalysis, Window, analyze_run, metadata_frame, store_metrics
from analytics.ingest import IngestResult, TopicFilter, completing, connect, ingest, run_sql
from analytics.topicmap import TopicMap, load_topic_map
from planner_service.maps import HarbourMap
from sim.errors import InputError, field_error


@dataclass(frozen=True)
class AnalyzeOptions:
    """What `analyze` can be told; the defaults are the command's."""

    topic_map: TopicMap | None = None  # None: the built-in topic map
    harbour: HarbourMap | None = None  # None: the bundled map if the log's frame matches
    scenario: str = ""  # labels stored with the run (default: from the log's metadata)
    method: str = ""
    nominal_voltage: float | None = None
    window: Window = Window()
    salvage: bool = False
    topics: TopicFilter = TopicFilter()
    export_parquet: Path | None = None  # DIR/<topic>/run_uuid=<uuid>/data.parquet
    export_csv: Path | None = None  # DIR/run_<id>.csv
    # the per-sample series (figures, views, the CSV export); False: the end values only, with each
    # signal loaded when a metric needs it and released after (a long run's memory stays bounded)
    keep_series: bool = True

    def validate(self) -> None:
        if self.nominal_voltage is not None and not (0.0 < self.nominal_voltage < 1000.0):
            raise field_error("nominal_voltage", f"{self.nominal_voltage}: must be in (0, 1000) V")


@dataclass
class LogAnalysis:
    """One analysed log: its ingest, its metrics, the map they were computed against, what was written."""

    log: Path
    db: Path
    ingest: IngestResult
    analysis: RunAnalysis
    harbour: HarbourMap | None
    parquet_files: list[Path] = field(default_factory=list)
    csv_file: Path | None = None

    def to_json(self) -> dict:
        doc = self.analysis.to_json()
        doc["run"].update(new=self.ingest.new, topic_counts=self.ingest.topic_counts, db=str(self.db))
        doc["skipped_topics"] = self.ingest.skipped_topics
        doc["time_anomalies"] = self.ingest.time_anomalies
        return doc


def return_freed_arrays_to_the_os() -> None:
    """With glibc, serve allocations of 64 KiB and up by mmap, so the metrics' freed temporaries
    leave the process at once; glibc's dynamic threshold otherwise climbs to 32 MiB and keeps them
    in its heap (an 80-hour run's peak: 570 -> 511 MB); the trim threshold back at glibc's default
    (a plan earlier in the process raises it: planner.keep_freed_memory). Process-wide: called by
    the analyze command, not by the library. A no-op where there is no glibc."""
    import ctypes

    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(-3, 64 * 1024)  # M_MMAP_THRESHOLD
        libc.mallopt(-1, 128 * 1024)  # M_TRIM_THRESHOLD
    except (OSError, AttributeError):
        pass


def harbour_for_frame(frame: str, harbour: HarbourMap | None = None) -> tuple[HarbourMap | None, str]:
    """The map to measure against and, when there is none, why: `harbour` if given, else the
    bundled map when `frame` is its frame."""
    if harbour is not None:
        return harbour, ""
    from planner_service import DEFAULT_MAP
    from planner_service.maps import load_map

    bundled = load_map(DEFAULT_MAP)
    if frame == bundled.frame:
        return bundled, ""
    return None, f"no --map given and the log's frame {frame!r} is not the bundled map's {bundled.frame!r}"


def analyze_log(
    log: Path,
    db: Path,
    options: AnalyzeOptions = AnalyzeOptions(),
    progress: Callable[[str], None] | None = None,
) -> LogAnalysis:
    """Ingest `log` into the DuckDB file `db` (once per content hash), compute the §5.2 metrics
    and store them with the run; export Parquet/CSV when asked. `progress` gets short status texts."""
    from analytics.export import write_signals_csv
    from analytics.ingest import export_parquet, shrink_buffer_pool
    from sim.vessel import load_vessel

    options.validate()
    say = progress or (lambda _text: None)
    tmap = options.topic_map or load_topic_map()
    con = connect(db)
    try:
        say(f"ingesting {Path(log).name}")
        labels = {"scenario": options.scenario, "method": options.method}
        result = ingest(
            con,
            log,
            salvage=options.salvage,
            labels=labels,
            transaction=False,
            topics=options.topics,
            progress=lambda n: say(f"ingesting {Path(log).name}: {n} messages"),
        )
        with completing(con, result):
            if not result.new and (options.scenario or options.method):
                run_sql(
                    con,
                    "UPDATE runs SET scenario = coalesce(nullif(?, ''), scenario), method = "
                    "coalesce(nullif(?, ''), method) WHERE run_id = ?",
                    [options.scenario, options.method, result.run_id],
                )
            say("computing metrics")
            shrink_buffer_pool(con)
            harbour, reason = harbour_for_frame(metadata_frame(con, result.run_id), options.harbour)
            analysis = analyze_run(
                con,
                result.run_id,
                tmap,
                load_vessel(),
                harbour,
                options.nominal_voltage,
                reason,
                options.window,
                keep_series=options.keep_series or options.export_csv is not None,
            )
            store_metrics(con, analysis, transaction=False)
        parquet = (
            export_parquet(con, result.run_id, options.export_parquet, options.topic_map)
            if options.export_parquet
            else []
        )
    finally:
        con.close()
    csv_file = write_signals_csv(analysis, options.export_csv) if options.export_csv else None
    return LogAnalysis(Path(log), Path(db), result, analysis, harbour, parquet, csv_file)


@dataclass
class ViewsWritten:
    entities: list[str]  # the Rerun entity paths logged
    missing: list[str]  # views without data, with the reason


def is_trajectory_file(path: Path) -> bool:
    """A *.traj.json by content (a JSON object naming its schema_version), whatever its name."""
    if not path.is_file():
        return False
    with open(path, "rb") as fh:
        head = fh.read(4096).lstrip()
    return head.startswith(b"{") and b"schema_version" in head


def record_views(
    file: Path,
    rrd: Path | None = None,
    spawn: bool = False,
    harbour: HarbourMap | None = None,
    db: Path | None = None,
    topic_map: TopicMap | None = None,
) -> ViewsWritten:
    """The thesis GUI views of a trajectory file or a log (analysed into `db`, default a temporary
    database) to an .rrd file and/or a viewer on 127.0.0.1. The map falls back as in `analyze_log`."""
    import tempfile

    from analytics import views
    from sim.vessel import load_vessel

    if not rrd and not spawn:
        raise InputError("give rrd FILE and/or spawn", ("rrd", "spawn"))
    if not file.exists():
        raise InputError(f"{file}: no such file or directory")
    params = load_vessel()
    if is_trajectory_file(file):
        from planner_service.trajectory import read_trajectory

        loaded = read_trajectory(file)
        harbour, _ = harbour_for_frame(loaded.message.frame.name, harbour)
        data = views.from_trajectory(loaded, params, file.name)
    else:
        with tempfile.TemporaryDirectory() as tmp:
            options = AnalyzeOptions(topic_map=topic_map, harbour=harbour)
            result = analyze_log(file, db or Path(tmp) / "view.duckdb", options)
        return record_analysis_views(result, rrd, spawn)
    logged = views.record(data, params, harbour, views.obstacles_for(data, harbour), rrd=rrd, spawn=spawn)
    return ViewsWritten(logged, list(data.missing))


def record_analysis_views(result: LogAnalysis, rrd: Path | None = None, spawn: bool = False) -> ViewsWritten:
    """The views of an analysed log, from its analysis (nothing is read again)."""
    from analytics import views
    from sim.vessel import load_vessel

    params = load_vessel()
    data = views.from_analysis(result.analysis, params, result.log.name)
    harbour = result.harbour
    logged = views.record(data, params, harbour, views.obstacles_for(data, harbour), rrd=rrd, spawn=spawn)
    return ViewsWritten(logged, list(data.missing))


def compared_runs(
    db: Path, scenario: str | None = None
) -> dict[tuple[str, str, int], dict[str, float | None]]:
    """{(scenario, method, run_id): {metric: end value}} of the analysed runs in `db` (read only),
    ordered by scenario, method and run; InputError when there are none."""
    if not Path(db).exists():
        raise InputError(f"{db}: no such database (run `analyze LOG --db {db}` first)")
    con = connect(db, read_only=True)
    try:
        tables = {r[0] for r in run_sql(con, "SELECT table_name FROM information_schema.tables", [])}
        missing = sorted({"runs", "metrics"} - tables)
        if missing:
            raise InputError(
                f"{db}: a DuckDB database without analyze's table(s) {', '.join(missing)}: not made by "
                f"`analyze LOG --db {db}`"
            )
        rows = run_sql(
            con,
            """
            SELECT r.scenario, r.method, r.run_id, m.name, m.value FROM runs r JOIN metrics m USING (run_id)
            WHERE (? IS NULL OR r.scenario = ?) ORDER BY r.scenario, r.method, r.run_id""",
            [scenario, scenario],
        )
    finally:
        con.close()
    if not rows:
        raise InputError(f"{db}: no analysed runs" + (f" for scenario {scenario!r}" if scenario else ""))
    runs: dict[tuple, dict] = {}
    for sc, me, rid, name, value in rows:
        runs.setdefault((sc or "-", me or "-", rid), {})[name] = value
    return runs


def write_runs_csv(runs: dict, path: Path) -> None:
    """One row per run, a column per metric (full precision); written whole or not at all."""
    import csv

    from analytics.tables import column_name

    names = sorted({n for v in runs.values() for n in v})
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["scenario", "method", "run_id", *(column_name(n) for n in names)])
        for (sc, me, rid), v in runs.items():
            w.writerow([sc, me, rid, *(_cell(n, v.get(n)) for n in names)])
    tmp.replace(path)  # never a half-written table under the requested name


def _cell(name: str, value) -> str:
    """A CSV cell: empty when missing, counts as integers, the rest at full precision."""
    if value is None:
        return ""
    from analytics.tables import COUNT_KEYS

    return str(int(value)) if name in COUNT_KEYS else repr(float(value))


def analyze_simulated(
    log,
    harbour: HarbourMap | None,
    window: Window = Window(),
    topic_map: TopicMap | None = None,
    labels: dict | None = None,
) -> RunAnalysis:
    """The §5.2 metrics of a simulated run (sim.loop.SimLog) without writing or reading a log: the
    columns a log of it would carry (sim.logwriter.log_columns) go through the same analysis as a
    stored run's (`dock sweep` computes its metrics in the task this way; a test checks that a
    written and analysed log of the same run gives the same numbers)."""
    from analytics.analyze import analyze_signals
    from analytics.topicmap import columns_fetch
    from sim.logwriter import log_columns
    from sim.vessel import load_vessel

    columns = log_columns(log)
    stamps = [int(t[0]) for t, _ in columns.values()] + [int(t[-1]) for t, _ in columns.values()]
    info = {
        "run_id": 0,
        "file": "",
        "sha256": "",
        "format": "memory",
        "start_ns": min(stamps),
        "end_ns": max(stamps),
        "message_count": sum(len(t) for t, _ in columns.values()),
        "scenario": (labels or {}).get("scenario", ""),
        "method": (labels or {}).get("method", ""),
        "partial": False,
        "partial_reason": "",
    }
    return analyze_signals(
        info,
        columns_fetch(columns),
        set(columns),
        topic_map or load_topic_map(),
        load_vessel(),
        harbour,
        window=window,
    )
