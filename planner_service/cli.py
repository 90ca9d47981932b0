"""planner_service's subcommands: `dock map ...` (and `dock plan`, added with the planner)."""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from planner_service import DEFAULT_MAP, PIREN_ORIGIN, SECTOR_MARGIN_M
from sim.defaults import SAFETY_RADIUS_M
from sim.errors import InputError, output_path, parse_departure, parse_json, read_text
from sim.jsonout import dumps
from sim.provenance import sha256_file

console = Console(width=None if sys.stdout.isatty() else 200)  # piped: no names cut short

map_app = typer.Typer(
    help="Harbour maps: statistics, drawings, GeoJSON import.\n\nExample: dock map info maps/trondheim.json",
    no_args_is_help=True,
)


def _parse_pair(text: str, option: str) -> tuple[float, float]:
    try:
        a, b = (float(x) for x in text.split(","))
    except ValueError:
        raise InputError(f"{option} {text!r}: expected two numbers N,E") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise InputError(f"{option} {text!r}: N and E must be finite")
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
    from planner_service.maps import load_map

    info = load_map(map_file).info()
    if as_json:
        typer.echo(dumps(info))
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


MIN_VIEW_RADIUS_M = 1.0  # a smaller view than the ferry's beam shows nothing (and overflows the drawing)


@map_app.command(
    "show",
    short_help="Draw a map to PNG.  e.g. dock map show maps/trondheim.json -o map.png --around -460,-330 --radius 80",
)
def map_show(
    map_file: Path = typer.Argument(DEFAULT_MAP, help="Map JSON or GeoJSON."),
    output: Path = typer.Option(..., "-o", "--output", help="PNG file to write."),
    around: str = typer.Option(None, "--around", help="Centre N,E \\[m] of the view."),
    radius: float = typer.Option(None, "--radius", help="Half-size \\[m] of the view (with --around)."),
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
    from planner_service.maps import load_map
    from planner_service.plotting import draw_map, draw_pose, new_figure, save_figure
    from planner_service.scenarios import load_checked
    from sim.vessel import hull_in_ned, load_vessel

    output = output_path(output, "-o")  # before any work: a missing folder, a folder, no name
    sc = None
    if scenario:
        sc, harbour, _ = load_checked(scenario)
        if around is None:
            mid = 0.5 * (sc.start[:2] + sc.goal[:2])
            around = f"{mid[0]},{mid[1]}"
            radius = 0.5 * float(abs(sc.start[:2] - sc.goal[:2]).max()) + SECTOR_MARGIN_M
    else:
        harbour = load_map(map_file)
    centre = _parse_pair(around, "--around") if around else None
    if radius is not None and not (math.isfinite(radius) and MIN_VIEW_RADIUS_M <= radius <= 100_000):
        raise InputError(f"--radius {radius:g}: must be in [{MIN_VIEW_RADIUS_M:g}, 100000] m")
    if (centre is None) != (radius is None):
        raise InputError("--around and --radius go together")
    fig, ax = new_figure()
    draw_map(ax, harbour, centre, radius, labels=labels)
    ax.set_title(f"{harbour.name} ({harbour.frame} NED frame)")
    if sc is not None:
        params = load_vessel()
        draw_pose(ax, hull_in_ned(params, *sc.start[:3]), "tab:blue", fill=True)
        draw_pose(ax, hull_in_ned(params, *sc.goal[:3]), "tab:green", fill=True)
        ax.annotate(
            "",
            xy=(sc.goal[1], sc.goal[0]),
            xytext=(sc.start[1], sc.start[0]),
            arrowprops={"arrowstyle": "->", "color": "0.3", "ls": "--"},
        )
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
    origin: str = typer.Option(f"{PIREN_ORIGIN[0]},{PIREN_ORIGIN[1]}", help="NED origin LAT,LON \\[deg]."),
    frame: str = typer.Option("piren", help="Name of the NED frame."),
    crop: str = typer.Option(None, help="Crop N_MIN,N_MAX,E_MIN,E_MAX \\[m]; polygons are clipped to it."),
    name: str = typer.Option(None, help="Map name (default: output stem)."),
    berths: Path = typer.Option(
        None, "--berths", help="Keep the berths of this map JSON (checked against the new polygons)."
    ),
) -> None:
    """Convert a GeoJSON of land polygons to the project's NED map JSON.

    Examples:
      dock map import trondheim.geojson -o maps/trondheim.json --crop=-1500,1500,-1500,2500
      dock map import trondheim.geojson -o new.json --crop=-1500,1500,-1500,2500 --berths maps/trondheim.json
    """
    from planner_service.maps import from_geojson, load_map, parse_origin, save_map, with_berths

    box = None
    if crop:
        try:
            box = tuple(float(x) for x in crop.split(","))
        except ValueError:
            box = ()
        if len(box) != 4 or not all(math.isfinite(v) for v in box) or box[0] >= box[1] or box[2] >= box[3]:
            raise InputError(f"--crop {crop!r}: expected N_MIN,N_MAX,E_MIN,E_MAX with min < max")
    doc = parse_json(read_text(geojson, "GeoJSON file"), str(geojson))
    output = output_path(output, "-o")
    harbour = from_geojson(
        doc, geojson.name, parse_origin(origin), crop=box, name=name or output.stem, frame=frame
    )
    harbour.provenance["source_sha256"] = sha256_file(geojson)
    harbour.provenance["converted_with"] = "dock map import (pymap3d geodetic2ned, height 0)"
    if berths is not None:
        kept = load_map(berths).berths
        harbour = with_berths(harbour, [b.to_json() for b in kept], f"--berths {berths}")
    save_map(harbour, output)
    info = load_map(output).info()
    typer.echo(
        f"wrote {output}: {info['polygons']} polygons, {info['vertices']} vertices, {len(info['berths'])} berths"
    )


def plan(
    scenario: Path = typer.Option(
        None,
        "--scenario",
        "-s",
        help="Scenario TOML (map, start, goal, time limit), or a bundled one's name (s1, s2, s3).",
    ),
    map_file: Path = typer.Option(
        None, "--map", help="Map JSON or GeoJSON (default: the scenario's, else the bundled map)."
    ),
    start: str = typer.Option(None, "--start", help="Start N,E,HDG[,U,V,R] \\[m, deg, m/s, deg/s]."),
    goal: str = typer.Option(None, "--goal", help="Goal N,E,HDG \\[m, deg]; the plan ends at rest there."),
    output: Path = typer.Option(..., "-o", "--output", help="Trajectory file to write (*.traj.json)."),
    method: str = typer.Option("ocp", help="Planning method."),
    time_step: float = typer.Option(2.0, help="OCP time step h \\[s]."),
    speed: float = typer.Option(0.5, help="Average speed \\[m/s] that sets N from the A* path length."),
    obstacle_width: float = typer.Option(3.0, help="Obstacle half-width b \\[m]."),
    padding: float = typer.Option(3.0, help="Obstacle length padding \\[m]."),
    sector_margin: float = typer.Option(
        SECTOR_MARGIN_M, help="Margin \\[m] of the obstacle sector around start and goal."
    ),
    max_time: float = typer.Option(
        None, help="Limit on the trajectory duration \\[s] (default: the scenario's)."
    ),
    max_solve_time: float = typer.Option(
        60.0, help="Time limit \\[s] of the whole request: A*, NLP build and every solve."
    ),
    dock: bool = typer.Option(
        None,
        "--dock/--no-dock",
        help="Allow the docking relaxation at the goal (default: on, or the scenario's).",
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as one JSON object."),
    plot: Path = typer.Option(None, "--plot", help="Draw map, A* guess, trajectory and hull poses to a PNG."),
    server: str = typer.Option(
        None, "--server", help="Plan on a `dock serve` at HOST:PORT instead of in-process."
    ),
    timeout: float = typer.Option(300.0, "--timeout", help="With --server: give up after this many seconds."),
    wind: str = typer.Option(
        None,
        "--wind",
        help="Forecast mean wind SPEED@FROM_DEG \\[m/s, deg] (<= 20 m/s) the plan is made for.",
    ),
    current: str = typer.Option(
        None, "--current", help="Forecast current SPEED@TO_DEG \\[m/s, deg] (<= 1 m/s) the plan is made for."
    ),
    vessel: Path = typer.Option(
        None, "--vessel", help="Vessel TOML or bundled name (milliampere-4az) planned for (default: milliampere)."
    ),
    depart: str = typer.Option(
        None,
        "--depart",
        help="The wall-clock time of the plan's t = 0: UNIX seconds or ISO-8601 (default: now).",
    ),
    check_vessel: Path = typer.Option(
        None,
        "--check-vessel",
        help="Re-verify the plan and fly it closed loop on this second vessel, beside its own.",
    ),
    from_berth: str = typer.Option(
        None, "--from-berth", help="Start moored at this berth of the map (instead of --start)."
    ),
    to_berth: str = typer.Option(
        None, "--to-berth", help="End moored at this berth of the map (instead of --goal)."
    ),
    near_quay_speed: float = typer.Option(
        0.3, "--near-quay-speed", help="A crossing's speed limit \\[m/s] near its berths' quays."
    ),
    near_quay_distance: float = typer.Option(
        5.0, "--near-quay-distance", help="... within this distance \\[m] of the quay edge."
    ),
    traffic: Path = typer.Option(
        None,
        "--traffic",
        help="Other vessels to keep clear of: a dock-traffic/1 JSON or an AIS receiver log (NMEA; times "
        "from tag blocks, a leading time, $PGHP or type 4 reports); --depart defaults to its latest report.",
    ),
    ais_time: str = typer.Option(
        None,
        "--ais-time",
        help="With an AIS log whose sentences carry no time: the moment they were received (UNIX or ISO-8601).",
    ),
    safety_radius: float = typer.Option(
        SAFETY_RADIUS_M, "--safety-radius", help="With --traffic: the hull-to-hull distance \\[m] kept from every vessel."
    ),
    allow_outside_envelope: bool = typer.Option(
        False,
        "--allow-outside-envelope",
        help="Plan a crossing even if its forecast needs more hold force than the thrusters give (a warning).",
    ),
    envelope: Path = typer.Option(
        None, "--envelope", help="A crossing: the measured envelope (dock envelope's DIR/envelope.json) instead of the estimate."
    ),
) -> None:
    """Plan an energy-optimal docking trajectory (A* warm start + OCP) and verify it.

    Examples:
      dock plan --scenario scenarios/s2.toml -o s2.traj.json
      dock plan --map maps/trondheim.json --start=-452,-334,48.5 --goal=-420.15,-329.34,-45 -o out.traj.json
      dock plan --server 127.0.0.1:50051 --scenario scenarios/s1.toml -o s1.traj.json
      dock plan --scenario scenarios/s3.toml --wind 6@315 --current 0.2@90 -o s3-wind.traj.json
      dock plan --scenario s2 --vessel identified.toml -o s2.traj.json
      dock plan --scenario s2 --check-vessel identified.toml -o s2.traj.json
      dock plan --from-berth ravnkloa --to-berth canal-north -o crossing.traj.json
      dock plan --scenario s3-crossing-boat -o s3-boat.traj.json --json
      dock plan --scenario s3 --traffic s3-crossing-boat.nmea -o s3-ais.traj.json

    A forecast (--wind, --current) puts the mean wind load and the current into the OCP's dynamics and
    its verification (no gusts); the trajectory file records it, and `dock simulate` feeds it forward.

    A crossing with a forecast is checked against the vessel's limits first: the hold force the
    forecast needs at the goal berth (mean load and gusts) against what the thrusters give towards
    the quay; beyond it, exit 3 naming both (--allow-outside-envelope: a warning).

    Exit codes: 0 planned and verified safe; 2 bad input; 3 not converged, unsafe, out of time or
    outside the vessel's envelope (the report says why).
    """
    from planner_service.maps import load_map
    from planner_service.planner import PlanOptions
    from planner_service.scenarios import load_scenario, parse_state
    from sim.environment import parse_forecast
    from sim.vessel import load_vessel

    out = Console(stderr=True) if as_json else console
    output = output_path(output, "-o")
    plot = output_path(plot, "--plot") if plot else None
    forecast = parse_forecast(wind, current)
    if not 0.1 <= timeout <= 86400:
        raise InputError(f"--timeout {timeout:g}: must be in [0.1, 86400] s")
    sc = load_scenario(scenario) if scenario else None
    if sc is None and ((start is None and from_berth is None) or (goal is None and to_berth is None)):
        raise InputError(
            "give --scenario, or --start (or --from-berth) and --goal (or --to-berth), with --map"
        )
    harbour = load_map(map_file or (sc.map_path if sc else DEFAULT_MAP))
    crossing = _crossing(harbour, from_berth, to_berth, start, goal)
    x0 = parse_state(start, "--start") if start is not None else (sc.start if sc else None)
    xf = parse_state(goal, "--goal") if goal is not None else (sc.goal if sc else None)
    x0 = crossing.start.moored_state if crossing.start else x0
    xf = crossing.goal.moored_state if crossing.goal else xf
    params = load_vessel(vessel)
    _check_envelope(params, crossing, forecast, allow_outside_envelope, envelope, harbour)
    departure = parse_departure(depart)
    traffic_plan = load_traffic_plan(traffic, sc, harbour, departure, safety_radius, parse_departure(ais_time, "--ais-time"))
    departure = traffic_plan.departure_unix if traffic_plan and not departure else departure
    if check_vessel is not None:
        load_vessel(check_vessel)  # exit 2 naming the file and key before any planning
    options = PlanOptions(
        method=method,
        time_step_s=time_step,
        average_speed_mps=speed,
        obstacle_half_width_m=obstacle_width,
        length_padding_m=padding,
        sector_margin_m=sector_margin,
        max_solve_time_s=max_solve_time,
        max_time_s=max_time if max_time is not None else (sc.max_time_s if sc else 0.0),
        docking=dock if dock is not None else (sc.docking if sc else True),
        near_quay_speed_mps=near_quay_speed,
        near_quay_distance_m=near_quay_distance,
    )
    from planner_service.errors import PlanCancelled

    try:
        job = PlanJob(harbour, x0, xf, options, sc, map_file, params if vessel is not None else None, forecast,
                      departure, crossing, traffic_plan)  # fmt: skip
        summary, ok, reason, notes, traj = _plan_outcome(server, job, output, out, plot, timeout)
    except PlanCancelled:  # out of time (A*, the NLP build, the solve) or a server gone quiet: no plan
        retire_earlier_plan(output)
        raise
    if check_vessel is not None and ok:
        from planner_service.checked import check_on_vessel

        summary["check_vessel"] = check_on_vessel(output, check_vessel)
    if as_json:
        typer.echo(dumps(summary))
    else:
        _print_summary(summary, traj.verification, notes)
        if "check_vessel" in summary:
            console.print(check_vessel_table(summary["check_vessel"]))
    if not ok:
        typer.echo(f"dock plan: {reason}", err=True)
        raise typer.Exit(3)


def _crossing(harbour, from_berth, to_berth, start, goal):
    """The berths of `--from-berth`/`--to-berth` on the map (exit 2 for an unknown one, or with
    --start/--goal beside it)."""
    from planner_service.berths import find_berth
    from planner_service.crossing import Crossing

    if from_berth is not None and start is not None:
        raise InputError("--from-berth and --start both set the start: give one")
    if to_berth is not None and goal is not None:
        raise InputError("--to-berth and --goal both set the goal: give one")
    return Crossing(
        find_berth(harbour, from_berth, "--from-berth") if from_berth is not None else None,
        find_berth(harbour, to_berth, "--to-berth") if to_berth is not None else None,
    )


def _check_envelope(params, crossing, forecast, allow: bool, envelope_file=None, harbour=None) -> None:
    """Exit 3 (or warn, with `allow`) when a crossing's forecast lies outside the vessel's envelope:
    the measured one of `envelope_file` (dock envelope), else the estimate: the hold force the
    forecast needs at the goal berth against what the thrusters give towards its quay
    (sim.berth.hold_capacity)."""
    from sim.berth import BerthConfig, hold_capacity

    wind = forecast.wind
    if envelope_file is not None:
        from planner_service.envelope import envelope_limit

        _, outside = envelope_limit(envelope_file, params, harbour, crossing)  # exit 2 for another vessel or map
        text = outside(wind.speed_mps, wind.from_deg)
        text = text and f"the forecast {wind.speed_mps:g} m/s from {wind.from_deg:g} deg: {text}"
    elif crossing.goal is None or wind.speed_mps <= 0.0:
        return
    else:
        need, capacity = hold_capacity(params, crossing.goal.geometry, forecast, BerthConfig().friction)
        text = "" if need <= capacity else (
            f"the hold at {crossing.goal.id} needs {need:.0f} N in the forecast {wind.speed_mps:g} m/s "
            f"from {wind.from_deg:g} deg; {params.name}'s thrusters give {capacity:.0f} N towards the quay"
        )
    if not text:
        return
    if allow:
        typer.echo(f"dock plan: warning: {text} (--allow-outside-envelope)", err=True)
        return
    typer.echo(f"dock plan: {text}: outside the vessel's envelope (--allow-outside-envelope plans it anyway)", err=True)
    raise typer.Exit(3)


def load_traffic_plan(path: Path | None, sc, harbour, departure: float, safety_radius: float, ais_time: float = 0.0):
    """The TrafficPlan of `--traffic` (or the scenario's traffic), departing at `departure` (0: the
    traffic's latest report; `ais_time`: the receive time of AIS sentences without one); None
    without traffic."""
    from planner_service.scenarios import resolve_traffic

    path = resolve_traffic(path) or (sc.traffic_path if sc else None)
    if path is None:
        return None
    from planner_service.avoidance import TrafficPlan
    from sim.traffic.vessels import load_traffic

    departure = departure or (sc.departure_unix if sc else 0.0)
    loaded = load_traffic(path, harbour.origin, at_unix=departure or None, ais_time=ais_time or None)
    for note in loaded.notes:
        typer.echo(f"dock plan: {path}: {note}", err=True)
    tp = TrafficPlan(loaded, departure or loaded.reference_t_unix(), safety_radius)
    tp.validate()
    return tp


@dataclass(frozen=True)
class PlanJob:
    """One plan request as `dock plan` built it, planned in-process or on a server."""

    harbour: object  # the HarbourMap
    start: object  # SI states, or None for a crossing's moored start
    goal: object
    options: object  # PlanOptions
    scenario: object = None  # the Scenario that named it, if any
    map_file: Path | None = None  # an explicit map: travels with a remote request
    params: object = None  # an explicit vessel (None: the bundled one): travels too
    forecast: object = None  # Forecast (None: calm)
    departure_unix: float = 0.0  # 0 = now
    crossing: object = None  # Crossing: the berths left and reached
    traffic: object = None  # TrafficPlan

    @property
    def title(self) -> str:
        return self.scenario.name if self.scenario else "plan"

    def conditions(self):
        from planner_service.crossing import Crossing
        from planner_service.planner import Conditions
        from sim.environment import Forecast

        return Conditions(self.forecast or Forecast(), self.crossing or Crossing(), self.traffic)


def _plan_outcome(server: str | None, job: PlanJob, output: Path, out: Console, plot: Path | None,
                  timeout: float | None) -> PlanOutcome:  # fmt: skip
    """Plan in-process or on a server (see `plan_to_file`, `plan_via_server`)."""
    if server:
        return plan_via_server(server, job, output, out, plot=plot, timeout=timeout)
    return plan_to_file(job, output, out, plot=plot)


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


def write_plan_outputs(
    traj, summary: dict, output: Path, harbour, plot: Path | None, title: str, params=None
) -> dict:
    """Write the trajectory file (or, unconverged, a .failed.json beside it) and the optional plot;
    return the summary with the path written. The same for in-process and remote plans."""
    import numpy as np

    from planner_service.trajectory import state_array, write_trajectory

    summary = dict(summary)
    if summary["converged"]:
        write_trajectory(traj, output)  # written even when unsafe: the report inside says why
        summary["output"] = str(output)
    else:
        rejected = output.with_name(output.name + ".failed.json")
        write_trajectory(traj, rejected)  # the best iterate, never under the requested name
        summary["output"] = str(rejected)
        previous = retire_earlier_plan(output)
        if previous:
            summary["previous"] = str(previous)
    if plot:
        from planner_service.plotting import plot_plan
        from sim.vessel import load_vessel

        x = np.stack([state_array(st) for st in traj.states], axis=1)
        astar = np.array([[p.north, p.east] for p in traj.astar_path]).reshape(-1, 2)
        plot_plan(
            plot,
            harbour,
            params or load_vessel(),
            np.array(traj.t),
            x,
            astar,
            title=f"{title}: {summary['status']}, safe={summary['safe']}",
        )
    return summary


def retire_earlier_plan(output: Path) -> Path | None:
    """A plan from an earlier request must not pass for this one's: on every path where this
    request writes no plan, an existing file under `output` moves to `<output>.previous`."""
    if not output.exists():
        return None
    previous = output.with_name(output.name + ".previous")
    output.replace(previous)
    typer.echo(
        f"dock plan: moved the earlier {output} to {previous}: this request produced no valid plan", err=True
    )
    return previous


class PlanOutcome(NamedTuple):
    """What a plan request produced, in-process or remote."""

    summary: dict  # the JSON summary of `dock plan --json`, with the path written
    ok: bool  # converged and verified safe
    reason: str  # why not, when not ok
    notes: list[str]  # the planner's notes (map simplified, sector grown, ...)
    trajectory: object  # the docking.v1.Trajectory message


def plan_to_file(job: PlanJob, output: Path, out: Console, plot: Path | None = None) -> PlanOutcome:
    """Plan in-process with live progress on `out` and write the outputs (see `PlanOutcome`)."""
    from planner_service.messages import plan_trajectory
    from planner_service.planner import Hooks, keep_freed_memory
    from sim.vessel import load_vessel

    keep_freed_memory()
    sc = job.scenario
    with out.status("planning: A* warm start ...") as status:
        traj, result = plan_trajectory(
            job.params or load_vessel(), job.harbour, job.start, job.goal, job.options, job.conditions(),
            Hooks(progress=PlanProgress(out, status)), scenario=sc.name if sc else "",
            scenario_sha256=sha256_file(sc.path) if sc and sc.path else "", departure_unix=job.departure_unix,
        )  # fmt: skip
    summary = write_plan_outputs(traj, result.summary(), output, job.harbour, plot, job.title, job.params)
    return PlanOutcome(summary, result.ok, result.reason, result.notes, traj)


def plan_via_server(address: str, job: PlanJob, output: Path, out: Console, plot: Path | None = None,
                    timeout: float | None = None) -> PlanOutcome:  # fmt: skip
    """The same as `plan_to_file`, planned by a `dock serve` at `address` with streamed progress;
    an explicit map and vessel travel inline with the request."""
    from planner_service.client import ServiceError, plan_remote
    from planner_service.messages import plan_request_msg, summary_dict

    c = job.conditions()
    request = plan_request_msg(
        job.harbour, job.start, job.goal, job.options, job.scenario.name if job.scenario else "", c.forecast,
        job.departure_unix, c.crossing, c.traffic,
    )  # fmt: skip
    if job.scenario and job.scenario.path:
        request.scenario_sha256 = sha256_file(job.scenario.path)
    if job.map_file is not None:
        request.map_json = Path(job.map_file).read_text()
    if job.params is not None:
        request.vessel_toml = Path(job.params.source).read_text()
    with out.status(f"planning on {address}: queued ...") as status:
        progress = PlanProgress(out, status)

        def on_event(ev):
            kind = ev.WhichOneof("event")
            if kind == "queued":
                status.update(f"planning on {address}: queued (position {ev.queued.position})")
            elif kind == "accepted":
                status.update(f"planning on {address}: {ev.accepted.worker} runs A* ...")
            elif kind == "astar":
                progress("astar", {"waypoints": list(ev.astar.path), "time_s": ev.astar.time_s})
            elif kind == "progress":
                p = ev.progress
                progress(
                    "iteration",
                    {
                        "round": p.round,
                        "iteration": p.iteration,
                        "objective": p.objective,
                        "violation": p.constraint_violation,
                    },
                )

        try:
            response = plan_remote(address, request, on_event, timeout=timeout)
        except ServiceError as exc:
            code = 2 if exc.code.name in ("INVALID_ARGUMENT", "NOT_FOUND") else 1
            if code == 2:
                raise InputError(f"server: {exc.details}") from None
            if exc.code.name == "DEADLINE_EXCEEDED":  # exit 3, as an in-process plan out of time
                from planner_service.errors import PlanTimeLimit

                raise PlanTimeLimit(f"server {address}: no plan within --timeout {timeout:g} s") from None
            raise RuntimeError(f"server {address}: {exc}") from None
    summary = write_plan_outputs(
        response.trajectory, summary_dict(response.summary), output, job.harbour, plot, job.title, job.params
    )
    return PlanOutcome(
        summary, response.ok, response.reason, list(response.trajectory.solver.notes), response.trajectory
    )


def check_vessel_table(report: dict):
    """The plan on its own vessel beside the second one (dock plan --check-vessel)."""
    t = Table(
        title=escape(
            f"the plan on {report['vessel_file']} (sha256 {report['vessel_sha256'][:12]}) beside its own vessel"
        )
    )
    t.add_column("")
    t.add_column("plan's vessel", justify="right")
    t.add_column("check vessel", justify="right")
    for key, label in (
        ("verification_min_clearance_m", "verification: min hull clearance [m]"),
        ("verification_open_loop_drift_m", "verification: open-loop drift [m]"),
        ("closed_loop_min_clearance_m", "closed loop: min hull clearance [m]"),
        ("closed_loop_contacts", "closed loop: contacts"),
        ("final_position_error_m", "closed loop: final position error [m]"),
        ("final_heading_error_deg", "closed loop: final heading error [deg]"),
        ("peak_thrust_demand_n", "closed loop: peak thrust demand [N]"),
    ):
        a, b = report["plan_vessel"][key], report["check_vessel"][key]
        fmt = (
            (lambda v: str(v))
            if key == "closed_loop_contacts"
            else (lambda v: "–" if v is None else f"{v:.2f}")
        )
        t.add_row(escape(label), fmt(a), fmt(b))
    return t


def _print_summary(summary: dict, v, notes) -> None:
    t = Table(title="plan", show_header=False)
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
    for note in notes:
        rows.append(("note", note))
    for k, val in rows:
        t.add_row(escape(k), escape(val))
    console.print(t)


def serve(
    host: str = typer.Option("127.0.0.1", help="Address to bind (loopback unless told otherwise)."),
    port: int = typer.Option(50051, help="Port (0: let the OS choose; the chosen one is printed)."),
    maps: Path = typer.Option(
        None, "--maps", help="Folder of map JSON files, registered by file stem (default: bundled maps/)."
    ),
    workers: int = typer.Option(2, help="Planner worker processes."),
    queue_size: int = typer.Option(
        8, "--queue", help="Requests that may wait for a worker before RESOURCE_EXHAUSTED."
    ),
    grace: float = typer.Option(30.0, help="Seconds in-flight requests may take to finish after SIGTERM."),
    vessel: list[Path] = typer.Option(
        [],
        "--vessel",
        help="Vessel TOML registered by its \\[vessel] name (repeatable; the first is the default).",
    ),
) -> None:
    """Serve the planner over gRPC (docking.v1.DockingPlanner, health, reflection).

    Example: dock serve --port 50051 --workers 2 --vessel identified.toml
    """
    import logging
    import os
    import signal
    import threading

    os.environ.setdefault("GRPC_VERBOSITY", "NONE")  # gRPC's C core would print its own multi-line errors
    from planner_service import MAPS_DIR
    from planner_service.server import start_server

    if not 1 <= workers <= 64:
        raise InputError(f"--workers {workers}: must be in 1..64")
    if not 0 <= queue_size <= 1000:
        raise InputError(f"--queue {queue_size}: must be in 0..1000")
    if not 0 <= port <= 65535:
        raise InputError(f"--port {port}: must be in 0..65535")
    import ipaddress

    try:
        ipaddress.ip_address(host)
    except ValueError:
        if host != "localhost":
            raise InputError(f"--host {host!r}: not an IP address (e.g. 127.0.0.1)") from None
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    running = start_server(host, port, maps or MAPS_DIR, workers, queue_size, vessel)
    print(f"dock serve: listening on {host}:{running.port} with {workers} workers", flush=True)
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    stop.wait()
    print("dock serve: draining in-flight requests ...", flush=True)
    running.stop(grace)
    print("dock serve: stopped", flush=True)
