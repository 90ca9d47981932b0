"""`dock traffic ...`: other vessels, from a traffic file or an AIS receiver log."""

from __future__ import annotations

from pathlib import Path

import typer

from sim.jsonout import dumps

traffic_app = typer.Typer(
    help="Other vessels (dock-traffic/1 JSON or an AIS receiver log).\n\n"
    "Example: dock traffic info s3-crossing-boat.nmea --plan s3.traj.json",
    no_args_is_help=True,
)


@traffic_app.command(
    "info", short_help="Vessels, time span, closest approach to a plan.  e.g. dock traffic info traffic.json"
)
def traffic_info_command(
    traffic_file: Path = typer.Argument(
        ..., help="dock-traffic/1 JSON or an AIS log (NMEA: tag blocks, leading times, $PGHP, type 4 or --ais-time)."
    ),
    plan: Path = typer.Option(
        None, "--plan", help="A trajectory file: each vessel's closest approach to it."
    ),
    map_file: Path = typer.Option(
        None, "--map", help="The map whose frame an AIS log is converted to (default: the bundled map)."
    ),
    depart: str = typer.Option(
        None,
        "--depart",
        help="The moment shown: UNIX seconds or ISO-8601 (default: the plan's, else the latest report).",
    ),
    ais_time: str = typer.Option(
        None,
        "--ais-time",
        help="With an AIS log whose sentences carry no time: the moment they were received (UNIX or ISO-8601).",
    ),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Summarize a traffic file: each vessel's size, position, speed and course at the departure,
    the time span, the sentences an AIS log skipped and, with --plan, the closest approach.

    Examples:
      dock traffic info s3-crossing-boat.traffic.json
      dock traffic info s3-crossing-boat.nmea --plan s3.traj.json --json
      dock traffic info receiver.nmea --ais-time 2025-06-01T12:00:00Z
    """
    from rich.console import Console
    from rich.markup import escape

    from planner_service import DEFAULT_MAP
    from planner_service.avoidance import traffic_info
    from planner_service.maps import load_map
    from planner_service.scenarios import resolve_traffic
    from sim.errors import parse_departure
    from sim.traffic.vessels import load_traffic
    from sim.vessel import hull_outline, load_vessel

    departure = parse_departure(depart)
    received = parse_departure(ais_time, "--ais-time")
    loaded_plan = None
    if plan is not None:
        from planner_service.trajectory import read_trajectory

        loaded_plan = read_trajectory(plan)
    harbour = load_map(map_file or DEFAULT_MAP)
    at = departure or (loaded_plan.message.departure_unix if loaded_plan else 0.0)
    traffic = load_traffic(resolve_traffic(traffic_file), harbour.origin, at_unix=at or None, ais_time=received or None)
    info = traffic_info(traffic, departure, loaded_plan, hull_outline(load_vessel()), harbour.extent)
    if as_json:
        typer.echo(dumps(info))
        return
    console = Console(width=None if typer.get_text_stream("stdout").isatty() else 200)
    console.print(traffic_table(info, traffic_file, with_plan=loaded_plan is not None))
    console.print(
        f"span {info['t_first_unix']:.0f} .. {info['t_last_unix']:.0f} (unix s); sha256 {info['sha256']}"
    )
    if info["sentences"]:
        console.print(f"{info['sentences']} sentences, {info['skipped_sentences']} skipped")
    for note in info["notes"]:
        console.print(escape(f"note: {note}"))


def traffic_table(info: dict, traffic_file, with_plan: bool):
    """`dock traffic info`'s table of the vessels (with a plan: the closest approach and the encounter)."""
    from rich.markup import escape
    from rich.table import Table

    title = f"traffic {traffic_file} ({info['source']}): {len(info['vessels'])} vessels at t = {info['at_unix']:.0f} (unix s)"
    table = Table(title=escape(title))
    cols = [("id", "id", "{}"), ("kind", "kind", "{}"), ("nav_status", "AIS status", "{}"), ("length_m", "length \\[m]", "{:.1f}"),
            ("beam_m", "beam \\[m]", "{:.1f}"), ("north_m", "north \\[m]", "{:.1f}"), ("east_m", "east \\[m]", "{:.1f}"),
            ("speed_mps", "speed \\[m/s]", "{:.2f}"), ("course_deg", "course \\[deg]", "{:.0f}"),
            ("outside_map_m", "outside the map \\[km]", "{:.1f}")]  # fmt: skip
    if with_plan:
        cols += [("closest_approach_m", "closest \\[m]", "{:.1f}"), ("closest_approach_t_s", "at t \\[s]", "{:.1f}"),
                 ("encounter_text", "encounter (ferry's duty, rule)", "{}")]  # fmt: skip
        for row in info["vessels"]:
            e = row["encounter"]
            row["encounter_text"] = e["type"] if e["type"] == "none" else f"{e['type']} ({e['ferry_role']}, rule {e['rule']})"
    for _, header, _ in cols:
        table.add_column(header)
    for row in info["vessels"]:
        table.add_row(*(escape(fmt.format(row[key] / 1000 if key == "outside_map_m" else row[key])) for key, _, fmt in cols))
    return table
