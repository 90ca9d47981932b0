"""From an ingested run to the docking metrics: load signals by the topic map, filter, compute.

A metric whose inputs are missing is unavailable with the reason; the others are still computed.
All series are put on the pose's time base, t = 0 at the first pose sample.
"""

from __future__ import annotations

import datetime as dt
import json
from dataclasses import dataclass, field

import numpy as np

from analytics import metrics as M
from analytics.berthing import berthing_metrics, gentle, logged_crossing_metrics
from analytics.electrical import (
    PLAUSIBILITY_FACTOR,
    RANGES,
    TURNING_RPM,
    choose_channel,
    plausibility,
    shaft_estimate_w,
)
from analytics.ingest import run_sql
from analytics.sql import ident
from analytics.tables import METRIC_KEYS, METRIC_UNITS  # noqa: F401 - METRIC_KEYS re-exported
from analytics.topicmap import Fetch, TopicMap, database_fetch, fetch_series, thruster_indices
from analytics.window import Window, parse_window  # noqa: F401 - re-exported
from planner_service.maps import HarbourMap
from planner_service.obstacles import land_rectangles_around
from planner_service.verify import hull_clearance
from sim.names import CROSSING_KEYS
from sim.vessel import NU, VesselParams

UNITS = {  # the metrics table's units: the tables' own, a few spelled out
    **METRIC_UNITS,
    "E_mech": "s (full-speed equivalent)",
    "IAEW": "s kJ",
    "contacts": "events",
    "contacts_outside_berth": "events",
}
BERTHING_KEYS = ("contacts", "impact_speed_max_mps", "berthing_speed_mps")


@dataclass
class RunAnalysis:
    run: dict
    t: np.ndarray
    series: dict[str, np.ndarray] = field(default_factory=dict)
    metrics: dict[str, float | None] = field(default_factory=dict)
    unavailable: dict[str, str] = field(default_factory=dict)
    filter: dict[str, dict] = field(default_factory=dict)
    signals: dict[str, dict] = field(default_factory=lambda: {"found": {}, "missing": {}})
    notes: list[str] = field(default_factory=list)
    contacts: list[dict] = field(default_factory=list)  # analytics.berthing events
    window: dict = field(default_factory=dict)  # the IAE window actually used
    t0_unix_s: float = 0.0  # the log time of t = 0 (the first pose) [s since the Unix epoch]
    encounters: list[dict] = field(default_factory=list)  # each tracked vessel's, judged (sim.traffic.colregs)

    def to_json(self) -> dict:
        """Standard JSON: a metric that is not finite (no land within DNO's or the clearance's reach
        is +inf) is null, with the reason in `unavailable`."""
        unavailable = {k: self.unavailable[k] for k in METRIC_KEYS if k in self.unavailable}
        metrics = {}
        for k in METRIC_KEYS:
            v = self.metrics.get(k)
            if isinstance(v, float) and not np.isfinite(v):
                unavailable.setdefault(
                    k,
                    f"not finite ({v}): nothing within the metric's reach" if v > 0 else f"not finite ({v})",
                )
                v = None
            metrics[k] = v
        return {
            "run": self.run,
            "metrics": metrics,
            "contacts": self.contacts,
            "window": self.window,
            "encounters": self.encounters,
            "unavailable": unavailable,
            "filter": self.filter,
            "signals": self.signals,
            "notes": self.notes,
        }


def run_info(con, run_id: int) -> dict:
    cols = [
        "run_id",
        "file",
        "sha256",
        "format",
        "start_ns",
        "end_ns",
        "message_count",
        "scenario",
        "method",
        "partial",
        "partial_reason",
        "run_uuid",
    ]
    row = run_sql(con, f"SELECT {', '.join(cols)} FROM runs WHERE run_id = ?", [run_id])[0]
    return dict(zip(cols, row))


def _interp(t_ns: np.ndarray, s, unwrap: bool = False) -> np.ndarray:
    v = np.unwrap(s.values) if unwrap else s.values
    if s.t_ns is t_ns:  # already on this time base (the pose topic's own fields)
        return v
    return np.interp(t_ns.astype(float), s.t_ns.astype(float), v)


WAYPOINT = ("waypoint_north", "waypoint_east", "waypoint_heading")


def body_velocity_from_pose(
    t: np.ndarray, north: np.ndarray, east: np.ndarray, heading: np.ndarray
) -> np.ndarray:
    """(u, v, r) from differentiated poses (3, K)."""
    if len(t) < 2:
        return np.zeros((3, len(t)))
    vn, ve, r = (np.gradient(x, t) for x in (north, east, heading))
    from sim.frames import to_body

    return np.vstack([*to_body(vn, ve, heading), r])


ARRIVAL_M, ARRIVAL_DEG = 0.5, 5.0  # the IAE window's "arrival": within 0.5 m and 5 deg of the goal


def _window_bounds(w: Window, t, north, east, heading, goal) -> tuple[float, float, str]:
    end, note = (float(t[-1]) if w.end is None else min(w.end, float(t[-1]))), ""
    if w.end_at_arrival:
        if goal is None:
            return w.start, end, "no goal in the log: the IAE window runs to the end"
        d = np.hypot(north - goal[0], east - goal[1])
        h = np.degrees(np.abs(np.remainder(heading - goal[2] + np.pi, 2 * np.pi) - np.pi))
        hit = np.flatnonzero((d < ARRIVAL_M) & (h < ARRIVAL_DEG) & (t >= w.start))
        if len(hit):
            end = float(t[hit[0]])
        else:
            note = "never arrived within 0.5 m and 5 deg: the IAE window runs to the end"
    return w.start, max(end, w.start), note


def analyze_run(
    con,
    run_id: int,
    tmap: TopicMap,
    params: VesselParams,
    harbour: HarbourMap | None,
    nominal_voltage: float | None = None,
    harbour_reason: str = "",
    window: Window = Window(),
    keep_series: bool = True,
) -> RunAnalysis:
    """The §5.2 metrics of a stored run (see `analyze_signals`)."""
    topics = {r[0] for r in run_sql(con, "SELECT topic FROM topics WHERE run_id = ?", [run_id])}
    return analyze_signals(
        run_info(con, run_id),
        database_fetch(con, run_id),
        topics,
        tmap,
        params,
        harbour,
        nominal_voltage,
        harbour_reason,
        window,
        keep_series,
    )


def analyze_signals(
    info: dict,
    fetch: Fetch,
    topics: set[str],
    tmap: TopicMap,
    params: VesselParams,
    harbour: HarbourMap | None,
    nominal_voltage: float | None = None,
    harbour_reason: str = "",
    window: Window = Window(),
    keep_series: bool = True,
) -> RunAnalysis:
    """The §5.2 metrics of a run whose columns `fetch` reads (a stored run, or a simulated one in
    memory): its signals loaded by the topic map onto the pose's time base, then each metric
    section; a metric whose inputs are missing is unavailable, with why.

    `keep_series` False keeps only the end values (no figures, views or CSV to draw): each section
    then loads the signals it needs and releases them when done, so a long run's peak holds a few
    signals at a time, not every one of them and every series."""
    x = _RunSignals.load(info, fetch, topics, tmap, harbour, keep_series)
    _energy_metrics(x, fetch, tmap, params, nominal_voltage)
    _comfort_and_wear(x)
    _tracking_metrics(x, window)
    _obstacle_metrics(x, params, harbour, harbour_reason)
    _traffic_metrics(x, fetch, tmap, params)
    x.e_elec = None
    if keep_series:
        if x.pose_ok and all(x.get(k) is not None for k in ("tau_x", "tau_y", "tau_n")):
            x.a.series["tau"] = np.vstack([x.get(k) for k in ("tau_x", "tau_y", "tau_n")])
        if x.waypoint is not None:
            x.a.series["waypoint"] = x.waypoint
        if x.rpm():
            x.a.series["rpm"] = np.array(x.rpm())
        if x.azimuths():
            x.a.series["azimuth"] = np.array(x.azimuths())
    return x.a


UNWRAPPED = ("heading", "ref_heading")  # and every azimuth_<i>: angles made continuous before use


@dataclass
class _RunSignals:
    """What every metric section reads: the run's signals on the pose's time base, loaded when a
    section first asks for one (`get`) and dropped when it is done with it (`release`; kept when
    the series are kept anyway), and the analysis being filled in."""

    a: RunAnalysis
    fetch: Fetch
    specs: dict  # signal name -> SignalSpec (thruster signals as speed_<i>, azimuth_<i>)
    origin: tuple[float, float] | None
    idx: list[int]  # the thrusters found
    t_ns: np.ndarray
    t: np.ndarray
    pose_ok: bool
    pose_reason: str
    keep_series: bool
    waypoint: np.ndarray | None = None  # the last waypoint (north, east, heading)
    north: np.ndarray | None = None
    east: np.ndarray | None = None
    heading: np.ndarray | None = None  # unwrapped
    e_elec: np.ndarray | None = None  # E_elec(t) [kJ], for IAEW
    _cache: dict = field(default_factory=dict)

    @property
    def missing(self) -> dict[str, str]:
        return self.a.signals["missing"]

    @classmethod
    def load(cls, info, fetch: Fetch, topics, tmap: TopicMap, harbour, keep_series: bool) -> _RunSignals:
        """Check every signal once (found, or missing with why); keep the pose, its time base
        and the last waypoint."""
        origin = harbour.origin if harbour else None
        idx = thruster_indices(tmap, topics)
        specs = {name: spec for name, spec in tmap.signals.items() if name != "mode"}
        for i in idx:
            for k in ("speed", "azimuth"):
                specs[f"{k}_{i}"] = tmap.thruster_signals[k].for_thruster(i)
        found, missing, held, last = {}, {}, {}, {}
        for name, spec in specs.items():
            series, reason = fetch_series(fetch, spec, origin=origin)
            if series is None:
                missing[name] = reason
                continue
            found[name] = f"{spec.topic} {spec.field}"
            last[name] = float(series.values[-1])
            if keep_series or name in ("north", "east", "heading"):  # else loaded again when needed
                held[name] = series
        pose_ok = all(k in held for k in ("north", "east", "heading"))
        t_ns = held["north"].t_ns if pose_ok else np.array([info["start_ns"], info["end_ns"]], dtype=np.int64)
        a = RunAnalysis(run=info, t=(t_ns - int(t_ns[0])) / 1e9, t0_unix_s=int(t_ns[0]) / 1e9)
        a.signals = {"found": found, "missing": missing}
        x = cls(
            a,
            fetch,
            specs,
            origin,
            idx,
            t_ns,
            a.t,
            pose_ok,
            "needs the vessel pose: "
            + "; ".join(dict.fromkeys(missing[k] for k in ("north", "east", "heading") if k in missing)),
            keep_series,
        )
        if all(k in found for k in WAYPOINT):
            x.waypoint = np.array([last[k] for k in WAYPOINT])
        for name, series in held.items():
            x._cache[name] = x._on_pose_time(name, series)
        if pose_ok:
            x.north, x.east, x.heading = (x._cache.pop(k) for k in ("north", "east", "heading"))
            x.keep(north=x.north, east=x.east, heading=x.heading)
        return x

    def _on_pose_time(self, name: str, series) -> np.ndarray:
        return _interp(self.t_ns, series, unwrap=name in UNWRAPPED or name.startswith("azimuth_"))

    def get(self, name: str) -> np.ndarray | None:
        """Signal `name` on the pose's time base (None when it is missing)."""
        if name in self.missing:
            return None
        if name not in self._cache:
            series, _ = fetch_series(self.fetch, self.specs[name], origin=self.origin)
            self._cache[name] = self._on_pose_time(name, series)
        return self._cache[name]

    def release(self, *names: str) -> None:
        if not self.keep_series:
            for name in names:
                self._cache.pop(name, None)

    def has(self, *names: str) -> bool:
        return all(name not in self.missing for name in names)

    def rpm(self) -> list[np.ndarray]:
        """The thrusters' speeds found [rpm], in thruster order."""
        return [s for s in (self.get(f"speed_{i}") for i in self.idx) if s is not None]

    def azimuths(self) -> list[np.ndarray]:
        """The thrusters' azimuths found [rad, unwrapped], in thruster order."""
        return [s for s in (self.get(f"azimuth_{i}") for i in self.idx) if s is not None]

    def keep(self, **series: np.ndarray) -> None:
        """Record per-sample series in the analysis (for figures, views, CSV) when they are kept."""
        if self.keep_series:
            self.a.series.update(series)

    def unavailable(self, metric: str, reason: str) -> None:
        self.a.metrics[metric] = None
        self.a.unavailable[metric] = reason


def _energy_metrics(x: _RunSignals, fetch: Fetch, tmap, params, nominal_voltage) -> None:
    """E_elec (App. A filtered electrical power) and E_mech (thruster speeds), thesis (5.5)-(5.9)."""
    a, t, idx, rpm = x.a, x.t, x.idx, x.rpm()
    unavailable = x.unavailable
    power, elec_reason = _electrical_power(fetch, tmap, params, idx, x.t_ns, t, rpm, nominal_voltage, a)
    if x.pose_ok and power is not None:
        e = M.cumulative(t, power) / 1000.0
        x.e_elec = e
        x.keep(E_elec_kJ=e, P_elec_W=power)
        a.metrics["E_elec_kJ"] = float(e[-1])
        sources = a.signals["electrical"]
        if any(src.get("assumed_nominal_v") for src in sources.values()):
            a.notes.append("E_elec is computed with an assumed voltage")
        for i, src in sources.items():
            if src.get("plausibility", {}).get("flagged"):
                a.notes.append(
                    f"E_elec: thruster {i}'s electrical energy is {src['plausibility']['ratio']:.1f}x its "
                    f"shaft-power estimate (k_P|n|^3/eta; plausible within {PLAUSIBILITY_FACTOR:g}x): "
                    f"check {src['power']} (a bank's total current logged per motor?)"
                )
    else:
        unavailable("E_elec_kJ", x.pose_reason if not x.pose_ok else elec_reason)
    del power
    if x.pose_ok and idx and len(rpm) == len(idx):
        e = M.e_mech(t, np.array(rpm), np.full(len(idx), tmap.max_rpm))
        x.keep(E_mech=e)
        a.metrics["E_mech"] = float(e[-1])
    else:
        unavailable("E_mech", x.pose_reason if not x.pose_ok else "needs every thruster's motor_speed")


def _tracking_metrics(x: _RunSignals, window: Window) -> None:
    """IAE and IAEW over the window (thesis 5.10-5.14)."""
    a, t = x.a, x.t
    unavailable = x.unavailable
    ref = ("ref_north", "ref_east", "ref_heading")
    if x.pose_ok and x.has(*ref):
        p_e, psi_e = M.tracking_error(
            x.north, x.east, np.remainder(x.heading, 2 * np.pi), *(x.get(k) for k in ref)
        )
        x.keep(p_e=p_e, psi_e=psi_e, **{k: x.get(k) for k in ref})
        v = M.iae(t, p_e, psi_e)
        del p_e, psi_e
        goal = x.waypoint
        if goal is None:  # the run's goal: its last waypoint, else its final reference pose
            goal = np.array([x.get(k)[-1] for k in ref])
        x.release(*ref)
        t0w, t1w, note = _window_bounds(window, t, x.north, x.east, np.remainder(x.heading, 2 * np.pi), goal)
        a.window = {"start_s": t0w, "end_s": t1w, "rule": window.describe()}
        if note:
            a.notes.append(note)
        iae_w = float(np.interp(t1w, t, v) - np.interp(t0w, t, v))
        x.keep(IAE=v)
        a.metrics["IAE"] = iae_w
        if x.e_elec is not None:
            e = x.e_elec
            x.keep(IAEW=v * e)
            a.metrics["IAEW"] = iae_w * float(np.interp(t1w, t, e) - np.interp(t0w, t, e))
        else:
            unavailable("IAEW", "needs E_elec: " + a.unavailable["E_elec_kJ"])
    else:
        reason = (
            x.pose_reason
            if not x.pose_ok
            else "needs the reference pose: " + "; ".join(x.missing[k] for k in ref if k in x.missing)
        )
        unavailable("IAE", reason)
        unavailable("IAEW", reason)


def _obstacle_metrics(x: _RunSignals, params, harbour, harbour_reason: str) -> None:
    """DNO (5.15-5.16), hull clearance and the berthing metrics (contacts, impact and berthing speed)."""
    a, t = x.a, x.t
    unavailable = x.unavailable
    if x.pose_ok and harbour is not None:
        north, east, heading = x.north, x.east, x.heading
        d = M.dno(north, east, M.obstacle_points(land_rectangles_around(harbour, np.c_[north, east])))
        x.keep(DNO_m=d)
        a.metrics["DNO_min_m"] = float(d.min())
        del d
        states = np.zeros((6, len(t)))
        states[0], states[1], states[2] = north, east, heading
        clear, _ = hull_clearance(params, harbour, states)
        x.keep(clearance_m=clear)
        a.metrics["clearance_min_m"] = float(clear.min())
        if x.has("u", "v", "r"):
            for j, k in enumerate(("u", "v", "r")):
                states[NU][j] = x.get(k)
        else:  # no body velocity in the log: from the pose
            states[NU] = body_velocity_from_pose(t, north, east, heading)
            a.notes.append("berthing speeds from differentiated poses (no body velocity in the log)")
        x.release("u", "v", "r")
        berth, why, a.contacts = berthing_metrics(params, harbour, t, states, clear)
        a.metrics.update(berth)
        a.unavailable.update(why)
        _crossing_section(x, params, harbour, states, clear)
        if a.metrics.get("berthing_speed_mps") is not None:
            a.notes.append(
                f"berthing speed {a.metrics['berthing_speed_mps']:.3f} m/s: {gentle(a.metrics['berthing_speed_mps'])}"
            )
    else:
        reason = x.pose_reason if not x.pose_ok else harbour_reason or "no map"
        for key in ("DNO_min_m", "clearance_min_m", *BERTHING_KEYS, *CROSSING_KEYS):
            unavailable(key, reason)


HOLD_FORCE = ("/dynamic_positioning/hold_force", ("wrench.force.x", "wrench.force.y"))  # docs/design.md §9
HOLD_DEMAND = ("/dynamic_positioning/hold_demand", "data")  # the push the hold wanted [N] (§10)
RANGE_SENSORS = ("port_fore", "port_aft", "starboard_fore", "starboard_aft")  # sim.berth.side_sensors' names


def _crossing_section(x: _RunSignals, params, harbour, states, clearance) -> None:
    """The crossing metrics (analytics.berthing.logged_crossing_metrics) of a run that ends at a berth."""
    from analytics.topicmap import SignalSpec

    push = []
    for field_path in HOLD_FORCE[1]:
        series, _ = fetch_series(x.fetch, SignalSpec(HOLD_FORCE[0], field_path, "N"))
        push.append(None if series is None else _interp(x.t_ns, series))
    hold = None if any(p is None for p in push) else np.vstack(push)
    demand, _ = fetch_series(x.fetch, SignalSpec(HOLD_DEMAND[0], HOLD_DEMAND[1], "N"))
    if hold is not None and demand is not None:  # rows: X, Y, 0, the demand (as the simulator's)
        hold = np.vstack([hold, np.zeros(len(x.t)), _interp(x.t_ns, demand)])
    power = None if x.e_elec is None else np.gradient(x.e_elec * 1000.0, x.t) if len(x.t) > 1 else None
    metrics, why, phases = logged_crossing_metrics(params, harbour, x.t, states, clearance, power, hold)
    if phases:  # the views draw the phases and the range sensors (docs/design.md §9 topics)
        x.a.series["berth_phases"] = phases
        for name in RANGE_SENSORS:
            series, _ = fetch_series(x.fetch, SignalSpec(f"/sim/range/{name}", "range", "m"))
            if series is not None:
                x.keep(**{f"range_{name}_m": _interp(x.t_ns, series)})
    if not metrics:
        why = dict.fromkeys(CROSSING_KEYS, "the run does not end at a berth of the map")
        metrics = dict.fromkeys(CROSSING_KEYS)
    x.a.metrics.update(metrics)
    x.a.unavailable.update(why)


def _judged_encounters(x: _RunSignals, messages) -> list[dict]:
    """Each tracked vessel's COLREGs encounter with the ferry's logged motion, and what the ferry did
    in it (sim.traffic.colregs.encounter, judge): the type, the CPA, the passing side, a verdict per rule."""
    from sim.traffic.clearance import observed_vessels
    from sim.traffic.colregs import judged_encounter

    twist = [x.get(k) for k in ("u", "v", "r")]
    states = np.vstack([x.north, x.east, x.heading, *[np.zeros(len(x.t)) if s is None else s for s in twist]])
    return [judged_encounter(vessel, x.t, 0.0, states) for vessel, _ in observed_vessels(messages)]


def _traffic_metrics(x: _RunSignals, fetch: Fetch, tmap: TopicMap, params) -> None:
    """docs/design.md §9's vessel metrics from the first tracked-vessels topic of the topic map's [vessels]
    the log has (the simulator's truth, else what the ferry's AIS receiver or tracker published)."""
    from sim.names import TRAFFIC_KEYS

    got, reason = None, x.pose_reason
    if x.pose_ok:
        reason = f"no tracked-vessels topic ({', '.join(tmap.vessel_topics)}) in the log"
        for topic in tmap.vessel_topics if hasattr(fetch, "messages") else ():
            found = fetch.messages(topic, tmap.vessel_field)
            if not isinstance(found, str):
                got = found
                break
    if got is None:
        for key in TRAFFIC_KEYS:
            x.unavailable(key, reason)
        return
    from sim.traffic.clearance import tracked_metrics
    from sim.vessel import hull_outline

    t_ns, msgs = got
    t_msg = x.t[0] + (t_ns - x.t_ns[0]) / 1e9
    poses = np.vstack([x.north, x.east, x.heading])
    messages = list(zip(t_msg.tolist(), msgs))
    metrics = tracked_metrics(hull_outline(params), x.t, poses, messages, tmap.safety_radius_m)
    x.a.metrics.update(metrics)
    x.a.encounters = _judged_encounters(x, messages)
    # every verdict not kept, over the encounters: what sweeps and the study tabulate per run
    x.a.metrics["rules_broken"] = sum(v != "kept" for e in x.a.encounters for v in e["verdicts"].values())
    if x.keep_series:  # the views draw them
        from sim.traffic.clearance import observed_vessels

        x.a.series["vessels"] = observed_vessels(messages)
        x.a.series["vessel_safety_radius_m"] = tmap.safety_radius_m
    if metrics["min_vessel_distance_m"] is None:
        x.unavailable("min_vessel_distance_m", "no tracked vessel while the run had a pose")


def _comfort_and_wear(x: _RunSignals) -> None:
    """C (5.17) from the body velocity and AWT (5.18) from the thruster speeds and azimuths."""
    a, t, idx = x.a, x.t, x.idx
    unavailable = x.unavailable
    if x.pose_ok and x.has("u", "v", "r"):
        c = M.comfort(t, *(x.get(k) for k in ("u", "v", "r")))
        x.keep(C=c)
        a.metrics["C"] = float(c[-1])
    else:
        unavailable(
            "C",
            x.pose_reason
            if not x.pose_ok
            else "needs the body velocity: "
            + "; ".join(x.missing[k] for k in ("u", "v", "r") if k in x.missing),
        )
    rpm, az = x.rpm(), x.azimuths()
    if x.pose_ok and idx and len(rpm) == len(az) == len(idx):
        w = M.wear_and_tear(t, rpm, az)
        x.keep(AWT=w)
        a.metrics["AWT"] = float(w[-1])
    else:
        unavailable(
            "AWT", x.pose_reason if not x.pose_ok else "needs every thruster's motor_speed and azimuth_angle"
        )
    del rpm, az
    x.release(*(f"{k}_{i}" for i in idx for k in ("speed", "azimuth")))


def _electrical_power(fetch: Fetch, tmap, params, idx, t_ns, t, rpm, nominal_voltage, a):
    """(sum of the thrusters' electrical power on t, "") or (None, why): analytics.electrical."""
    if not idx:
        return None, "no thruster topics found"
    total, reasons = np.zeros(len(t)), []
    a.signals["electrical"] = {}
    for n, i in enumerate(idx):
        specs = {k: s.for_thruster(i) for k, s in tmap.thruster_signals.items()}
        speed = rpm[n] if n < len(rpm) else None
        turning = speed is not None and bool(np.any(np.abs(speed) > TURNING_RPM))

        def load(spec):
            return fetch_series(fetch, spec, keep_nan=True)

        ch = {
            k: choose_channel(load, specs[k].alternatives(), k, turning)
            for k in ("voltage", "current", "power")
        }
        info: dict = {"dead": {f"{k}.{f}": why for k, c in ch.items() for f, why in c.dead.items()}}
        for k in ("voltage", "current"):
            if ch[k].values is None and not ch[k].dead:  # not dead, simply not there
                a.signals["missing"][f"{k}_{i}"] = next(iter(ch[k].missing.values()), "not in the log")
            elif ch[k].values is not None:
                a.signals["found"][f"{k}_{i}"] = f"{specs[k].topic} {ch[k].source}"
        for k in ("voltage", "current"):
            if ch[k].values is not None:
                a.filter[f"{k}_{i}"] = {
                    "replaced": ch[k].replaced,
                    "samples": ch[k].samples,
                    "source": ch[k].source,
                    "valid_range": list(RANGES[k]),
                }
        v, c, p = ch["voltage"], ch["current"], ch["power"]
        if c.values is not None and v.values is None and nominal_voltage is not None:
            volts = np.full(len(t), float(nominal_voltage))
            info.update(
                power=f"assumed {nominal_voltage:g} V x {c.source}", assumed_nominal_v=float(nominal_voltage)
            )
            a.notes.append(f"voltage_{i}: no live channel; assumed the nominal {nominal_voltage:g} V")
            p_i = volts * np.interp(t_ns.astype(float), c.t_ns.astype(float), c.values)
        elif v.values is not None and c.values is not None:
            info["power"] = f"{v.source} x {c.source}"
            p_i = np.interp(t_ns.astype(float), v.t_ns.astype(float), v.values) * np.interp(
                t_ns.astype(float), c.t_ns.astype(float), c.values
            )
        elif p.values is not None:
            info["power"] = p.source
            p_i = np.interp(t_ns.astype(float), p.t_ns.astype(float), p.values)
        else:
            k = "voltage" if v.values is None else "current"
            why = "; ".join(f"{f}: {d}" for f, d in {**ch[k].missing, **ch[k].dead}.items()) or "no channel"
            reasons.append(
                f"{k}_{i}: no live channel ({why})"
                + (" (pass --nominal-voltage V to assume one)" if k == "voltage" else "")
            )
            a.signals["electrical"][str(i)] = info
            continue
        if speed is not None:
            th = params.thrusters[i - 1] if 0 < i <= params.n_thrusters else params.thrusters[0]
            info["plausibility"] = plausibility(
                t, p_i, shaft_estimate_w(speed, th.k_power, params.drive_efficiency)
            )
        a.signals["electrical"][str(i)] = info
        total += p_i
    if reasons:
        return None, reasons[0]
    return total, ""


def store_metrics(con, a: RunAnalysis, transaction: bool = True) -> None:
    """Replace the run's end values in the `metrics` table (one transaction, or the caller's)."""
    now = dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
    if transaction:
        con.begin()
    try:
        run_sql(con, "DELETE FROM metrics WHERE run_id = ?", [a.run["run_id"]])
        for k in METRIC_KEYS:
            run_sql(
                con,
                "INSERT INTO metrics VALUES (?, ?, ?, ?, ?, ?)",
                [a.run["run_id"], k, a.metrics.get(k), UNITS[k], a.unavailable.get(k), now],
            )
        run_sql(
            con,
            "CREATE TABLE IF NOT EXISTS signal_sources (run_id INTEGER, thruster VARCHAR, source VARCHAR)",
        )
        run_sql(con, "DELETE FROM signal_sources WHERE run_id = ?", [a.run["run_id"]])
        for i, info in a.signals.get("electrical", {}).items():
            run_sql(
                con, "INSERT INTO signal_sources VALUES (?, ?, ?)", [a.run["run_id"], i, json.dumps(info)]
            )
        con.commit()
    except BaseException:
        con.rollback()
        raise


def metadata_frame(con, run_id: int) -> str:
    """The NED frame a run's poses are in, from its provenance or its pose headers."""
    meta = json.loads(run_sql(con, "SELECT metadata FROM runs WHERE run_id = ?", [run_id])[0][0] or "{}")
    for rec in (meta.get("dock") or {}, meta.get("dock_provenance") or {}):
        if rec.get("frame"):
            return str(rec["frame"])
    found = run_sql(
        con, "SELECT table_name FROM topics WHERE run_id = ? AND topic = '/navigation/pose'", [run_id]
    )
    if found and found[0][0]:
        try:
            rows = run_sql(
                con, f'SELECT "header.frame_id" FROM {ident(found[0][0])} WHERE run_id = ? LIMIT 1', [run_id]
            )
            return str(rows[0][0]) if rows else ""
        except Exception:  # noqa: BLE001 - a pose type without a header
            return ""
    return ""
