"""Docking scenarios (scenarios/*.toml): a map, a start state, a goal state and a time limit.

Files state headings in degrees and yaw rates in deg/s (a user-facing edge, docs/design.md §3); the
`Scenario` holds SI states [north, east, heading(rad), u, v, r(rad/s)].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from shapely.geometry import Point

from planner_service.maps import HarbourMap, load_map
from sim.errors import InputError, read_toml

STATE_FIELDS = ("north", "east", "heading_deg", "u", "v", "r_dps")
MAX_COORD_M = 1.0e6  # a NED coordinate beyond 1000 km is not a harbour position
MAX_SPEED_MPS = 5.0
MAX_YAW_RATE_DPS = 60.0


@dataclass(frozen=True)
class Scenario:
    name: str
    title: str
    map_path: Path
    start: np.ndarray  # SI state (6,)
    goal: np.ndarray  # SI state (6,)
    max_time_s: float
    docking: bool
    notes: str
    path: Path | None = None
    thesis_table: str = ""
    traffic_path: Path | None = None  # other vessels (sim.traffic), relative to the scenario in the file
    departure_unix: float = 0.0  # the plan's t = 0 against the traffic's clock (0: now / the traffic's)
    true_traffic_path: Path | None = None  # how the vessels really move (the simulator's truth)


def state_from_values(values, where: str) -> np.ndarray:
    """Validate [north, east, heading_deg, u, v, r_dps] (missing velocities = 0) into an SI state."""
    vals = list(values)
    if len(vals) not in (3, 6):
        raise InputError(f"{where}: expected N,E,HDG or N,E,HDG,U,V,R, got {len(vals)} values")
    vals = vals + [0.0] * (6 - len(vals))
    out = []
    for name, raw in zip(STATE_FIELDS, vals):
        try:
            x = float(raw)
        except (TypeError, ValueError):
            raise InputError(f"{where}.{name}: {raw!r} is not a number") from None
        if not math.isfinite(x):
            raise InputError(f"{where}.{name}: must be finite, got {raw!r}")
        out.append(x)
    n, e, hdg, u, v, r = out
    if abs(n) > MAX_COORD_M or abs(e) > MAX_COORD_M:
        raise InputError(f"{where}: position ({n}, {e}) is out of bounds (|coordinate| <= {MAX_COORD_M:g} m)")
    if abs(hdg) > 720.0:
        raise InputError(f"{where}.heading_deg: {hdg} is out of bounds (|heading| <= 720 deg)")
    if max(abs(u), abs(v)) > MAX_SPEED_MPS:
        raise InputError(f"{where}: speed ({u}, {v}) m/s is out of bounds (<= {MAX_SPEED_MPS} m/s)")
    if abs(r) > MAX_YAW_RATE_DPS:
        raise InputError(f"{where}.r_dps: {r} is out of bounds (<= {MAX_YAW_RATE_DPS} deg/s)")
    heading = math.remainder(math.radians(hdg), 2.0 * math.pi)
    return np.array([n, e, heading, u, v, math.radians(r)])


def parse_state(text: str, option: str) -> np.ndarray:
    """Parse a CLI state 'N,E,HDG[,U,V,R]' (degrees, deg/s)."""
    parts = [p.strip() for p in str(text).split(",")]
    return state_from_values(parts, option)


def _state_table(doc: dict, key: str, where: str) -> np.ndarray:
    table = doc.get(key)
    if not isinstance(table, dict):
        raise InputError(f"{where}: missing [{key}] table")
    for k in ("north", "east", "heading_deg"):
        if k not in table:
            raise InputError(f"{where}: [{key}] lacks {k}")
    unknown = set(table) - set(STATE_FIELDS)
    if unknown:
        raise InputError(f"{where}: [{key}] has unknown field(s) {', '.join(sorted(unknown))}")
    return state_from_values([table.get(k, 0.0) for k in STATE_FIELDS], f"{where}:{key}")


def _bool(value, where: str) -> bool:
    if not isinstance(value, bool):
        raise InputError(f"{where} must be true or false (a TOML boolean), got {value!r}")
    return value


def resolve_scenario(path: str | Path) -> Path:
    """`path`, or the bundled scenario it names (`s3` or `s3.toml`, no folder) when there is no such
    file here: so an installed tool plans the bundled scenarios from any folder. Only the names of
    the bundled files are matched; nothing is joined onto a path from the text."""
    path = Path(path)
    if path.exists() or path.parent != Path("."):
        return path
    from planner_service import SCENARIOS_DIR

    bundled = {f.name: f for f in SCENARIOS_DIR.glob("*.toml")}
    return bundled.get(path.name) or bundled.get(f"{path.name}.toml") or path


def resolve_traffic(path: str | Path | None) -> Path | None:
    """`path`, or the bundled traffic file it names (a scenario's `.traffic.json`, `.truth.json` or
    `.nmea`, by file name only) when there is no such file here."""
    if path is None:
        return None
    path = Path(path)
    if path.exists() or path.parent != Path("."):
        return path
    from planner_service import SCENARIOS_DIR

    bundled = {f.name: f for f in SCENARIOS_DIR.iterdir() if f.suffix in (".json", ".nmea")}
    return bundled.get(path.name, path)


def load_scenario(path: str | Path) -> Scenario:
    path = resolve_scenario(path)
    if not path.exists():
        from planner_service import SCENARIOS_DIR

        names = ", ".join(sorted(f.stem for f in SCENARIOS_DIR.glob("*.toml")))
        raise InputError(f"{path}: scenario file not found (or name a bundled one: {names})")
    doc = read_toml(path, "scenario file")
    where = str(path)
    if "map" not in doc:
        raise InputError(f"{where}: missing 'map' (path of the harbour map, relative to the scenario)")
    try:
        max_time = float(doc.get("max_time_s", float("nan")))
    except (TypeError, ValueError):
        max_time = float("nan")
    if not (math.isfinite(max_time) and 0.0 < max_time <= 3600.0):
        raise InputError(f"{where}: max_time_s must be a number in (0, 3600] s")
    return Scenario(
        name=str(doc.get("name", path.stem)),
        title=str(doc.get("title", "")),
        map_path=(path.parent / str(doc["map"])).resolve(),
        start=_state_table(doc, "start", where),
        goal=_state_table(doc, "goal", where),
        max_time_s=max_time,
        docking=_bool(doc.get("docking", False), f"{where}: docking"),
        notes=str(doc.get("notes", "")),
        path=path,
        thesis_table=str(doc.get("thesis_table", "")),
        traffic_path=(path.parent / str(doc["traffic"])).resolve() if "traffic" in doc else None,
        departure_unix=_departure(doc, where),
        true_traffic_path=(path.parent / str(doc["true_traffic"])).resolve()
        if "true_traffic" in doc
        else None,
    )


def _departure(doc: dict, where: str) -> float:
    from sim.errors import check_departure

    value = doc.get("depart_unix", 0.0)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where}: depart_unix must be seconds since the Unix epoch, got {value!r}")
    return check_departure(float(value), f"{where}: depart_unix") if value else 0.0


def check_in_water(harbour: HarbourMap, state: np.ndarray, label: str) -> float:
    """Raise if the state's position is inside land; return its clearance to land [m]."""
    n, e = float(state[0]), float(state[1])
    poly = harbour.polygon_at(n, e)
    if poly is not None:
        depth = poly.shape.exterior.distance(Point(n, e))
        raise InputError(
            f"{label} ({n:.2f}, {e:.2f}) is inside land polygon {poly.id} ({poly.kind}), "
            f"{depth:.2f} m from its edge"
        )
    return harbour.clearance(Point(n, e))[0]


def load_checked(path: str | Path) -> tuple[Scenario, HarbourMap, dict]:
    """Load a scenario and its map, check start and goal are in water; return clearances too."""
    sc = load_scenario(path)
    harbour = load_map(sc.map_path)
    clearance = {
        "start_m": check_in_water(harbour, sc.start, f"{sc.path}: start"),
        "goal_m": check_in_water(harbour, sc.goal, f"{sc.path}: goal"),
    }
    return sc, harbour, clearance
