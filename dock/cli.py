"""The `dock` command: one Typer app over the three packages.

Error conventions: bad input prints one line (what, where, why) and exits 2; an internal error
prints one line and exits 1 (the traceback only with --debug). Commands that find a plan unsafe or
unconverged exit 3.
"""

from __future__ import annotations

import functools
import inspect
import sys
from pathlib import Path

import typer

import sim
from analytics.cli import analyze, compare, export_command, log_app, view
from analytics.sysid_cli import identify_command, replay_command
from analytics.tables import console as wide_console
from dock.envelope import envelope_command
from dock.simulate import simulate_command
from dock.study import study_command
from dock.sweep import sweep_command
from planner_service.cli import map_app
from planner_service.cli import plan as plan_command
from planner_service.cli import serve as serve_command
from planner_service.errors import PlanTimeLimit
from planner_service.traffic_cli import traffic_app
from sim.cli_flags import cli_message
from sim.errors import InputError

app = typer.Typer(
    name="dock",
    help=(
        "Optimal-control docking for autonomous ferries (after Molven 2020, milliAmpere).\n\n"
        "Exit codes: 0 ok, 1 internal error, 2 bad input, 3 plan unsafe or not converged.\n"
        "Add --debug anywhere for a traceback on internal errors."
    ),
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
app.add_typer(
    map_app,
    name="map",
    short_help="Harbour maps: info, show, import.  e.g. dock map info maps/trondheim.json",
)
app.add_typer(
    traffic_app,
    name="traffic",
    short_help="Other vessels: info.  e.g. dock traffic info s3-crossing-boat.traffic.json",
)
app.add_typer(
    log_app,
    name="log",
    short_help="Sea-trial logs without ingesting: info.  e.g. dock log info trial.mcap",
)


def with_views(command):
    """`command` (which writes a file named by its `output` option) plus --rrd/--spawn, which show
    that file's Rerun views. Wired here because planner_service never imports analytics."""
    sig = inspect.signature(command)
    extra = [
        inspect.Parameter(
            "rrd",
            inspect.Parameter.KEYWORD_ONLY,
            annotation=Path,
            default=typer.Option(None, "--rrd", help="Also write the Rerun views to this .rrd file."),
        ),
        inspect.Parameter(
            "spawn",
            inspect.Parameter.KEYWORD_ONLY,
            annotation=bool,
            default=typer.Option(False, "--spawn", help="Show the Rerun views in a viewer on 127.0.0.1."),
        ),
    ]

    @functools.wraps(command)
    def wrapper(*args, rrd: Path | None = None, spawn: bool = False, **kwargs):
        if rrd is not None:  # checked like every output before any work is done
            from sim.errors import output_path

            rrd = output_path(rrd, "--rrd")
        try:
            command(*args, **kwargs)
        finally:  # an unsafe plan (exit 3) is written too, and worth looking at
            output = Path(kwargs["output"])
            if (rrd or spawn) and output.exists():
                from analytics.pipeline import record_views

                record_views(output, rrd=rrd, spawn=spawn)

    wrapper.__signature__ = sig.replace(parameters=[*sig.parameters.values(), *extra])
    return wrapper


app.command(
    "plan",
    short_help="Plan a docking trajectory.  e.g. dock plan --scenario scenarios/s2.toml -o s2.traj.json",
)(with_views(plan_command))
app.command("serve", short_help="Serve the planner over gRPC.  e.g. dock serve --port 50051 --workers 2")(
    serve_command
)
app.command(
    "simulate",
    short_help="Fly a plan in closed loop, write a log.  e.g. dock simulate s2.traj.json -o s2.mcap",
)(simulate_command)
app.command(
    "analyze", short_help="Ingest a sea-trial log, compute the docking metrics.  e.g. dock analyze trial.mcap"
)(analyze)
app.command("study", short_help="The thesis's simulation study, as a report.  e.g. dock study --out report")(
    study_command
)
app.command(
    "sweep",
    short_help="Monte-Carlo campaign on Dask: winds x seeds.  e.g. dock sweep --wind 0,4 --seeds 2 --out sw",
)(sweep_command)
app.command(
    "envelope",
    short_help="A crossing's operating envelope: the wind it is safe in, per direction.  e.g. dock envelope "
    "--from-berth ravnkloa --to-berth canal-north --out env",
)(envelope_command)
app.command("view", short_help="Rerun views of a plan or a log.  e.g. dock view out/s2.mcap --rrd s2.rrd")(
    view
)
app.command(
    "compare",
    short_help="Compare analysed runs by scenario and method.  e.g. dock compare --db trials.duckdb",
)(compare)
app.command(
    "export",
    short_help="A plan or a log's track as TUM, CSV or a Foxglove MCAP.  e.g. dock export s1.traj.json -o s1.tum",
)(export_command)


app.command(
    "replay",
    short_help="Replay logs against the vessel model, per-DOF errors.  e.g. dock replay trial.mcap --json",
)(replay_command)
app.command(
    "identify",
    short_help="Fit the vessel model to sea-trial logs.  e.g. dock identify trial.mcap -o vessel.toml",
)(identify_command)


@app.command("version", short_help="Versions of the tool and its key libraries.  e.g. dock version")
def version() -> None:
    """Print the tool's version and those of the libraries every artifact records (sim.provenance),
    and of rerun-sdk."""
    from sim.provenance import library_versions

    typer.echo(f"dock {sim.__version__}")
    for dist, v in {**library_versions(), "rerun-sdk": _version_of("rerun-sdk")}.items():
        typer.echo(f"{dist} {v}")


def _version_of(dist: str) -> str:
    from importlib import metadata

    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "not installed"


@app.command(
    "demo",
    short_help="The main job on bundled data: plan, simulate, analyze.  e.g. dock demo --out out",
)
def demo(
    out_dir: Path = typer.Option(Path("out"), "--out", help="Folder for the trajectory files and plots."),
    scenarios: list[str] = typer.Option(["s1", "s2", "s3"], "--scenario", help="Bundled scenario names."),
) -> None:
    """Check the bundled map and scenarios, then plan, simulate and analyze every scenario into OUT/.

    Example: dock demo --out out
    """

    from analytics.cli import print_run
    from analytics.pipeline import AnalyzeOptions, analyze_log, record_analysis_views
    from dock.pipeline import fly_trajectory_file, plan_scenario, write_log
    from dock.simulate import print_flight
    from planner_service import DEFAULT_MAP, SCENARIOS_DIR
    from planner_service.cli import map_info, write_plan_outputs
    from sim.loop import SimConfig

    console = wide_console()
    map_info(DEFAULT_MAP, as_json=False)
    out_dir.mkdir(parents=True, exist_ok=True)
    failed = []
    for name in scenarios:
        planned = plan_scenario(SCENARIOS_DIR / f"{name}.toml")
        sc, clearance, traj_path = planned.scenario, planned.clearance, out_dir / f"{name}.traj.json"
        console.rule(f"{sc.name}: {sc.title}")
        console.print(
            f"start and goal in water: clearance to land {clearance['start_m']:.2f} m and {clearance['goal_m']:.2f} m"
        )
        summary = write_plan_outputs(
            planned.trajectory,
            planned.result.summary(),
            traj_path,
            planned.harbour,
            out_dir / f"{name}.plan.png",
            sc.name,
        )
        console.print(
            f"{name}: {summary['status']}, safe {summary['safe']}, {summary['duration_s']:.0f} s, "
            f"energy {summary['energy']:.0f}, min clearance {summary['min_clearance_m']:.2f} m, "
            f"planned in {summary['total_time_s']:.2f} s -> {summary['output']}"
        )
        if not planned.result.ok:
            failed.append(f"{name}: {planned.result.reason}")
            continue
        flight, record = fly_trajectory_file(traj_path, SimConfig())
        print_flight(
            write_log(flight, out_dir / f"{name}.mcap", record, mode=f"{record['method']}-tp"), as_json=False
        )
        options = AnalyzeOptions(scenario=name, method="ocp")
        result = analyze_log(flight.output, out_dir / "trials.duckdb", options)
        print_run(console, result, options, None, [])
        record_analysis_views(result, rrd=out_dir / f"{name}.rrd")
    failed += demo_crossing(console, out_dir)
    failed += demo_four_azimuth(console, out_dir)
    logs = [out_dir / f"{name}.mcap" for name in scenarios if (out_dir / f"{name}.mcap").exists()]
    if len(logs) >= 2:
        demo_identification(console, logs, out_dir / "identified.toml")
    if failed:
        for f in failed:
            typer.echo(f"dock demo: {f}", err=True)
        raise typer.Exit(3)


DEMO_CROSSING = ("ravnkloa", "canal-north")


def demo_crossing(console, out_dir: Path) -> list[str]:
    """One crossing of the bundled map, quay to quay (dock plan --from-berth/--to-berth, then dock
    simulate with the berth phase and a 60 s hold, then analyze); returns what failed."""
    from analytics.cli import print_run
    from analytics.pipeline import AnalyzeOptions, analyze_log
    from dock.pipeline import fly_trajectory_file, write_log
    from dock.simulate import print_flight
    from planner_service import DEFAULT_MAP
    from planner_service.berths import find_berth
    from planner_service.cli import write_plan_outputs
    from planner_service.crossing import Crossing
    from planner_service.maps import load_map
    from planner_service.messages import plan_trajectory
    from planner_service.planner import Conditions, PlanOptions
    from sim.loop import SimConfig
    from sim.vessel import load_vessel

    a, b = DEMO_CROSSING
    console.rule(f"a crossing: moored at {a} to moored at {b}")
    harbour = load_map(DEFAULT_MAP)
    crossing = Crossing(find_berth(harbour, a, "berth"), find_berth(harbour, b, "berth"))
    traj, result = plan_trajectory(
        load_vessel(), harbour, None, None, PlanOptions(), conditions=Conditions(crossing=crossing)
    )
    path = out_dir / "crossing.traj.json"
    summary = write_plan_outputs(
        traj, result.summary(), path, harbour, out_dir / "crossing.plan.png", "crossing"
    )
    phases = ", ".join(f"{p['name']} {p['t0_s']:.0f}-{p['t1_s']:.0f} s" for p in summary.get("phases", []))
    console.print(
        f"crossing: {summary['status']}, safe {summary['safe']}, planned in {summary['total_time_s']:.2f} s; {phases}"
    )
    if not result.ok:
        return [f"crossing: {result.reason}"]
    flight, record = fly_trajectory_file(path, SimConfig())
    print_flight(write_log(flight, out_dir / "crossing.mcap", record, mode="ocp-tp"), as_json=False)
    options = AnalyzeOptions(scenario="crossing", method="ocp")
    print_run(console, analyze_log(flight.output, out_dir / "trials.duckdb", options), options, None, [])
    return []


def demo_four_azimuth(console, out_dir: Path, name: str = "s3") -> list[str]:
    """A scenario on milliAmpere as she sails today (four azimuths in sectors, slow actuators):
    planned, flown and summarised; returns what failed."""
    from dock.pipeline import fly_trajectory_file, plan_scenario, write_log
    from dock.simulate import print_flight
    from planner_service import SCENARIOS_DIR
    from planner_service.cli import write_plan_outputs
    from sim.loop import SimConfig
    from sim.vessel import load_vessel

    console.rule(
        f"{name} on today's ferry: four azimuths in sectors, slow actuators (--vessel milliampere-4az)"
    )
    planned = plan_scenario(SCENARIOS_DIR / f"{name}.toml", vessel=load_vessel("milliampere-4az"))
    path = out_dir / f"{name}-4az.traj.json"
    summary = write_plan_outputs(
        planned.trajectory,
        planned.result.summary(),
        path,
        planned.harbour,
        out_dir / f"{name}-4az.plan.png",
        name,
    )
    console.print(
        f"{name} (4 azimuths): {summary['status']}, safe {summary['safe']}, energy {summary['energy']:.0f}, "
        f"planned in {summary['total_time_s']:.2f} s -> {summary['output']}"
    )
    if not planned.result.ok:
        return [f"{name} (4 azimuths): {planned.result.reason}"]
    flight, record = fly_trajectory_file(path, SimConfig())  # the plan's bundled vessel
    print_flight(write_log(flight, out_dir / f"{name}-4az.mcap", record, mode="ocp-tp"), as_json=False)
    return []


def demo_identification(console, logs: list[Path], output: Path) -> None:
    """The sim-to-real workflow on the demo's logs: identify the damping and the thrust from all but
    the last log, validate on the last (dock identify), and show the replay table."""
    from analytics.identify import FitFailed, identified_toml, identify, parse_fit
    from analytics.replay import load_trial
    from analytics.sysid_cli import identify_options, print_identification, write_atomic
    from sim.vessel import load_vessel

    console.rule("identification from the demo's logs (dock identify, then dock replay)")
    base = load_vessel()
    names = parse_fit("damping,thrust")
    train, validate = [load_trial(p) for p in logs[:-1]], [load_trial(logs[-1])]
    try:
        result = identify(base, train, names, "thrusters", 10.0, validate)
    except FitFailed as exc:  # the demo goes on; dock identify would exit 3
        console.print(f"identification: {exc}; nothing written")
        return
    write_atomic(output, identified_toml(result, identify_options(names, "thrusters", 10.0, base)))
    print_identification(console, result, output)
    for w in result.warnings:
        console.print(f"note: {w}")


# the `analyze` console script: the same command as `dock analyze`, as a one-command app, so its help
# reads `analyze [OPTIONS] LOG` rather than `analyze analyze`
analyze_app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
analyze_app.command()(analyze)


def _run(argv: list[str], prog: str, application=None) -> int:
    """Run the app in Typer's standalone mode (usage errors exit 2) and map our errors to codes."""
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    try:
        code = (application or app)(args=argv, prog_name=prog, standalone_mode=False)
        return code if isinstance(code, int) else 0
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except InputError as exc:
        typer.echo(f"{prog}: error: {cli_message(exc)}", err=True)  # one line, always, in the CLI's flags
        return InputError.exit_code
    except PlanTimeLimit as exc:
        typer.echo(f"{prog}: {exc}", err=True)
        return PlanTimeLimit.exit_code
    except KeyboardInterrupt:
        typer.echo(f"{prog}: interrupted", err=True)
        return 130
    except Exception as exc:  # noqa: BLE001 - the one place that turns bugs into exit 1
        if hasattr(exc, "format_message") and isinstance(getattr(exc, "exit_code", None), int):
            return _usage_error(prog, argv, exc)  # click's (Typer's): an option it cannot parse
        if type(exc).__name__ == "Abort":
            typer.echo(f"{prog}: aborted", err=True)
            return 130
        if debug:
            raise
        typer.echo(
            f"{prog}: internal error: {type(exc).__name__}: {' '.join(str(exc).split())} (rerun with --debug "
            "for details)",
            err=True,
        )
        return 1


def _usage_error(prog: str, argv: list[str], exc) -> int:
    """A usage error in one line (not Typer's multi-line box), with the command's --help to try."""
    ctx = getattr(exc, "ctx", None)
    command = ctx.command_path if ctx is not None and getattr(ctx, "command_path", "") else prog
    hint = f" (try '{command} --help')" if exc.exit_code == 2 else ""
    typer.echo(f"{prog}: error: {' '.join(exc.format_message().split())}{hint}", err=True)
    return exc.exit_code


def main(argv: list[str] | None = None) -> int:
    code = _run(list(sys.argv[1:] if argv is None else argv), "dock")
    sys.exit(code) if argv is None else None
    return code


def analyze_main(argv: list[str] | None = None) -> int:
    """The `analyze` console script, equal to `dock analyze`."""
    args = list(sys.argv[1:] if argv is None else argv)
    code = _run(args, "analyze", analyze_app)
    sys.exit(code) if argv is None else None
    return code
