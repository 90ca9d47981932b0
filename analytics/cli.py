"""`analyze` and `dock compare` (analytics/)."""

from __future__ import annotations

import sys
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from analytics.tables import (
    BERTH_COLUMNS,
    COLUMNS,
    COUNT_KEYS,
    CROSSING_COLUMNS,
    TRAFFIC_COLUMNS,
    format_metric,
)
from analytics.tables import console as wide_console
from sim.cli_flags import cli_message
from sim.errors import InputError
from sim.jsonout import dumps

if TYPE_CHECKING:
    from rich.console import Console
    from rich.table import Table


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
        help="Write the run's topics as Parquet: DIR/<topic>/run_uuid=<run's unique id>/data.parquet.",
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
        help="IAE window START:END \\[s from the first pose]; END a number, 'arrival' (within "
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

    from analytics.analyze import Window, parse_window
    from analytics.ingest import TopicFilter
    from analytics.pipeline import AnalyzeOptions
    from analytics.reader import expand_logs
    from analytics.topicmap import load_topic_map
    from planner_service.maps import load_map
    from sim.errors import output_path

    options = AnalyzeOptions(
        topic_map=load_topic_map(topics),
        harbour=load_map(map_file) if map_file else None,
        scenario=scenario or "",
        method=method or "",
        nominal_voltage=nominal_voltage,
        window=parse_window(window) if window else Window(),
        salvage=salvage,
        topics=TopicFilter(tuple(include_topic or ()), tuple(exclude_topic or ()), include_heavy),
        export_parquet=output_path(export_parquet, "--export-parquet", kind="folder")
        if export_parquet
        else None,
        export_csv=output_path(export_csv, "--export-csv", kind="folder") if export_csv else None,
        keep_series=bool(plots or rrd or spawn),  # else only the end values: bounded memory
    )
    options.validate()
    plots = output_path(plots, "--plots", kind="folder") if plots is not None else None  # before any work
    rrd = output_path(rrd, "--rrd") if rrd is not None else None
    skipped: list = []
    expanded = expand_logs(list(logs), recursive, skipped)
    for path, why in skipped:  # every file left out is named, with the reason
        typer.echo(f"analyze: skipped {path}: {why}", err=True)
    if suggest_topics:  # read the log's summary or index only: nothing is ingested
        return print_suggested_topic_maps(expanded)
    if len(expanded) > 1 and (rrd or spawn or scenario or method):
        raise InputError(
            f"--rrd, --spawn, --scenario and --method apply to one log; {len(expanded)} were given"
        )
    out = wide_console(stderr=True) if as_json else wide_console()
    results, failed = analyze_each(expanded, db, options, out, plots, rrd, spawn, quiet=as_json)
    if as_json:
        docs = [r.to_json() for r in results]
        typer.echo(dumps(docs[0] if len(expanded) == 1 else {"runs": docs, "failed": failed}, default=str))
    elif len(expanded) > 1:
        out.print(runs_table(results))
    if failed:
        raise InputError(
            f"{len(failed)} of {len(expanded)} logs failed: " + "; ".join(f["log"] for f in failed)
        )


def analyze_each(logs, db, options, out: Console, plots, rrd, spawn, quiet: bool):
    """`analyze_log` for each log with a spinner, its figures and views; one log's report is printed
    (unless `quiet`); with several, a failing log is named and the others go on."""
    from rich.markup import escape

    from analytics.pipeline import analyze_log, record_analysis_views, return_freed_arrays_to_the_os

    return_freed_arrays_to_the_os()
    results, failed = [], []
    for k, log in enumerate(logs):
        if len(logs) > 1:
            out.print(f"[{k + 1}/{len(logs)}] {escape(str(log))}")
        try:
            with status_bar() as say:
                results.append(analyze_log(log, db, options, progress=say))
        except InputError as exc:
            if len(logs) == 1:
                raise
            failed.append({"log": str(log), "error": cli_message(exc)})
            typer.echo(f"analyze: error: {failed[-1]['error']}", err=True)
            continue
        figures = plots / f"run-{k + 1}" if plots and len(logs) > 1 else plots
        written = write_figures(results[-1], figures) if figures else []
        if rrd or spawn:
            record_analysis_views(results[-1], rrd, spawn)
        if len(logs) == 1 and not quiet:
            print_run(out, results[-1], options, figures, written)
    return results, failed


@contextmanager
def status_bar():
    """A transient spinner on stderr (only on a terminal); yields the function that sets its text."""
    from rich.console import Console
    from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    with Progress(
        SpinnerColumn(),
        TextColumn("{task.description}"),
        TimeElapsedColumn(),
        console=Console(stderr=True),
        transient=True,
        disable=not sys.stderr.isatty(),
    ) as bar:
        task = bar.add_task("")
        yield lambda text: bar.update(task, description=text)


def print_suggested_topic_maps(logs: list[Path]) -> None:
    from analytics.loginfo import log_info
    from analytics.topicmap import suggest_topic_map

    for log in logs:
        typer.echo(suggest_topic_map([(t.topic, t.msgtype) for t in log_info(log).topics]), nl=False)


def write_figures(result, folder: Path) -> list[Path]:
    from analytics.plots import write_plots
    from sim.vessel import load_vessel

    return write_plots(result.analysis, result.harbour, load_vessel(), folder)


def runs_table(results) -> Table:
    """One row per run: the metrics' end values (analyze with several logs)."""
    from rich.markup import escape
    from rich.table import Table

    t = Table(title=f"end values of the metrics (thesis §5.2): {len(results)} run(s)")
    t.add_column("run", justify="right")
    t.add_column("log")
    for _, title in COLUMNS:
        t.add_column(escape(title), justify="right")
    for r in results:
        run = r.analysis.run
        name = escape(Path(run["file"]).name) + (" [partial]" if run["partial"] else "")
        t.add_row(str(run["run_id"]), name, *(format_metric(r.analysis.metrics.get(k)) for k, _ in COLUMNS))
    return t


def print_run(out: Console, result, options, plots: Path | None, figures: list) -> None:
    """One run's report: its tables, then every warning, skipped topic and note on its own line."""
    from rich.markup import escape
    from rich.table import Table

    analysis, ingested = result.analysis, result.ingest
    run = analysis.run
    label = " / ".join(x for x in (run["scenario"], run["method"]) if x) or Path(run["file"]).name
    status = "ingested" if ingested.new else "already in the database"
    out.print(
        f"run {run['run_id']} ({status}): {escape(str(result.log))}, {run['format']}, {run['message_count']} "
        "messages" + (" [partial]" if run["partial"] else "")
    )
    t = Table(title=f"end values of the metrics (thesis §5.2): {escape(label)}")
    t.add_column("run")
    for _, title in COLUMNS:
        t.add_column(escape(title), justify="right")
    t.add_row(escape(label), *(format_metric(analysis.metrics.get(k)) for k, _ in COLUMNS))
    out.print(t)
    out.print(berthing_table(analysis.metrics, label))
    if analysis.metrics.get("contacts_outside_berth") is not None:
        out.print(crossing_table(analysis.metrics, label))
    if analysis.metrics.get("safety_domain_time_s") is not None:
        out.print(
            _one_row_table("traffic: other vessels (hull to hull)", TRAFFIC_COLUMNS, analysis.metrics, label)
        )
    for topic, reason in ingested.skipped_topics.items():
        out.print(f"skipped topic {escape(topic)}: {escape(reason)}")
    for topic, a in ingested.time_anomalies.items():
        out.print(
            f"warning: {escape(topic)}: {a['backwards']} sample(s) stamped earlier than one before them "
            f"(up to {a['max_step_back_s']:.3g} s back; left out of the signals), {a['duplicates']} "
            "duplicated stamp(s) (the last kept)",
            soft_wrap=True,
        )
    for k, reason in analysis.unavailable.items():
        out.print(f"unavailable: {k}: {escape(reason)}")
    for k, f in analysis.filter.items():
        if f["replaced"]:
            out.print(f"App. A filter: {k}: {f['replaced']} of {f['samples']} samples replaced")
    for i, src in analysis.signals.get("electrical", {}).items():
        dead = ", ".join(f"{k} ({why})" for k, why in src.get("dead", {}).items())
        ratio = (src.get("plausibility") or {}).get("ratio")
        out.print(
            f"thruster {i}: power = {escape(src.get('power', 'unavailable'))}"
            + (f"; dead: {escape(dead)}" if dead else "")
            + (f"; {ratio:.2f}x the shaft-power estimate" if ratio is not None else "")
        )
    if analysis.signals["missing"]:
        out.print(
            "missing signals: "
            + escape(", ".join(f"{k} ({v})" for k, v in analysis.signals["missing"].items()))
        )
    for n in analysis.notes:
        out.print(f"note: {escape(n)}")
    if options.export_parquet:
        out.print(f"wrote {len(result.parquet_files)} Parquet files to {options.export_parquet}")
    if result.csv_file:
        out.print(f"wrote the metrics' signals to {result.csv_file}")
    if plots:
        out.print(f"wrote {len(figures)} figures to {plots}")


def _one_row_table(title: str, columns, metrics: dict, label: str) -> Table:
    """A run's metrics of `columns` ((key, title) pairs) as a one-row table; counts as integers."""
    from rich.markup import escape
    from rich.table import Table

    t = Table(title=title)
    t.add_column("run")
    for _, heading in columns:
        t.add_column(escape(heading), justify="right")
    cells = [
        f"{int(v)}" if k in COUNT_KEYS and v is not None else format_metric(v)
        for k, v in ((k, metrics.get(k)) for k, _ in columns)
    ]
    t.add_row(escape(label), *cells)
    return t


def crossing_table(metrics: dict, label: str) -> Table:
    """A crossing's metrics (docs/design.md §9): contacts outside the berth phase, impact, hold."""
    return _one_row_table("crossing: berth phase and hold", CROSSING_COLUMNS, metrics, label)


def berthing_table(metrics: dict, label: str) -> Table:
    """Contacts, impact and berthing speed (docs/design.md §7b), with the threshold they are judged by."""
    from analytics.berthing import BERTHING_SPEED_LIMIT_MPS

    title = f"berthing (gentle below {BERTHING_SPEED_LIMIT_MPS:g} m/s, PIANC WG33 2002)"
    return _one_row_table(title, BERTH_COLUMNS, metrics, label)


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
    from rich.markup import escape

    from analytics.pipeline import compared_runs, write_runs_csv
    from sim.errors import output_path

    csv_file = output_path(csv_file, "--csv") if csv_file else None
    runs = compared_runs(db, scenario)
    if csv_file:
        write_runs_csv(runs, csv_file)
    if as_json:
        typer.echo(
            dumps(
                {
                    "runs": [
                        {"scenario": k[0], "method": k[1], "run_id": k[2], "metrics": v}
                        for k, v in runs.items()
                    ]
                }
            )
        )
        return
    console = wide_console()
    for sc in sorted({k[0] for k in runs}):
        console.print(scenario_table(sc, {k: v for k, v in runs.items() if k[0] == sc}))
        for k, m in runs.items():
            if k[0] == sc and m.get("contacts"):
                console.print(
                    f"{escape(k[1])} run {k[2]}: {int(m['contacts'])} contact(s) with land, max impact "
                    f"{format_metric(m.get('impact_speed_max_mps'))} m/s"
                )


def scenario_table(sc: str, runs: dict) -> Table:
    """One scenario's runs, a row each; the best value of each column marked (lower is better for
    every metric except the distances to obstacles)."""
    from rich.markup import escape
    from rich.table import Table

    best = {}
    for col, _ in COLUMNS:
        vals = [m.get(col) for m in runs.values() if m.get(col) is not None]
        if vals:
            best[col] = max(vals) if col in ("DNO_min_m", "clearance_min_m") else min(vals)
    t = Table(title=f"scenario {sc} (* = best)")
    t.add_column("method")
    t.add_column("run", justify="right")
    for _, title in COLUMNS:
        t.add_column(escape(title), justify="right")
    for k, m in runs.items():
        cells = []
        for col, _ in COLUMNS:
            v = m.get(col)
            mark = "*" if v is not None and len(runs) > 1 and v == best.get(col) else ""
            cells.append(f"[bold green]{format_metric(v)}{mark}[/]" if mark else format_metric(v))
        t.add_row(escape(k[1]), str(k[2]), *cells)
    return t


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
    from analytics.pipeline import record_views
    from analytics.topicmap import load_topic_map
    from planner_service.maps import load_map

    harbour = load_map(map_file) if map_file else None
    from sim.errors import output_path

    rrd = output_path(rrd, "--rrd") if rrd is not None else None
    written = record_views(file, rrd, spawn, harbour, db, load_topic_map(topics) if topics else None)
    if written.missing:
        typer.echo("views without data: " + "; ".join(written.missing), err=True)
    typer.echo(
        f"logged {len(written.entities)} entities"
        + (f" to {rrd}" if rrd else "")
        + (" to the viewer" if spawn else "")
    )


log_app = typer.Typer(
    no_args_is_help=True, add_completion=False, help="Sea-trial logs, read without ingesting."
)


@log_app.command("info")
def log_info_command(
    logs: list[Path] = typer.Argument(..., help="Logs: MCAP files, rosbag2 directories, ROS 1 bags."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object per log, as a list."),
    verify: bool = typer.Option(
        False,
        "--verify",
        help="Also read every message (CRCs checked): a damaged chunk the index hides is found.",
    ),
) -> None:
    """What is in a log without ingesting it: format, duration, start/end, per topic type, count and
    rate, metadata records. Reads the MCAP summary, the ROS 1 bag index or the sqlite3 tables;
    --verify then reads every message with the analytics reader and compares the counts.

    Examples:
      dock log info tests/golden/s1-ocp.mcap
      dock log info tests/data/external/bags/ros1/rosbagjs-example-lz4.bag tests/golden/s1-app.mcap --json

    A log that cannot be read is named on stderr and the others are still shown (exit 2 at the end).
    """

    from analytics.loginfo import log_info

    docs, failed = [], []
    out = wide_console()
    for path in logs:
        try:
            info = log_info(path)
        except InputError as exc:
            failed.append(cli_message(exc))
            typer.echo(f"dock log info: error: {failed[-1]}", err=True)
            continue
        docs.append(info.to_json())
        if verify:
            docs[-1]["verified"] = verify_log(path, info.messages)
            if not docs[-1]["verified"]["ok"]:
                failed.append(f"{path}: --verify: {docs[-1]['verified']['problem']}")
                typer.echo(f"dock log info: error: {failed[-1]}", err=True)
        if not as_json:
            print_log_info(out, path, info, docs[-1])
    if as_json:
        typer.echo(dumps(docs))
    if failed:
        raise typer.Exit(InputError.exit_code)


def verify_log(path: Path, listed: int) -> dict:
    """Read every message of a log (the analytics reader, CRCs checked) and hold the count against
    the one its summary or index lists."""
    from analytics.reader import LogReader

    try:
        reader = LogReader(path)
        read = sum(1 for _ in reader.messages())
    except InputError as exc:
        problem = " ".join(str(exc).split()).removeprefix(f"{path}: ")
        return {"ok": False, "messages_read": None, "problem": problem}
    c = reader.contents
    problem = c.partial_reason if c.partial else ""
    if not problem and read != listed:
        problem = f"{read} messages read, the summary lists {listed}"
    return {"ok": not problem, "messages_read": read, "problem": problem}


def print_log_info(out: Console, path: Path, info, doc: dict) -> None:
    """One log's header line, its topic table and one line per metadata record."""
    from rich.markup import escape
    from rich.table import Table

    out.print(
        f"[bold]{escape(str(path))}[/]: {info.format}, {info.files} file(s), {info.size_bytes / 1e6:.1f} MB, "
        f"{info.messages} messages, {info.duration_s:.1f} s ({doc['start_utc']} .. {doc['end_utc']}); "
        f"from the {escape(info.source)}",
        soft_wrap=True,
    )
    t = Table()
    widest = {
        "topic": max((len(x.topic) for x in info.topics), default=5),
        "type": max((len(x.msgtype) for x in info.topics), default=4),
    }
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
    t0: str = typer.Option(
        "log",
        "--t0",
        help="Clock: log (wall clock: a plan from its departure), zero, or a Unix time SECONDS.",
    ),
) -> None:
    """Export a plan or a log's executed track for evo, a spreadsheet or Foxglove.

    Frames: x = north, y = east, z = down (0), yaw = heading about the down axis (NED). Times are on
    one clock by default (--t0 log): a plan's from its departure, a log's its log time, so a plan and
    the log of its flight match: `evo_ape tum plan.tum track.tum --align`.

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
    track = export(source, fmt, output, topics, harbour, t0)
    typer.echo(f"wrote {output}: {len(track.t)} poses of the {track.what} as {fmt}")
