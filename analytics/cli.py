"""`analyze` and `dock compare` (analytics/)."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn
from rich.table import Table

from sim.errors import InputError

COLUMNS = (("E_elec_kJ", "E_elec [kJ]"), ("E_mech", "E_mech"), ("IAE", "IAE"), ("IAEW", "IAEW"),
           ("DNO_min_m", "DNO min [m]"), ("clearance_min_m", "clearance min [m]"), ("C", "C"), ("AWT", "AWT"))  # fmt: skip
BERTH_COLUMNS = (("contacts", "contacts"), ("impact_speed_max_mps", "max impact [m/s]"),
                 ("berthing_speed_mps", "berthing speed [m/s]"))  # fmt: skip


def _fmt(v) -> str:
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.2f}"


def analyze(
    logs: list[Path] = typer.Argument(
        ...,
        help="Sea-trial logs: ROS 2 MCAP, rosbag2 directory (sqlite3 or MCAP), ROS 1 .bag, or a folder of them.",
    ),
    db: Path = typer.Option(Path("trials.duckdb"), "--db", help="DuckDB database to ingest into."),
    map_file: Path = typer.Option(
        None, "--map", help="Harbour map for DNO and clearance (default: bundled, if the frame matches)."
    ),
    topics: Path = typer.Option(
        None,
        "--topic-map",
        "--topics",
        help="Topic-map TOML overriding the built-in one (--topics: the old name).",
    ),
    scenario: str = typer.Option(
        None, "--scenario", help="Scenario label (default: from the log's metadata)."
    ),
    method: str = typer.Option(None, "--method", help="Method label (default: from the log's metadata)."),
    nominal_voltage: float = typer.Option(
        None, "--nominal-voltage", help="Assume this voltage [V] where a voltage channel has no valid sample."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
    plots: Path = typer.Option(None, "--plots", help="Write PNG figures into this folder."),
    export_parquet: Path = typer.Option(
        None,
        "--export-parquet",
        help="Write the run's topics as Parquet: DIR/<topic>/run_id=<id>/data.parquet.",
    ),
    export_csv: Path = typer.Option(
        None,
        "--export-csv",
        help="Write the signals the metrics use (pose, references, power, ...) to DIR/run_<id>.csv.",
    ),
    salvage: bool = typer.Option(
        False, "--salvage", help="Ingest the readable part of a truncated log, marked partial."
    ),
    rrd: Path = typer.Option(None, "--rrd", help="Write the Rerun views to this .rrd file."),
    spawn: bool = typer.Option(False, "--spawn", help="Show the Rerun views in a viewer on 127.0.0.1."),
    window: str = typer.Option(
        None,
        "--window",
        help="IAE window START:END [s from the first pose]; END a number, 'arrival' (within "
        "0.5 m and 5 deg of the goal) or empty (end of run). Default: the whole run.",
    ),
    include_topic: list[str] = typer.Option(
        None,
        "--include-topic",
        help="Store only topics matching this glob (repeatable), e.g. '/navigation/*'.",
    ),
    exclude_topic: list[str] = typer.Option(
        None, "--exclude-topic", help="Do not store topics matching this glob (repeatable), e.g. '/camera/*'."
    ),
    include_heavy: bool = typer.Option(
        False,
        "--include-heavy",
        help="Store images, point clouds, scans and > 64 KiB messages too (skipped by default).",
    ),
    recursive: bool = typer.Option(
        False, "--recursive", help="Also look for logs in the subfolders of a folder."
    ),
    suggest_topics: bool = typer.Option(
        False,
        "--suggest-topics",
        help="Print a draft topic-map TOML from the log's topics and types, and stop.",
    ),
) -> None:
    """Ingest a sea-trial log into DuckDB, filter current/voltage (App. A), compute the docking metrics.

    IAE (and IAEW) are integrated over --window (default: the whole run); `dock study` uses 0:arrival for every method, so runs that end at different times are compared over the same rule.

    Examples:
      analyze trial.mcap
      analyze out/s2.mcap --db trials.duckdb --plots figs/ --json
      analyze tests/data/external/bags/ros2/rosbag2-talker-mcap --export-parquet pq/
      analyze out/s3.mcap --rrd s3.rrd
      analyze out/s1.mcap --window 0:arrival --json
      analyze trial.mcap --exclude-topic '/camera/*' --include-topic '/navigation/*' --include-topic '/thrusters/*'
      analyze trials/ --recursive --json
      analyze robot.bag --suggest-topics > robot-topics.toml

    Several logs (or a folder of them) give one run each, never merged: a folder is one recording only
    with a metadata.yaml, a single storage file, or the split files of one bag. A failing log is named
    and the others go on (exit 2 at the end); the table has one row per run.

    Images, point clouds, scans and messages over 64 KiB are not stored unless --include-heavy; they
    are listed under skipped topics. Ingest streams: memory is bounded by 8 MB batches per topic.
    """
    from analytics.analyze import Window, analyze_run, metadata_frame, parse_window, store_metrics
    from analytics.export import write_signals_csv
    from analytics.ingest import TopicFilter, completing, connect, ingest, run_sql
    from analytics.ingest import export_parquet as export
    from analytics.reader import expand_logs
    from analytics.topicmap import load_topic_map
    from planner_service import DEFAULT_MAP
    from planner_service.maps import load_map
    from sim.errors import output_path
    from sim.vessel import load_vessel

    if nominal_voltage is not None and not (0.0 < nominal_voltage < 1000.0):
        raise InputError(f"--nominal-voltage {nominal_voltage}: must be in (0, 1000) V")
    iae_window = parse_window(window) if window else Window()
    export_parquet = (
        output_path(export_parquet, "--export-parquet", kind="folder") if export_parquet else None
    )
    export_csv = output_path(export_csv, "--export-csv", kind="folder") if export_csv else None
    topic_filter = TopicFilter(tuple(include_topic or ()), tuple(exclude_topic or ()), include_heavy)
    tmap = load_topic_map(topics)
    harbour = load_map(map_file) if map_file else None
    out = Console(stderr=True) if as_json else Console()
    expanded = expand_logs(list(logs), recursive)
    if suggest_topics:  # read the log's summary or index only: nothing is ingested
        from analytics.loginfo import log_info
        from analytics.topicmap import suggest_topic_map

        for log in expanded:
            typer.echo(suggest_topic_map([(t.topic, t.msgtype) for t in log_info(log).topics]), nl=False)
        return
    if len(expanded) > 1 and (rrd or spawn or scenario or method):
        raise InputError(
            f"--rrd, --spawn, --scenario and --method apply to one log; {len(expanded)} were given"
        )

    def run_one(log: Path, plots: Path | None, quiet: bool) -> dict:
        run_harbour = harbour
        con = connect(db)
        try:
            with Progress(SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn(),
                          console=Console(stderr=True), transient=True, disable=not sys.stderr.isatty()) as bar:  # fmt: skip
                task = bar.add_task(f"ingesting {log.name}")
                labels = {"scenario": scenario or "", "method": method or ""}
                # the run and its metrics are stored together, or not at all: ingest returns with the
                # run's transaction open
                result = ingest(con, log, salvage=salvage, labels=labels, transaction=False, topics=topic_filter,
                                progress=lambda n: bar.update(task, description=f"ingesting {log.name}: {n} messages"))  # fmt: skip
                with completing(con, result):
                    if not result.new and (scenario or method):
                        run_sql(con, "UPDATE runs SET scenario = coalesce(nullif(?, ''), scenario), "
                                "method = coalesce(nullif(?, ''), method) WHERE run_id = ?", [scenario or "", method or "", result.run_id])  # fmt: skip
                    bar.update(task, description="computing metrics")
                    harbour_reason = ""
                    if run_harbour is None:
                        frame = metadata_frame(con, result.run_id)
                        bundled = load_map(DEFAULT_MAP)
                        if frame == bundled.frame:
                            run_harbour = bundled
                        else:
                            harbour_reason = (f"no --map given and the log's frame {frame!r} is not the bundled map's "
                                              f"{bundled.frame!r}")  # fmt: skip
                    analysis = analyze_run(
                        con,
                        result.run_id,
                        tmap,
                        load_vessel(),
                        run_harbour,
                        nominal_voltage,
                        harbour_reason,
                        iae_window,
                    )
                    store_metrics(con, analysis, transaction=False)
                written = export(con, result.run_id, export_parquet) if export_parquet else []
                csv_written = write_signals_csv(analysis, export_csv) if export_csv else None
            if plots:
                from analytics.plots import write_plots

                figures = write_plots(analysis, run_harbour, load_vessel(), plots)
            if rrd or spawn:
                show_analysis(analysis, run_harbour, rrd, spawn, Path(log).name)
        finally:
            con.close()

        doc = analysis.to_json()
        doc["run"].update(new=result.new, topic_counts=result.topic_counts, db=str(db))
        doc["skipped_topics"] = result.skipped_topics
        doc["time_anomalies"] = result.time_anomalies
        if as_json or quiet:
            return doc
        run = analysis.run
        label = " / ".join(x for x in (run["scenario"], run["method"]) if x) or Path(run["file"]).name
        status = "ingested" if result.new else "already in the database"
        out.print(f"run {run['run_id']} ({status}): {escape(str(log))}, {run['format']}, {run['message_count']} messages"
                  + (" [partial]" if run["partial"] else ""))  # fmt: skip
        t = Table(title=f"end values of the metrics (thesis §5.2): {escape(label)}")
        t.add_column("run")
        for _, title in COLUMNS:
            t.add_column(title, justify="right")
        t.add_row(escape(label), *(_fmt(analysis.metrics.get(k)) for k, _ in COLUMNS))
        out.print(t)
        out.print(berthing_table(analysis.metrics, label))
        for topic, reason in result.skipped_topics.items():
            out.print(f"skipped topic {escape(topic)}: {escape(reason)}")
        for topic, a in result.time_anomalies.items():
            out.print(f"warning: {escape(topic)}: {a['backwards']} sample(s) stamped earlier than one before them "
                      f"(up to {a['max_step_back_s']:.3g} s back; left out of the signals), {a['duplicates']} "
                      "duplicated stamp(s) (the last kept)", soft_wrap=True)  # fmt: skip
        for k, reason in analysis.unavailable.items():
            out.print(f"unavailable: {k}: {escape(reason)}")
        for k, f in analysis.filter.items():
            if f["replaced"]:
                out.print(f"App. A filter: {k}: {f['replaced']} of {f['samples']} samples replaced")
        for i, src in analysis.signals.get("electrical", {}).items():
            dead = ", ".join(f"{k} ({why})" for k, why in src.get("dead", {}).items())
            ratio = (src.get("plausibility") or {}).get("ratio")
            out.print(f"thruster {i}: power = {escape(src.get('power', 'unavailable'))}" + (f"; dead: {escape(dead)}" if dead else "")
                      + (f"; {ratio:.2f}x the shaft-power estimate" if ratio is not None else ""))  # fmt: skip
        if analysis.signals["missing"]:
            out.print(
                "missing signals: "
                + escape(", ".join(f"{k} ({v})" for k, v in analysis.signals["missing"].items()))
            )
        for n in analysis.notes:
            out.print(f"note: {escape(n)}")
        if export_parquet:
            out.print(f"wrote {len(written)} Parquet files to {export_parquet}")
        if csv_written:
            out.print(f"wrote the metrics' signals to {csv_written}")
        if plots:
            out.print(f"wrote {len(figures)} figures to {plots}")
        return doc

    if len(expanded) == 1:
        doc = run_one(expanded[0], plots, quiet=False)
        if as_json:
            typer.echo(json.dumps(doc, default=str))
        return
    docs, failed = [], []
    for k, log in enumerate(expanded):
        out.print(f"[{k + 1}/{len(expanded)}] {escape(str(log))}")
        try:
            docs.append(run_one(log, plots / f"run-{k + 1}" if plots else None, quiet=True))
        except InputError as exc:
            failed.append({"log": str(log), "error": " ".join(str(exc).split())})
            typer.echo(f"analyze: error: {failed[-1]['error']}", err=True)
    if as_json:
        typer.echo(json.dumps({"runs": docs, "failed": failed}, default=str))
    else:
        t = Table(title=f"end values of the metrics (thesis §5.2): {len(docs)} run(s)")
        t.add_column("run", justify="right")
        t.add_column("log")
        for _, title in COLUMNS:
            t.add_column(title, justify="right")
        for d in docs:
            name = escape(Path(d["run"]["file"]).name) + (" [partial]" if d["run"]["partial"] else "")
            t.add_row(str(d["run"]["run_id"]), name, *(_fmt(d["metrics"].get(k)) for k, _ in COLUMNS))
        out.print(t)
    if failed:
        raise InputError(
            f"{len(failed)} of {len(expanded)} logs failed: " + "; ".join(f["log"] for f in failed)
        )


def berthing_table(metrics: dict, label: str) -> Table:
    """Contacts, impact and berthing speed (DESIGN §7b), with the threshold they are judged by."""
    from analytics.berthing import BERTHING_SPEED_LIMIT_MPS

    t = Table(title=f"berthing (gentle below {BERTHING_SPEED_LIMIT_MPS:g} m/s, PIANC WG33 2002)")
    t.add_column("run")
    for _, title in BERTH_COLUMNS:
        t.add_column(title, justify="right")
    cells = [f"{int(v)}" if k == "contacts" and v is not None else _fmt(v) for k, v in
             ((k, metrics.get(k)) for k, _ in BERTH_COLUMNS)]  # fmt: skip
    t.add_row(escape(label), *cells)
    return t


def compare(
    db: Path = typer.Option(Path("trials.duckdb"), "--db", help="DuckDB database of analysed runs."),
    scenario: str = typer.Option(None, "--scenario", help="Only this scenario."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
    csv_file: Path = typer.Option(
        None, "--csv", help="Also write the table to this CSV file (one row per run)."
    ),
) -> None:
    """Compare the analysed runs, grouped by scenario and method; the best value of each column is marked.

    Examples:
      dock compare --db trials.duckdb --scenario s1
      dock compare --db trials.duckdb --csv runs.csv --json
    """
    from analytics.ingest import connect, run_sql
    from sim.errors import output_path

    csv_file = output_path(csv_file, "--csv") if csv_file else None
    if not db.exists():
        raise InputError(f"{db}: no such database (run `analyze LOG --db {db}` first)")
    con = connect(db, read_only=True)
    try:
        rows = run_sql(con, """
            SELECT r.scenario, r.method, r.run_id, m.name, m.value FROM runs r JOIN metrics m USING (run_id)
            WHERE (? IS NULL OR r.scenario = ?) ORDER BY r.scenario, r.method, r.run_id""", [scenario, scenario])  # fmt: skip
    finally:
        con.close()
    if not rows:
        raise InputError(f"{db}: no analysed runs" + (f" for scenario {scenario!r}" if scenario else ""))
    table: dict[tuple, dict] = {}
    for sc, me, rid, name, value in rows:
        table.setdefault((sc or "-", me or "-", rid), {})[name] = value
    if csv_file:
        import csv

        names = sorted({n for v in table.values() for n in v})
        tmp = csv_file.with_name(csv_file.name + ".tmp")
        with open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["scenario", "method", "run_id", *names])
            for (sc, me, rid), v in table.items():
                w.writerow([sc, me, rid, *("" if v.get(n) is None else repr(float(v[n])) for n in names)])
        tmp.replace(csv_file)  # never a half-written table under the requested name
    if as_json:
        typer.echo(json.dumps({"runs": [{"scenario": k[0], "method": k[1], "run_id": k[2], "metrics": v}
                                        for k, v in table.items()]}))  # fmt: skip
        return
    console = Console()
    for sc in sorted({k[0] for k in table}):
        keys = [k for k in table if k[0] == sc]
        best = {}
        for col, _ in COLUMNS:
            vals = [table[k].get(col) for k in keys if table[k].get(col) is not None]
            if vals:  # lower is better for every metric except the distances to obstacles
                best[col] = max(vals) if col in ("DNO_min_m", "clearance_min_m") else min(vals)
        t = Table(title=f"scenario {sc} (* = best)")
        t.add_column("method")
        t.add_column("run", justify="right")
        for _, title in COLUMNS:
            t.add_column(title, justify="right")
        for k in keys:
            cells = []
            for col, _ in COLUMNS:
                v = table[k].get(col)
                mark = "*" if v is not None and len(keys) > 1 and v == best.get(col) else ""
                cells.append(f"[bold green]{_fmt(v)}{mark}[/]" if mark else _fmt(v))
            t.add_row(escape(k[1]), str(k[2]), *cells)
        console.print(t)
        for k in keys:
            if table[k].get("contacts"):
                console.print(f"{escape(k[1])} run {k[2]}: {int(table[k]['contacts'])} contact(s) with land, max impact "
                              f"{_fmt(table[k].get('impact_speed_max_mps'))} m/s")  # fmt: skip


def show_analysis(analysis, harbour, rrd: Path | None, spawn: bool, name: str) -> list[str]:
    from analytics import views
    from sim.vessel import load_vessel

    params = load_vessel()
    data = views.from_analysis(analysis, params, name)
    return views.record(data, params, harbour, views.obstacles_for(data, harbour), rrd=rrd, spawn=spawn)


def is_trajectory_file(path: Path) -> bool:
    if not path.is_file():
        return False
    with open(path, "rb") as fh:
        head = fh.read(4096).lstrip()
    return head.startswith(b"{") and b"schema_version" in head


def view(
    file: Path = typer.Argument(..., help="A trajectory file (*.traj.json) or a log that `analyze` reads."),
    rrd: Path = typer.Option(None, "--rrd", help="Write the views to this .rrd file."),
    spawn: bool = typer.Option(False, "--spawn", help="Show the views in a Rerun viewer bound to 127.0.0.1."),
    map_file: Path = typer.Option(
        None, "--map", help="Harbour map (default: the bundled one when the frame matches)."
    ),
    db: Path = typer.Option(None, "--db", help="DuckDB database for a log (default: a temporary one)."),
    topics: Path = typer.Option(
        None,
        "--topic-map",
        "--topics",
        help="Topic-map TOML overriding the built-in one (--topics: the old name).",
    ),
) -> None:
    """Open the thesis GUI views in Rerun: map, reference monitor, power, metrics, thrusters.

    Examples:
      dock view out/s2.traj.json --rrd s2-plan.rrd
      dock view out/s2.mcap --spawn
    """
    import tempfile

    from analytics import views
    from planner_service import DEFAULT_MAP
    from planner_service.maps import load_map
    from sim.vessel import load_vessel

    if not rrd and not spawn:
        raise InputError("give --rrd FILE and/or --spawn")
    if not file.exists():
        raise InputError(f"{file}: no such file or directory")
    params = load_vessel()
    if is_trajectory_file(file):
        from planner_service.trajectory import read_trajectory

        loaded = read_trajectory(file)
        harbour = load_map(map_file) if map_file else load_map(DEFAULT_MAP)
        if not map_file and loaded.message.frame.name != harbour.frame:
            harbour = None
        data = views.from_trajectory(loaded, params, file.name)
        logged = views.record(data, params, harbour, views.obstacles_for(data, harbour), rrd=rrd, spawn=spawn)
    else:
        from analytics.analyze import analyze_run, metadata_frame
        from analytics.ingest import connect, ingest
        from analytics.topicmap import load_topic_map

        with tempfile.TemporaryDirectory() as tmp:
            con = connect(db or Path(tmp) / "view.duckdb")
            try:
                result = ingest(con, file)
                harbour = load_map(map_file) if map_file else load_map(DEFAULT_MAP)
                if not map_file and metadata_frame(con, result.run_id) != harbour.frame:
                    harbour = None
                analysis = analyze_run(con, result.run_id, load_topic_map(topics), params, harbour)
            finally:
                con.close()
        data = views.from_analysis(analysis, params, file.name)
        logged = views.record(data, params, harbour, views.obstacles_for(data, harbour), rrd=rrd, spawn=spawn)
    if data.missing:
        typer.echo("views without data: " + "; ".join(data.missing), err=True)
    typer.echo(
        f"logged {len(logged)} entities" + (f" to {rrd}" if rrd else "") + (" to the viewer" if spawn else "")
    )


log_app = typer.Typer(
    no_args_is_help=True, add_completion=False, help="Sea-trial logs, read without ingesting."
)


@log_app.command("info")
def log_info_command(
    logs: list[Path] = typer.Argument(..., help="Logs: MCAP files, rosbag2 directories, ROS 1 bags."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object per log, as a list."),
) -> None:
    """What is in a log without ingesting it: format, duration, start/end, per topic type, count and
    rate, metadata records. Reads the MCAP summary, the ROS 1 bag index or the sqlite3 tables.

    Examples:
      dock log info tests/golden/s1-ocp.mcap
      dock log info tests/data/external/bags/ros1/rosbagjs-example-lz4.bag tests/golden/s1-app.mcap --json

    A log that cannot be read is named on stderr and the others are still shown (exit 2 at the end).
    """
    from analytics.loginfo import log_info

    docs, failed = [], []
    out = Console()
    for path in logs:
        try:
            info = log_info(path)
        except InputError as exc:
            failed.append(" ".join(str(exc).split()))
            typer.echo(f"dock log info: error: {failed[-1]}", err=True)
            continue
        docs.append(info.to_json())
        if as_json:
            continue
        doc = docs[-1]
        out.print(f"[bold]{escape(str(path))}[/]: {info.format}, {info.files} file(s), {info.size_bytes / 1e6:.1f} MB, "
                  f"{info.messages} messages, {info.duration_s:.1f} s ({doc['start_utc']} .. {doc['end_utc']}); "
                  f"from the {escape(info.source)}", soft_wrap=True)  # fmt: skip
        t = Table()
        widest = {"topic": max((len(x.topic) for x in info.topics), default=5),
                  "type": max((len(x.msgtype) for x in info.topics), default=4)}  # fmt: skip
        for col, justify in (
            ("topic", "left"),
            ("type", "left"),
            ("messages", "right"),
            ("rate [Hz]", "right"),
        ):
            t.add_column(col, justify=justify, no_wrap=True, min_width=widest.get(col))  # names never cut
        for ti in info.topics:
            t.add_row(
                escape(ti.topic),
                escape(ti.msgtype),
                str(ti.count),
                "-" if ti.rate_hz is None else f"{ti.rate_hz:.2f}",
            )
        out.print(t)
        for name, record in info.metadata.items():
            out.print(
                f"metadata {escape(name)}: "
                + ", ".join(f"{escape(k)}={escape(str(v))}" for k, v in record.items()),
                soft_wrap=True,  # one line per record, whatever the width (grep-able)
            )
    if as_json:
        typer.echo(json.dumps(docs))
    if failed:
        raise typer.Exit(InputError.exit_code)


def export_command(
    source: Path = typer.Argument(..., help="A trajectory file (*.traj.json) or a log (its executed track)."),
    fmt: str = typer.Option(
        "tum", "--format", help="tum (t x y z qx qy qz qw), csv, or mcap (Foxglove scene)."
    ),
    output: Path = typer.Option(..., "-o", "--output", help="File to write."),
    map_file: Path = typer.Option(
        None, "--map", help="Harbour drawn in the MCAP scene (default: the bundled map)."
    ),
    topics: Path = typer.Option(None, "--topic-map", help="Topic-map TOML for a log's pose topics."),
) -> None:
    """Export a plan or a log's executed track for evo, a spreadsheet or Foxglove.

    Frames: x = north, y = east, z = down (0), yaw = heading about the down axis (NED). A plan's time
    starts at 0, a log's is its log time [s since the epoch]: compare with `evo_ape tum plan.tum
    track.tum --align`.

    Examples:
      dock export s1.traj.json --format tum -o plan.tum
      dock export out/s1.mcap --format tum -o track.tum
      dock export out/s1.mcap --format mcap -o s1-scene.mcap
    """
    from analytics.export import FORMATS, export
    from planner_service import DEFAULT_MAP
    from planner_service.maps import load_map
    from sim.errors import output_path

    if fmt not in FORMATS:
        raise InputError(f"--format {fmt!r}: must be one of {', '.join(FORMATS)}")
    output = output_path(output, "-o")
    harbour = load_map(map_file or DEFAULT_MAP) if fmt == "mcap" else None
    track = export(source, fmt, output, topics, harbour)
    typer.echo(f"wrote {output}: {len(track.t)} poses of the {track.what} as {fmt}")
