"""The thesis GUI (Ch. 4) in the Rerun viewer: trajectory map, reference monitor, power, metrics,
thrusters — for a trajectory file, a simulation or a sea-trial log.

Series are logged column-wise (`send_columns`) on a `time` timeline (seconds from the start of the
run) and, for logs, a `wall_clock` timeline. 2D views show east to the right and north up (Rerun's
2D y axis points down, so y = -north).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from analytics.analyze import UNITS as METRIC_UNITS
from planner_service.maps import HarbourMap
from sim.frames import body_to_ned
from sim.vessel import FX, FY, POSE, VesselParams, hull_outline

BLUE, RED, GREEN, GREY, TAN, LIGHT = (
    (30, 90, 220),
    (220, 40, 40),
    (30, 170, 60),
    (120, 120, 130),
    (150, 120, 70),
    (90, 160, 255),
)
FORCE_SCALE_N_PER_M = 50.0  # reference monitor: 1 m of arrow per 50 N (moments: per 50 N at half a length)
POWER_WINDOW_S = 90.0  # thesis Fig. 4.7


@dataclass
class ViewData:
    """Everything the views show, from whichever source."""

    name: str
    t: np.ndarray  # s from the start
    pose: np.ndarray | None = None  # (3, K) north, east, heading
    ref: np.ndarray | None = None  # (3, K)
    waypoint: np.ndarray | None = None  # (3,)
    tau: np.ndarray | None = None  # (3, K) X, Y, N
    rpm: np.ndarray | None = None  # (m, K)
    azimuth: np.ndarray | None = None  # (m, K) rad
    power_pct: np.ndarray | None = None
    power_label: str = ""
    metrics: dict[str, np.ndarray] = field(default_factory=dict)
    plan: np.ndarray | None = None  # (3, N+1) planned poses
    plan_t: np.ndarray | None = None
    astar: np.ndarray | None = None  # (k, 2)
    wall_start_ns: int | None = None
    missing: list[str] = field(default_factory=list)
    contacts: list[dict] = field(default_factory=list)  # analytics.berthing events (t_s, north, east, ...)
    ranges: dict[str, np.ndarray] = field(default_factory=dict)  # a crossing's range sensors [m] by name
    phases: list = field(default_factory=list)  # a crossing's [(t_s, phase)]: berth, hold
    source_sha256: str = ""  # of the log or trajectory file: recordings of different files never merge
    # other vessels (sim.traffic.vessels.TrafficVessel), their motion on the clock t + vessel_clock_s, and the
    # safety radius [m] their domains add (sim.traffic.clearance.domain_radius: a plan's add its prediction's 2 sigma, capped)
    vessels: list = field(default_factory=list)
    vessel_clock_s: float = 0.0
    safety_radius_m: float = 0.0
    # each vessel's COLREGs encounter, judged (sim.traffic.colregs: vessel_id, type, ferry_role, rule,
    # tcpa_s on the clock t, passing_side, verdicts): drawn at the CPA
    encounters: list = field(default_factory=list)


def _xy(north, east) -> np.ndarray:
    return np.c_[np.asarray(east), -np.asarray(north)]


def _hull_strips(params: VesselParams, pose: np.ndarray) -> list[np.ndarray]:
    """Per pose: the octagon and a forward triangle, as two closed strips in view coordinates."""
    body = hull_outline(params)
    a, b = params.length_m / 2, params.beam_m / 2
    tri = np.array([[a - 0.2, 0.0], [a - 1.4, -0.5 * b], [a - 1.4, 0.5 * b]])
    n, e, psi = (np.asarray(v, dtype=float) for v in pose)
    rings = []
    for shape in (body, tri):
        rn, re = body_to_ned(np.vstack([shape, shape[:1]]), n, e, psi)
        rings.append(np.stack([re, -rn], axis=-1))  # (K, points, 2) in view coordinates
    return [r for pair in zip(rings[0], rings[1]) for r in pair]


def _time_columns(d: ViewData, idx: np.ndarray | None = None):
    t = d.t if idx is None else d.t[idx]
    cols = [rr.TimeColumn("time", duration=t)]
    if d.wall_start_ns is not None:
        cols.append(
            rr.TimeColumn(
                "wall_clock", timestamp=(d.wall_start_ns + np.round(t * 1e9)).astype("datetime64[ns]")
            )
        )
    return cols


def _strips_over_time(entity: str, d: ViewData, strips: list[np.ndarray], per_row: int, idx, colour) -> None:
    rr.send_columns(
        entity,
        indexes=_time_columns(d, idx),
        columns=[
            *rr.LineStrips2D.columns(strips=strips).partition([per_row] * (len(strips) // per_row)),
            *rr.LineStrips2D.columns(colors=[colour] * len(idx)),
        ],
    )


SERIES_COLOURS = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
]


def _series(entity: str, d: ViewData, values: np.ndarray, label: str = "", colour=None) -> None:
    """A time series, named (with its unit) and coloured once, statically, as a SeriesLines style."""
    ok = np.isfinite(values)
    if ok.any():
        name = label or entity.rsplit("/", 1)[-1]
        rr.log(entity, rr.SeriesLines(names=[name], colors=[colour or SERIES_COLOURS[0]]), static=True)
        rr.send_columns(
            entity,
            indexes=_time_columns(d, np.flatnonzero(ok)),
            columns=rr.Scalars.columns(scalars=values[ok]),
        )


def log_views(
    d: ViewData, params: VesselParams, harbour: HarbourMap | None, obstacles: np.ndarray | None
) -> list[str]:
    """Log every view the data allow into the current recording; returns the entity paths logged."""
    rr.log(
        "info",
        rr.TextDocument(
            f"# {d.name}\n\npower view: {d.power_label or 'none'}\n\nmissing: {', '.join(d.missing) or 'nothing'}",
            media_type=rr.MediaType.MARKDOWN,
        ),
        static=True,
    )
    every = max(int(round(1.0 / max(np.median(np.diff(d.t)), 1e-3))), 1) if len(d.t) > 1 else 1  # ~1 Hz
    slow = np.arange(0, len(d.t), every)
    return [
        *_log_map(d, params, harbour, obstacles),
        *_log_geo(d, harbour, slow),
        *_log_motion(d, params, slow),
        *_log_reference_monitor(d, params, slow),
        *_log_series(d),
        *_log_berth_phase(d),
        *_log_vessels(d, slow),
    ]


VESSEL_COLOUR, DOMAIN_COLOUR = (230, 120, 20), (230, 120, 20, 90)


def _log_vessels(d: ViewData, slow: np.ndarray) -> list[str]:
    """Other vessels: their hulls and safety domains over time (~1 Hz), their (predicted) paths and ids."""
    from sim.traffic.clearance import domain_radius

    if not d.vessels or not len(slow):
        return []
    t = d.t[slow]
    ring = np.linspace(0.0, 2.0 * np.pi, 33)
    for i, v in enumerate(d.vessels):
        clock = d.vessel_clock_s + t
        pos, course = v.position(clock), v.course(clock)
        a, b = v.length_m / 2.0, v.beam_m / 2.0
        north, east = body_to_ned([[a, -b], [a, b], [-a, b], [-a, -b], [a, -b]], pos[:, 0], pos[:, 1], course)
        hulls = np.stack([east, -north], axis=-1)  # view coordinates
        radius = domain_radius(v, clock, d.safety_radius_m) * np.ones(len(clock))  # the planner's domain
        domains = np.stack(
            [pos[:, 1:] + radius[:, None] * np.sin(ring), -(pos[:, :1] + radius[:, None] * np.cos(ring))],
            axis=-1,
        )
        _strips_over_time(f"traffic/vessel_{i}/hull", d, list(hulls), 1, slow, VESSEL_COLOUR)
        _strips_over_time(f"traffic/vessel_{i}/domain", d, list(domains), 1, slow, DOMAIN_COLOUR)
        rr.log(
            f"traffic/vessel_{i}/path",
            rr.LineStrips2D([_xy(pos[:, 0], pos[:, 1])], colors=[VESSEL_COLOUR], radii=0.05),
            static=True,
        )
        rr.log(
            f"traffic/vessel_{i}/id",
            rr.Points2D(_xy(pos[:1, 0], pos[:1, 1]), labels=[v.id], colors=[VESSEL_COLOUR]),
            static=True,
        )
        for e in (e for e in d.encounters if e.get("vessel_id") == v.id and e.get("type") != "none"):
            _log_encounter(f"traffic/vessel_{i}/encounter", d, v, e)
    return ["traffic"]


def encounter_label(e: dict) -> str:
    """One line for an encounter: its type, the ferry's duty, the side she passed on, the verdicts."""
    verdicts = ", ".join(f"rule {k} {v}" for k, v in sorted(e.get("verdicts", {}).items()))
    side = f", passed on the ferry's {e['passing_side']}" if e.get("passing_side") else ""
    duty = f"the ferry {e.get('ferry_role', 'none')} (rule {e.get('rule', '')})"
    return f"{e.get('type', 'none')}: {duty}{side}" + (f"; {verdicts}" if verdicts else "")


def _log_encounter(path: str, d: ViewData, vessel, e: dict) -> None:
    """The encounter at its CPA: the line from the ferry to her, labelled with its type and side."""
    if d.pose is None or not len(d.t):
        return
    k = int(np.clip(np.searchsorted(d.t, float(e.get("tcpa_s", 0.0))), 0, len(d.t) - 1))
    her = vessel.position(np.array([d.vessel_clock_s + d.t[k]]))[0]
    ends = np.vstack([_xy(d.pose[0, k], d.pose[1, k]), _xy(her[0], her[1])])
    colour = (200, 40, 40) if any(v != "kept" for v in e.get("verdicts", {}).values()) else (40, 160, 60)
    rr.log(path, rr.LineStrips2D([ends], colors=[colour], radii=0.15, labels=[encounter_label(e)]), static=True)


def _log_berth_phase(d: ViewData) -> list[str]:
    """A crossing's range sensors (one plot) and its phases as a text log on the timeline."""
    logged = []
    for k, (name, values) in enumerate(d.ranges.items()):
        _series(
            f"berth/range/{name}", d, values, f"range {name} [m]", SERIES_COLOURS[k % len(SERIES_COLOURS)]
        )
        logged.append(f"berth/range/{name}")
    for t_s, phase in d.phases:
        rr.set_time("time", duration=float(t_s))
        rr.log("berth/phase", rr.TextLog(f"phase: {phase}"))
    if d.phases:
        logged.append("berth/phase")
    return logged


def _log_berths(harbour: HarbourMap, params: VesselParams, area) -> list[str]:
    """The berths in view: their fenders (red) and the hull moored at each, named."""
    from shapely.geometry import Point

    berths = [b for b in harbour.berths if area.intersects(Point(b.north, b.east))]
    if not berths:
        return []
    fenders = [np.vstack([f, f[:1]]) for f in (b.geometry.fender_polygon() for b in berths)]
    strips = [_xy(f[:, 0], f[:, 1]) for f in fenders]
    rr.log("map/berths/fenders", rr.LineStrips2D(strips, colors=[RED], radii=0.1), static=True)
    poses = np.array([b.moored_state[:3] for b in berths]).T
    rr.log(
        "map/berths/moored",
        rr.LineStrips2D(_hull_strips(params, poses), colors=[GREY], radii=0.05),
        static=True,
    )
    names = rr.Points2D(_xy(poses[0], poses[1]), labels=[b.id for b in berths], colors=[RED], radii=0.2)
    rr.log("map/berths/names", names, static=True)
    return ["map/berths"]


def _log_map(d: ViewData, params: VesselParams, harbour: HarbourMap | None, obstacles) -> list[str]:
    """The static map: land around the run, obstacle rectangles, A* path, plan, goal, contacts."""
    logged: list[str] = []
    points = [p for p in (d.pose, d.ref, d.plan) if p is not None]
    if points:
        allp = np.hstack([p[:2] for p in points])
        lo, hi = allp.min(axis=1) - 60.0, allp.max(axis=1) + 60.0
    if harbour is not None and points:
        from shapely.geometry import box

        area = box(lo[0], lo[1], hi[0], hi[1])
        strips = []
        for poly in harbour.polygons_near(area, 0.0):
            part = poly.shape.intersection(area.buffer(100.0))
            for g in getattr(part, "geoms", [part]):
                if g.geom_type == "Polygon":
                    ring = np.asarray(g.exterior.coords)
                    strips.append(_xy(ring[:, 0], ring[:, 1]))
        rr.log("map/land", rr.LineStrips2D(strips, colors=[TAN], radii=0.15), static=True)
        logged.append("map/land")
        logged += _log_berths(harbour, params, area)
    if obstacles is not None and len(obstacles):
        from planner_service.obstacles import rect_corners

        rings = [np.vstack([c, c[:1]]) for c in rect_corners(obstacles)]
        rr.log(
            "map/obstacles",
            rr.LineStrips2D([_xy(r[:, 0], r[:, 1]) for r in rings], colors=[GREY], radii=0.05),
            static=True,
        )
        logged.append("map/obstacles")
    if d.astar is not None and len(d.astar):
        rr.log(
            "map/astar",
            rr.LineStrips2D([_xy(d.astar[:, 0], d.astar[:, 1])], colors=[LIGHT], radii=0.1),
            static=True,
        )
        logged.append("map/astar")
    if d.plan is not None:
        rr.log(
            "map/plan", rr.LineStrips2D([_xy(d.plan[0], d.plan[1])], colors=[RED], radii=0.08), static=True
        )
        logged.append("map/plan")
    if d.waypoint is not None:
        rr.log(
            "map/goal",
            rr.LineStrips2D(_hull_strips(params, d.waypoint[:, None]), colors=[GREEN], radii=0.06),
            static=True,
        )
        logged.append("map/goal")
    if d.contacts:  # where the hull touched land, labelled with the impact speed
        rr.log(
            "map/contacts",
            rr.Points2D(
                [_xy(c["north"], c["east"])[0] for c in d.contacts],
                colors=[RED],
                radii=0.4,
                labels=[f"contact {c['impact_speed_mps']:.2f} m/s" for c in d.contacts],
            ),
            static=True,
        )
        logged.append("map/contacts")
    return logged


def _log_geo(d: ViewData, harbour: HarbourMap | None, slow: np.ndarray) -> list[str]:
    """The same map on real tiles (a MapView): land, plan, track, goal and the vessel over time as
    latitude/longitude, from NED at the map's geodetic origin (pymap3d). Needs the map: without it
    the frame's origin is unknown."""
    if harbour is None or (d.pose is None and d.plan is None):
        return []
    import pymap3d

    lat0, lon0 = harbour.origin

    def lat_lon(north, east) -> np.ndarray:
        lat, lon, _ = pymap3d.ned2geodetic(np.asarray(north), np.asarray(east), 0.0, lat0, lon0, 0.0)
        return np.c_[lat, lon]

    logged = []
    points = np.hstack([p[:2] for p in (d.pose, d.ref, d.plan) if p is not None])
    lo, hi = points.min(axis=1) - 60.0, points.max(axis=1) + 60.0
    from shapely.geometry import box

    area = box(lo[0], lo[1], hi[0], hi[1])
    rings = []
    for poly in harbour.polygons_near(area, 0.0):
        part = poly.shape.intersection(area.buffer(100.0))
        for g in getattr(part, "geoms", [part]):
            if g.geom_type == "Polygon":
                ring = np.asarray(g.exterior.coords)
                rings.append(lat_lon(ring[:, 0], ring[:, 1]))
    if rings:
        rr.log(
            "geo/land",
            rr.GeoLineStrings(lat_lon=rings, colors=[TAN], radii=rr.Radius.ui_points(1.5)),
            static=True,
        )
        logged.append("geo/land")
    for entity, poses, colour in (("geo/plan", d.plan, RED), ("geo/track", d.pose, BLUE)):
        if poses is not None:
            rr.log(
                entity,
                rr.GeoLineStrings(
                    lat_lon=[lat_lon(poses[0], poses[1])], colors=[colour], radii=rr.Radius.ui_points(2.0)
                ),
                static=True,
            )
            logged.append(entity)
    if d.waypoint is not None:
        rr.log(
            "geo/goal",
            rr.GeoPoints(
                lat_lon=lat_lon([d.waypoint[0]], [d.waypoint[1]]),
                colors=[GREEN],
                radii=rr.Radius.ui_points(6.0),
            ),
            static=True,
        )
        logged.append("geo/goal")
    if d.pose is not None:
        rr.send_columns(
            "geo/vessel",
            indexes=_time_columns(d, slow),
            columns=rr.GeoPoints.columns(
                positions=lat_lon(d.pose[0, slow], d.pose[1, slow]),
                colors=[BLUE] * len(slow),
                radii=[rr.Radius.ui_points(5.0)] * len(slow),
            ),
        )
        logged.append("geo/vessel")
    return logged


def _log_motion(d: ViewData, params: VesselParams, slow: np.ndarray) -> list[str]:
    """The vessel and its reference over time on the map (~1 Hz hulls), and the route still ahead."""
    logged: list[str] = []
    if d.pose is not None:
        rr.log(
            "map/track", rr.LineStrips2D([_xy(d.pose[0], d.pose[1])], colors=[BLUE], radii=0.05), static=True
        )
        _strips_over_time("map/vessel", d, _hull_strips(params, d.pose[:, slow]), 2, slow, BLUE)
        logged += ["map/track", "map/vessel"]
    if d.ref is not None:
        _strips_over_time("map/reference", d, _hull_strips(params, d.ref[:, slow]), 2, slow, RED)
        logged.append("map/reference")
        route = d.plan if d.plan is not None else d.ref
        route_t = d.plan_t if d.plan is not None else d.t
        stride = max(len(route_t) // 200, 1)  # at most ~200 points a strip: an hour of 10 Hz is 36 000
        route, route_t = route[:, ::stride], route_t[::stride]
        remaining = []
        for k in slow:
            j = int(np.searchsorted(route_t, d.t[k]))
            rest = route[:, j:] if j < route.shape[1] - 1 else route[:, -2:]
            remaining.append(_xy(rest[0], rest[1]))
        _strips_over_time("map/remaining", d, remaining, 1, slow, RED)
        logged.append("map/remaining")
    return logged


def _log_reference_monitor(d: ViewData, params: VesselParams, slow: np.ndarray) -> list[str]:
    """The reference monitor (thesis §4.1): reference-centred, NED and body-frame variants."""
    logged: list[str] = []
    if d.pose is not None and d.ref is not None:
        dn, de = d.pose[0] - d.ref[0], d.pose[1] - d.ref[1]
        cr, sr = np.cos(d.ref[2]), np.sin(d.ref[2])
        surge, sway = cr * dn + sr * de, -sr * dn + cr * de
        yaw = np.degrees(np.remainder(d.pose[2] - d.ref[2] + np.pi, 2 * np.pi) - np.pi)
        for k, (name, values, label) in enumerate(
            (
                ("surge_m", surge, "surge deviation [m]"),
                ("sway_m", sway, "sway deviation [m]"),
                ("yaw_deg", yaw, "heading deviation [deg]"),
            )
        ):
            _series(f"monitor/deviation/{name}", d, values, label, SERIES_COLOURS[k])
        logged.append("monitor/deviation")
        for frame in ("ned", "body"):
            rel_pose = (
                np.vstack([dn, de, d.pose[2] - d.ref[2]])
                if frame == "body"
                else np.vstack([dn, de, d.pose[2]])
            )
            if frame == "body":  # rotate into the reference's body frame
                rel_pose[0], rel_pose[1] = surge, sway
            zero_ref = np.vstack(
                [np.zeros(len(d.t)), np.zeros(len(d.t)), np.zeros(len(d.t)) if frame == "body" else d.ref[2]]
            )
            _strips_over_time(
                f"monitor/{frame}/reference", d, _hull_strips(params, zero_ref[:, slow]), 2, slow, RED
            )
            _strips_over_time(
                f"monitor/{frame}/vessel", d, _hull_strips(params, rel_pose[:, slow]), 2, slow, BLUE
            )
            if d.waypoint is not None:
                wn, we = d.waypoint[0] - d.ref[0, slow], d.waypoint[1] - d.ref[1, slow]
                wpsi = np.full(len(slow), d.waypoint[2])
                if frame == "body":
                    c, s = cr[slow], sr[slow]
                    wn, we, wpsi = c * wn + s * we, -s * wn + c * we, wpsi - d.ref[2, slow]
                _strips_over_time(
                    f"monitor/{frame}/waypoint",
                    d,
                    _hull_strips(params, np.vstack([wn, we, wpsi])),
                    2,
                    slow,
                    GREEN,
                )
            if d.tau is not None:
                psi = rel_pose[2][slow]
                c, s = np.cos(psi), np.sin(psi)
                X, Y, N = d.tau[:, slow]
                fn, fe = (c * X - s * Y) / FORCE_SCALE_N_PER_M, (s * X + c * Y) / FORCE_SCALE_N_PER_M
                origin = _xy(rel_pose[0][slow], rel_pose[1][slow])
                bow = _xy(
                    rel_pose[0][slow] + c * params.length_m / 2, rel_pose[1][slow] + s * params.length_m / 2
                )
                m = N / (params.length_m / 2) / FORCE_SCALE_N_PER_M  # the moment as a force at the bow
                rr.send_columns(
                    f"monitor/{frame}/force",
                    indexes=_time_columns(d, slow),
                    columns=rr.Arrows2D.columns(
                        origins=origin, vectors=np.c_[fe, -fn], colors=[(250, 150, 0)] * len(slow)
                    ),
                )
                rr.send_columns(
                    f"monitor/{frame}/moment",
                    indexes=_time_columns(d, slow),
                    columns=rr.Arrows2D.columns(
                        origins=bow, vectors=np.c_[c * m, s * m], colors=[(160, 60, 200)] * len(slow)
                    ),
                )
            logged.append(f"monitor/{frame}")
    return logged


def _log_series(d: ViewData) -> list[str]:
    """Power, each metric in its own plot, thruster speeds and azimuths."""
    logged: list[str] = []
    if d.power_pct is not None:
        _series(
            "power/percent_of_max",
            d,
            d.power_pct,
            f"{d.power_label or 'power'} [% of max]",
            SERIES_COLOURS[1],
        )
        logged.append("power/percent_of_max")
    for k, (name, values) in enumerate(d.metrics.items()):
        _series(
            f"metrics/{name}",
            d,
            values,
            f"{name} [{METRIC_UNITS.get(name, '-')}]",
            SERIES_COLOURS[k % len(SERIES_COLOURS)],
        )
        logged.append(f"metrics/{name}")
    for label, arr, scale in (("rpm", d.rpm, 1.0), ("azimuth_deg", d.azimuth, 180 / np.pi)):
        if arr is not None:
            for i, row in enumerate(arr):
                unit = "rpm" if label == "rpm" else "deg"
                _series(
                    f"thrusters/{i + 1}/{label}",
                    d,
                    row * scale,
                    f"thruster {i + 1} {label.split('_')[0]} [{unit}]",
                    SERIES_COLOURS[i % len(SERIES_COLOURS)],
                )
            logged.append(f"thrusters/*/{label}")
    return logged


def blueprint(d: ViewData) -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Tabs(
            rrb.Horizontal(
                rrb.Spatial2DView(name="Map (NED)", origin="map"),
                rrb.MapView(name="Map (tiles)", origin="geo", zoom=16.0),
                name="Map",
            ),
            rrb.Horizontal(
                rrb.Spatial2DView(name="Reference monitor (NED)", origin="monitor/ned"),
                rrb.Spatial2DView(name="Reference monitor (body)", origin="monitor/body"),
                rrb.TimeSeriesView(name="Deviations", origin="monitor/deviation"),
                name="Reference monitor",
            ),
            rrb.TimeSeriesView(
                name="Power",
                origin="power",
                time_ranges=rrb.VisibleTimeRange(
                    "time",
                    start=rrb.TimeRangeBoundary.cursor_relative(seconds=-POWER_WINDOW_S),
                    end=rrb.TimeRangeBoundary.cursor_relative(),
                ),
            ),
            rrb.Grid(
                *[rrb.TimeSeriesView(name=name, origin=f"metrics/{name}") for name in d.metrics],
                name="Metrics",
            )
            if d.metrics
            else rrb.TimeSeriesView(
                name="Metrics", origin="metrics"
            ),  # each metric in its own plot: scales differ 10^4
            rrb.TimeSeriesView(name="Thrusters", origin="thrusters"),
            rrb.TextDocumentView(name="Info", origin="info"),
        ),
        collapse_panels=False,
    )


def record(
    d: ViewData, params, harbour, obstacles, rrd: Path | None = None, spawn: bool = False, port: int = 9876
) -> list[str]:
    """Log the views into an .rrd file and/or a viewer spawned on 127.0.0.1."""
    # one recording per source file: two views of s2.mcap from different folders do not merge
    recording = f"{d.name}-{d.source_sha256[:12]}" if d.source_sha256 else d.name
    rec = rr.RecordingStream("ferry-dock", recording_id=recording)
    with rec:
        if spawn:
            spawn_viewer(port)
            rr.connect_grpc(f"rerun+http://127.0.0.1:{port}/proxy", default_blueprint=blueprint(d))
        if rrd is not None:
            rr.save(str(rrd), default_blueprint=blueprint(d))
        logged = log_views(d, params, harbour, obstacles)
        rec.flush()
    rec.disconnect()
    return logged


def spawn_viewer(port: int = 9876) -> None:
    """Start the viewer bound to 127.0.0.1 only (the SDK's own spawn listens on every interface)."""
    import shutil
    import subprocess
    import sys
    import time

    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    subprocess.Popen(
        [exe, "--bind", "127.0.0.1", "--port", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    time.sleep(1.0)


METRIC_SERIES = ("E_elec_kJ", "E_mech", "IAE", "IAEW", "DNO_m", "C", "AWT")


def from_trajectory(loaded, params: VesselParams, name: str) -> ViewData:
    """A plan as the vessel would fly it exactly: planned poses are both vessel and reference."""
    from sim.electrical import mech_power_index
    from sim.vessel import tau_from_forces

    t, x, u = loaded.t, loaded.x, loaded.u
    u_nodes = np.c_[u, u[:, -1:]]  # inputs are held over intervals; repeat the last for the end node
    tau = np.array(tau_from_forces(params, [u_nodes[i] for i in range(u.shape[0])]))
    thrust = np.hypot(u_nodes[FX], u_nodes[FY])
    rpm = np.vstack([th.rpm_for_thrust(thrust[i]) for i, th in enumerate(params.thrusters)])
    azimuth = np.arctan2(u_nodes[FY], u_nodes[FX])
    max_rpm = np.array([th.max_rpm for th in params.thrusters])
    msg = loaded.message
    astar = np.array([[p.north, p.east] for p in msg.astar_path]).reshape(-1, 2)
    return ViewData(
        name=name,
        t=t,
        pose=x[POSE],
        ref=x[POSE],
        waypoint=x[POSE, -1],
        tau=tau,
        rpm=rpm,
        azimuth=azimuth,
        power_pct=100.0 * mech_power_index(rpm, max_rpm) / len(max_rpm),
        power_label="planned shaft power",
        plan=x[POSE],
        plan_t=t,
        astar=astar,
        missing=["measured pose (a plan shows the planned one)", "electrical power"],
        source_sha256=getattr(loaded, "sha256", ""),
        **_planned_traffic(msg),
    )


def _planned_traffic(msg) -> dict:
    """ViewData's vessel fields for the traffic a plan recorded (its predictions)."""
    if not msg.HasField("traffic"):
        return {}
    from planner_service.messages import traffic_from_msg

    tp = traffic_from_msg(msg.traffic, msg.departure_unix, "the plan's traffic")
    if tp is None:
        return {}
    from google.protobuf.json_format import MessageToDict

    return {
        "vessels": list(tp.traffic.vessels),
        "vessel_clock_s": tp.departure_unix,
        "safety_radius_m": tp.safety_radius_m,
        "encounters": [MessageToDict(e, preserving_proto_field_name=True) for e in msg.verification.encounters],
    }


def from_analysis(a, params: VesselParams, name: str) -> ViewData:
    """An analysed log: pose, reference, commands, thrusters, power and the metrics over time."""
    from sim.electrical import mech_power_index

    s = a.series
    pose = np.vstack([s["north"], s["east"], s["heading"]]) if "north" in s else None
    ref = np.vstack([s["ref_north"], s["ref_east"], s["ref_heading"]]) if "ref_north" in s else None
    max_rpm = np.array([th.max_rpm for th in params.thrusters])
    power, label = None, ""
    if "P_elec_W" in s:
        p_max = sum(th.k_power * th.max_rpm**3 for th in params.thrusters) / params.drive_efficiency
        power, label = 100.0 * s["P_elec_W"] / p_max, "electrical power"
    elif "rpm" in s and len(s["rpm"]) == len(max_rpm):
        power, label = 100.0 * mech_power_index(s["rpm"], max_rpm) / len(max_rpm), "shaft power from rpm"
    missing = list(a.signals["missing"]) + [f"metric {k}: {v}" for k, v in a.unavailable.items()]
    return ViewData(
        name=name,
        t=a.t,
        pose=pose,
        ref=ref,
        waypoint=s.get("waypoint"),
        tau=s.get("tau"),
        rpm=s.get("rpm"),
        azimuth=s.get("azimuth"),
        power_pct=power,
        power_label=label,
        metrics={k: s[k] for k in METRIC_SERIES if k in s},
        wall_start_ns=int(a.run["start_ns"]) if a.run.get("start_ns") is not None else None,
        missing=missing,
        contacts=list(a.contacts),
        source_sha256=str(a.run.get("sha256") or ""),
        ranges={
            k[len("range_") : -len("_m")]: v
            for k, v in s.items()
            if k.startswith("range_") and k.endswith("_m")
        },
        phases=list(s.get("berth_phases", [])),
        vessels=[v for v, _ in s.get("vessels", [])],
        safety_radius_m=float(s.get("vessel_safety_radius_m", 0.0)),
        encounters=list(a.encounters),
    )


def obstacles_for(d: ViewData, harbour: HarbourMap | None) -> np.ndarray | None:
    """The obstacle rectangles of the area the data cover (thesis §3.2 defaults), fence excluded."""
    from planner_service.obstacles import land_rectangles_around

    pts = [p[:2].T for p in (d.pose, d.ref, d.plan) if p is not None]
    if harbour is None or not pts:
        return None
    return land_rectangles_around(harbour, np.vstack(pts))


class LiveView:
    """Streams the vessel and reference poses to a Rerun viewer (127.0.0.1) while simulating."""

    def __init__(self, params, name: str, every_s: float = 0.5):
        self.rr, self.params, self.every, self.next_t = rr, params, every_s, 0.0
        spawn_viewer()
        rr.init("ferry-dock", recording_id=f"{name}-live")
        rr.connect_grpc("rerun+http://127.0.0.1:9876/proxy")

    def __call__(self, t, state, ref_pose, tau) -> None:
        if t < self.next_t:
            return
        self.next_t = t + self.every
        self.rr.set_time("time", duration=t)
        self.rr.log(
            "live/vessel", self.rr.LineStrips2D(_hull_strips(self.params, state[POSE, None]), colors=[BLUE])
        )
        self.rr.log(
            "live/reference",
            self.rr.LineStrips2D(_hull_strips(self.params, np.asarray(ref_pose)[:, None]), colors=[RED]),
        )
