"""planner_service's subcommands: `dock map ...` (and `dock plan`, added with the planner)."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from planner_service import DEFAULT_MAP
from planner_service.maps import PIREN_ORIGIN, from_geojson, load_map, parse_origin, save_map, sha256_file
from sim.errors import InputError

console = Console()

map_app = typer.Typer(
    help="Harbour maps: statistics, drawings, GeoJSON import.\n\nExample: dock map info maps/trondheim.json",
    no_args_is_help=True,
)


def _parse_pair(text: str, option: str) -> tuple[float, float]:
    try:
        a, b = (float(x) for x in text.split(","))
    except ValueError:
        raise InputError(f"{option} {text!r}: expected two numbers N,E") from None
    return a, b


@map_app.command(
    "info", short_help="Polygon and vertex counts, extent, land area.  e.g. dock map info maps/trondheim.json"
)
def map_info(
    map_file: Path = typer.Argument(DEFAULT_MAP, help="Map JSON or GeoJSON."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Print polygon count, vertex count, extent and land area of a map.

    Example: dock map info maps/trondheim.json --json
    """
    info = load_map(map_file).info()
    if as_json:
        typer.echo(json.dumps(info))
        return
    t = Table(title=f"map {info['name']} ({map_file})", show_header=False)
    ext = info["extent"]
    rows = [
        ("frame", f"{info['frame']} (origin {info['origin']['lat']:.10f} N, {info['origin']['lon']:.8f} E)"),
        ("polygons", str(info["polygons"])),
        ("vertices", str(info["vertices"])),
        ("north extent [m]", f"{ext['north_min']:.1f} .. {ext['north_max']:.1f}"),
        ("east extent [m]", f"{ext['east_min']:.1f} .. {ext['east_max']:.1f}"),
        ("land area [km²]", f"{info['land_area_m2'] / 1e6:.3f}"),
        ("kinds", ", ".join(f"{k} {n}" for k, n in info["kinds"].items() if n)),
        ("sha256", info["sha256"]),
    ]
    for k, v in rows:
        t.add_row(escape(k), escape(v))
    console.print(t)


@map_app.command(
    "show",
    short_help="Draw a map to PNG.  e.g. dock map show maps/trondheim.json -o map.png --around -460,-330 --radius 80",
)
def map_show(
    map_file: Path = typer.Argument(DEFAULT_MAP, help="Map JSON or GeoJSON."),
    output: Path = typer.Option(..., "-o", "--output", help="PNG file to write."),
    around: str = typer.Option(None, "--around", help="Centre N,E [m] of the view."),
    radius: float = typer.Option(None, "--radius", help="Half-size [m] of the view (with --around)."),
    labels: bool = typer.Option(False, "--labels", help="Write polygon ids."),
    scenario: Path = typer.Option(
        None, "--scenario", help="Draw this scenario's start (blue) and goal (green) hulls."
    ),
) -> None:
    """Draw the map (east right, north up), optionally with a scenario.

    Examples:
      dock map show maps/trondheim.json -o map.png --around=-460,-330 --radius 80
      dock map show --scenario scenarios/s2.toml -o s2.png --labels
    """
    from planner_service.plotting import draw_map, draw_pose, new_figure, save_figure
    from planner_service.scenarios import load_checked
    from sim.vessel import hull_in_ned, load_vessel

    sc = None
    if scenario:
        sc, harbour, _ = load_checked(scenario)
        if around is None:
            mid = 0.5 * (sc.start[:2] + sc.goal[:2])
            around = f"{mid[0]},{mid[1]}"
            radius = 0.5 * float(abs(sc.start[:2] - sc.goal[:2]).max()) + 30.0
    else:
        harbour = load_map(map_file)
    centre = _parse_pair(around, "--around") if around else None
    if (centre is None) != (radius is None):
        raise InputError("--around and --radius go together")
    if radius is not None and not radius > 0:
        raise InputError(f"--radius {radius}: must be > 0")
    fig, ax = new_figure()
    draw_map(ax, harbour, centre, radius, labels=labels)
    ax.set_title(f"{harbour.name} ({harbour.frame} NED frame)")
    if sc is not None:
        params = load_vessel()
        draw_pose(ax, hull_in_ned(params, *sc.start[:3]), "tab:blue", fill=True)
        draw_pose(ax, hull_in_ned(params, *sc.goal[:3]), "tab:green", fill=True)
        ax.annotate("", xy=(sc.goal[1], sc.goal[0]), xytext=(sc.start[1], sc.start[0]),
                    arrowprops={"arrowstyle": "->", "color": "0.3", "ls": "--"})  # fmt: skip
        ax.set_title(f"{sc.name}: {sc.title}", fontsize=10)
    save_figure(fig, output)
    typer.echo(f"wrote {output}")


@map_app.command(
    "import",
    short_help="Convert lon/lat GeoJSON to a map JSON.  e.g. dock map import harbour.geojson -o maps/x.json",
)
def map_import(
    geojson: Path = typer.Argument(..., help="GeoJSON FeatureCollection of land polygons (lon/lat)."),
    output: Path = typer.Option(..., "-o", "--output", help="Map JSON to write."),
    origin: str = typer.Option(f"{PIREN_ORIGIN[0]},{PIREN_ORIGIN[1]}", help="NED origin LAT,LON [deg]."),
    frame: str = typer.Option("piren", help="Name of the NED frame."),
    crop: str = typer.Option(None, help="Crop N_MIN,N_MAX,E_MIN,E_MAX [m]; polygons are clipped to it."),
    name: str = typer.Option(None, help="Map name (default: output stem)."),
) -> None:
    """Convert a GeoJSON of land polygons to the project's NED map JSON.

    Example: dock map import trondheim.geojson -o maps/trondheim.json --crop=-1500,1500,-1500,2500
    """
    box = None
    if crop:
        try:
            box = tuple(float(x) for x in crop.split(","))
        except ValueError:
            box = ()
        if len(box) != 4 or box[0] >= box[1] or box[2] >= box[3]:
            raise InputError(f"--crop {crop!r}: expected N_MIN,N_MAX,E_MIN,E_MAX with min < max")
    try:
        doc = json.loads(Path(geojson).read_text())
    except FileNotFoundError:
        raise InputError(f"{geojson}: file not found") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{geojson}: not valid JSON ({exc})") from None
    harbour = from_geojson(
        doc, geojson.name, parse_origin(origin), crop=box, name=name or output.stem, frame=frame
    )
    harbour.provenance["source_sha256"] = sha256_file(geojson)
    harbour.provenance["converted_with"] = "dock map import (pymap3d geodetic2ned, height 0)"
    save_map(harbour, output)
    info = load_map(output).info()
    typer.echo(f"wrote {output}: {info['polygons']} polygons, {info['vertices']} vertices")


def plan(
    scenario: Path = typer.Option(
        None, "--scenario", "-s", help="Scenario TOML (map, start, goal, time limit)."
    ),
    map_file: Path = typer.Option(
        None, "--map", help="Map JSON or GeoJSON (default: the scenario's, else the bundled map)."
    ),
    start: str = typer.Option(None, "--start", help="Start N,E,HDG[,U,V,R] [m, deg, m/s, deg/s]."),
    goal: str = typer.Option(None, "--goal", help="Goal N,E,HDG [m, deg]; the plan ends at rest there."),
    output: Path = typer.Option(..., "-o", "--output", help="Trajectory file to write (*.traj.json)."),
    method: str = typer.Option("ocp", help="Planning method."),
    time_step: float = typer.Option(2.0, help="OCP time step h [s]."),
    speed: float = typer.Option(0.5, help="Average speed [m/s] that sets N from the A* path length."),
    obstacle_width: float = typer.Option(3.0, help="Obstacle half-width b [m]."),
    padding: float = typer.Option(3.0, help="Obstacle length padding [m]."),
    sector_margin: float = typer.Option(
        30.0, help="Margin [m] of the obstacle sector around start and goal."
    ),
    max_time: float = typer.Option(
        None, help="Limit on the trajectory duration [s] (default: the scenario's)."
    ),
    max_solve_time: float = typer.Option(60.0, help="IPOPT time limit per solve [s]."),
    dock: bool = typer.Option(
        None,
        "--dock/--no-dock",
        help="Allow the docking relaxation at the goal (default: on, or the scenario's).",
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as one JSON object."),
    plot: Path = typer.Option(None, "--plot", help="Draw map, A* guess, trajectory and hull poses to a PNG."),
) -> None:
    """Plan an energy-optimal docking trajectory (A* warm start + OCP) and verify it.

    Examples:
      dock plan --scenario scenarios/s2.toml -o s2.traj.json
      dock plan --map maps/trondheim.json --start=-452,-334,48.5 --goal=-420.15,-329.34,-45 -o out.traj.json

    Exit codes: 0 planned and verified safe; 2 bad input; 3 not converged or unsafe (the report says why).
    """
    from planner_service.planner import PlanOptions
    from planner_service.scenarios import load_scenario, parse_state

    out = Console(stderr=True) if as_json else console
    sc = load_scenario(scenario) if scenario else None
    if sc is None and (start is None or goal is None):
        raise InputError("give --scenario, or --start and --goal (with --map)")
    x0 = parse_state(start, "--start") if start else sc.start
    xf = parse_state(goal, "--goal") if goal else sc.goal
    harbour = load_map(map_file or (sc.map_path if sc else DEFAULT_MAP))
    options = PlanOptions(
        method=method, time_step_s=time_step, average_speed_mps=speed, obstacle_half_width_m=obstacle_width,
        length_padding_m=padding, sector_margin_m=sector_margin, max_solve_time_s=max_solve_time,
        max_time_s=max_time if max_time is not None else (sc.max_time_s if sc else 0.0),
        docking=dock if dock is not None else (sc.docking if sc else True),
    )  # fmt: skip
    summary, result = plan_to_file(harbour, x0, xf, options, output, out, scenario=sc, plot=plot)
    if as_json:
        typer.echo(json.dumps(summary))
    else:
        _print_summary(summary, result)
    if not result.ok:
        typer.echo(f"dock plan: {result.reason}", err=True)
        raise typer.Exit(3)


class PlanProgress:
    """Live progress of a plan on a console: A* ready, solver iterations, each solve round."""

    def __init__(self, out: Console, status):
        self.out, self.status = out, status

    def __call__(self, stage: str, info: dict) -> None:
        if stage == "astar":
            self.out.print(f"A* path ready: {len(info['waypoints'])} waypoints in {info['time_s']:.3f} s")
            self.status.update("planning: solving the OCP with IPOPT ...")
        elif stage == "iteration":
            self.status.update(
                f"planning: IPOPT round {info['round'] + 1}, iteration {info['iteration']}, "
                f"energy {info['objective']:.0f}, constraint violation {info['violation']:.1e}"
            )
        elif stage == "solve":
            self.out.print(
                f"solve round {info['round'] + 1}: {info['status']}, {info['iterations']} iterations, "
                f"energy {info['objective']:.0f}, {info['pairs']} obstacle constraints"
            )


def write_plan_outputs(traj, result, output: Path, harbour, plot: Path | None, title: str) -> dict:
    """Write the trajectory file (or, unconverged, a .failed.json beside it) and the optional plot;
    return the summary with the path written."""
    from planner_service.trajectory import write_trajectory

    summary = result.summary()
    if summary["converged"]:
        write_trajectory(traj, output)  # written even when unsafe: the report inside says why
        summary["output"] = str(output)
    else:
        rejected = output.with_name(output.name + ".failed.json")
        write_trajectory(traj, rejected)  # the best iterate, never under the requested name
        summary["output"] = str(rejected)
    if plot:
        from planner_service.plotting import plot_plan
        from sim.vessel import load_vessel

        plot_plan(plot, harbour, load_vessel(), result.t, result.x, result.astar_path,
                  title=f"{title}: {summary['status']}, safe={summary['safe']}")  # fmt: skip
    return summary


def plan_to_file(harbour, x0, xf, options, output: Path, out: Console, scenario=None, plot: Path | None = None):
    """Plan in-process with live progress on `out` and write the outputs; return (summary, PlanResult)."""
    from planner_service.planner import plan_trajectory
    from sim.vessel import load_vessel

    with out.status("planning: A* warm start ...") as status:
        traj, result = plan_trajectory(
            load_vessel(), harbour, x0, xf, options, scenario=scenario.name if scenario else "",
            scenario_sha256=sha256_file(scenario.path) if scenario and scenario.path else "",
            progress=PlanProgress(out, status),
        )  # fmt: skip
    summary = write_plan_outputs(traj, result, output, harbour, plot, scenario.name if scenario else "plan")
    return summary, result


def _print_summary(summary: dict, result) -> None:
    t = Table(title="plan", show_header=False)
    v = result.verification
    rows = [
        ("status", f"{summary['status']} (converged {summary['converged']}, safe {summary['safe']})"),
        ("duration", f"{summary['duration_s']:.1f} s, N = {summary['n_steps']}"),
        ("energy (3.12)", f"{summary['energy']:.0f} N^1.5 s"),
        ("min hull clearance", f"{summary['min_clearance_m']:.2f} m (polygon {v.nearest_polygon_id})"),
        ("max dynamics error", f"{v.max_dynamics_error_m:.4f} m"),
        ("A* time", f"{summary['astar_time_s']:.3f} s"),
        (
            "solve time",
            f"{summary['solve_time_s']:.3f} s ({summary['iterations']} iterations, build {summary['build_time_s']:.3f} s)",
        ),
        ("total time", f"{summary['total_time_s']:.3f} s"),
        ("written", summary["output"]),
    ]
    for note in result.notes:
        rows.append(("note", note))
    for k, val in rows:
        t.add_row(escape(k), escape(val))
    console.print(t)
