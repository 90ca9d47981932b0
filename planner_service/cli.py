"""planner_service's subcommands: `dock map ...` (and `dock plan`, added with the planner)."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from planner_service import DEFAULT_MAP
from planner_service.maps import PIREN_ORIGIN, from_geojson, load_map, parse_origin, save_map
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


@map_app.command("info", short_help="Polygon and vertex counts, extent, land area.  e.g. dock map info maps/trondheim.json")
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


@map_app.command("show", short_help="Draw a map to PNG.  e.g. dock map show maps/trondheim.json -o map.png --around -460,-330 --radius 80")
def map_show(
    map_file: Path = typer.Argument(DEFAULT_MAP, help="Map JSON or GeoJSON."),
    output: Path = typer.Option(..., "-o", "--output", help="PNG file to write."),
    around: str = typer.Option(None, "--around", help="Centre N,E [m] of the view."),
    radius: float = typer.Option(None, "--radius", help="Half-size [m] of the view (with --around)."),
    labels: bool = typer.Option(False, "--labels", help="Write polygon ids."),
) -> None:
    """Draw the map (east right, north up).

    Example: dock map show maps/trondheim.json -o map.png --around -460,-330 --radius 80
    """
    from planner_service.plotting import draw_map, new_figure, save_figure

    harbour = load_map(map_file)
    centre = _parse_pair(around, "--around") if around else None
    if (centre is None) != (radius is None):
        raise InputError("--around and --radius go together")
    if radius is not None and not radius > 0:
        raise InputError(f"--radius {radius}: must be > 0")
    fig, ax = new_figure()
    draw_map(ax, harbour, centre, radius, labels=labels)
    ax.set_title(f"{harbour.name} ({harbour.frame} NED frame)")
    save_figure(fig, output)
    typer.echo(f"wrote {output}")


@map_app.command("import", short_help="Convert lon/lat GeoJSON to a map JSON.  e.g. dock map import harbour.geojson -o maps/x.json")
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
    from planner_service.maps import sha256_file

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
