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
from analytics.berthing import berthing_metrics, gentle
from analytics.ingest import run_sql
from analytics.topicmap import TopicMap, load_series, thruster_indices
from planner_service.maps import HarbourMap
from planner_service.obstacles import sector_box, sector_obstacles
from planner_service.verify import hull_clearance
from sim.vessel import VesselParams

METRIC_KEYS = ("E_elec_kJ", "E_mech", "IAE", "IAEW", "DNO_min_m", "clearance_min_m", "C", "AWT",
               "contacts", "impact_speed_max_mps", "berthing_speed_mps")  # fmt: skip
UNITS = {"E_elec_kJ": "kJ", "E_mech": "s (full-speed equivalent)", "IAE": "s", "IAEW": "s kJ",
         "DNO_min_m": "m", "clearance_min_m": "m", "C": "s", "AWT": "s", "contacts": "events",
         "impact_speed_max_mps": "m/s", "berthing_speed_mps": "m/s"}  # fmt: skip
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

    def to_json(self) -> dict:
        return {
            "run": self.run,
            "metrics": {k: self.metrics.get(k) for k in METRIC_KEYS},
            "contacts": self.contacts,
            "unavailable": {k: v for k, v in self.unavailable.items() if k in METRIC_KEYS},
            "filter": self.filter,
            "signals": self.signals,
            "notes": self.notes,
        }


def run_info(con, run_id: int) -> dict:
    cols = ["run_id", "file", "sha256", "format", "start_ns", "end_ns", "message_count", "scenario", "method",
            "partial", "partial_reason"]  # fmt: skip
    row = run_sql(con, f"SELECT {', '.join(cols)} FROM runs WHERE run_id = ?", [run_id])[0]
    return dict(zip(cols, row))


def _interp(t_ns: np.ndarray, s, unwrap: bool = False) -> np.ndarray:
    v = np.unwrap(s.values) if unwrap else s.values
    return np.interp(t_ns.astype(float), s.t_ns.astype(float), v)


def body_velocity_from_pose(
    t: np.ndarray, north: np.ndarray, east: np.ndarray, heading: np.ndarray
) -> np.ndarray:
    """(u, v, r) from differentiated poses (3, K)."""
    if len(t) < 2:
        return np.zeros((3, len(t)))
    vn, ve, r = (np.gradient(x, t) for x in (north, east, heading))
    c, s = np.cos(heading), np.sin(heading)
    return np.vstack([c * vn + s * ve, -s * vn + c * ve, r])


def analyze_run(con, run_id: int, tmap: TopicMap, params: VesselParams, harbour: HarbourMap | None,
                nominal_voltage: float | None = None, harbour_reason: str = "") -> RunAnalysis:  # fmt: skip
    info = run_info(con, run_id)
    topics = {r[0] for r in run_sql(con, "SELECT topic FROM topics WHERE run_id = ?", [run_id])}
    found, missing = {}, {}

    def get(name, spec, keep_nan=False):
        series, reason = load_series(con, run_id, spec, keep_nan=keep_nan)
        if series is None:
            missing[name] = reason
        else:
            found[name] = f"{spec.topic} {spec.field}"
        return series

    sig = {name: get(name, spec) for name, spec in tmap.signals.items() if name != "mode"}
    pose_ok = all(sig[k] is not None for k in ("north", "east", "heading"))
    if pose_ok:
        t_ns = sig["north"].t_ns
    else:
        t_ns = np.array([info["start_ns"], info["end_ns"]], dtype=np.int64)
    t0 = int(t_ns[0])
    t = (t_ns - t0) / 1e9
    a = RunAnalysis(run=info, t=t)
    a.signals = {"found": found, "missing": missing}

    def unavailable(metric, reason):
        a.metrics[metric] = None
        a.unavailable[metric] = reason

    if pose_ok:
        north, east = _interp(t_ns, sig["north"]), _interp(t_ns, sig["east"])
        heading = _interp(t_ns, sig["heading"], unwrap=True)
        a.series.update(north=north, east=east, heading=heading)
    pose_reason = "needs the vessel pose: " + "; ".join(
        dict.fromkeys(missing[k] for k in ("north", "east", "heading") if k in missing)
    )

    # --- thrusters: App. A filter on current and voltage, speeds and azimuths
    idx = thruster_indices(tmap, topics)
    volts, amps, rpm, az = [], [], [], []
    elec_reason = "" if idx else "no thruster topics found"
    for i in idx:
        specs = {
            k: type(s)(s.topic.format(i=i), s.field, s.unit, s.transform)
            for k, s in tmap.thruster_signals.items()
        }
        for key, rng in (("voltage", M.VOLTAGE_RANGE), ("current", M.CURRENT_RANGE)):
            s = get(f"{key}_{i}", specs[key], keep_nan=True)
            if s is None:
                elec_reason = elec_reason or missing[f"{key}_{i}"]
                continue
            filtered, replaced = M.app_a_filter(s.values, rng)
            a.filter[f"{key}_{i}"] = {
                "replaced": replaced,
                "samples": len(s.values),
                "valid_range": list(rng),
            }
            if filtered is None and key == "voltage" and nominal_voltage is not None:
                filtered = np.full(len(s.values), float(nominal_voltage))
                a.notes.append(f"voltage_{i}: no valid sample; assumed the nominal {nominal_voltage:g} V")
                a.filter[f"{key}_{i}"]["assumed_nominal_v"] = float(nominal_voltage)
            if filtered is None:
                elec_reason = elec_reason or (f"{key}_{i}: no valid sample in {rng[0]:g}..{rng[1]:g}"
                                              + (" (pass --nominal-voltage V to assume one)" if key == "voltage" else ""))  # fmt: skip
                continue
            series = type(s)(s.t_ns, filtered)
            (volts if key == "voltage" else amps).append(_interp(t_ns, series))
        s = get(f"speed_{i}", specs["speed"])
        if s is not None:
            rpm.append(_interp(t_ns, s))
        s = get(f"azimuth_{i}", specs["azimuth"])
        if s is not None:
            az.append(_interp(t_ns, s, unwrap=True))

    if pose_ok and not elec_reason and len(volts) == len(amps) == len(idx):
        e = M.e_elec(t, volts, amps) / 1000.0
        a.series["E_elec_kJ"] = e
        a.metrics["E_elec_kJ"] = float(e[-1])
        if any("assumed" in n for n in a.notes):
            a.notes.append("E_elec is computed with an assumed voltage")
    else:
        unavailable(
            "E_elec_kJ", pose_reason if not pose_ok else elec_reason or "current/voltage channels missing"
        )
    if pose_ok and idx and len(rpm) == len(idx):
        e = M.e_mech(t, np.array(rpm), np.full(len(idx), tmap.max_rpm))
        a.series["E_mech"], a.metrics["E_mech"] = e, float(e[-1])
    else:
        unavailable("E_mech", pose_reason if not pose_ok else "needs every thruster's motor_speed")

    # --- tracking
    ref_ok = all(sig[k] is not None for k in ("ref_north", "ref_east", "ref_heading"))
    if pose_ok and ref_ok:
        p_e, psi_e = M.tracking_error(north, east, np.remainder(heading, 2 * np.pi), _interp(t_ns, sig["ref_north"]),
                                      _interp(t_ns, sig["ref_east"]), _interp(t_ns, sig["ref_heading"], unwrap=True))  # fmt: skip
        a.series.update(p_e=p_e, psi_e=psi_e, ref_north=_interp(t_ns, sig["ref_north"]),
                        ref_east=_interp(t_ns, sig["ref_east"]), ref_heading=_interp(t_ns, sig["ref_heading"], unwrap=True))  # fmt: skip
        v = M.iae(t, p_e, psi_e)
        a.series["IAE"], a.metrics["IAE"] = v, float(v[-1])
        if "E_elec_kJ" in a.series:
            w = v * a.series["E_elec_kJ"]
            a.series["IAEW"], a.metrics["IAEW"] = w, float(w[-1])
        else:
            unavailable("IAEW", "needs E_elec: " + a.unavailable["E_elec_kJ"])
    else:
        reason = pose_reason if not pose_ok else "needs the reference pose: " + "; ".join(
            missing[k] for k in ("ref_north", "ref_east", "ref_heading") if k in missing)  # fmt: skip
        unavailable("IAE", reason)
        unavailable("IAEW", reason)

    # --- obstacles
    if pose_ok and harbour is not None:
        track = np.c_[north, east]
        obs = sector_obstacles(harbour, sector_box(track, 30.0))
        real = np.array([pid != "fence" for pid in obs.polygon_ids])
        d = M.dno(north, east, M.obstacle_points(obs.rects[real]))
        a.series["DNO_m"], a.metrics["DNO_min_m"] = d, float(d.min())
        states = np.zeros((6, len(t)))
        states[0], states[1], states[2] = north, east, heading
        clear, _ = hull_clearance(params, harbour, states)
        a.series["clearance_m"], a.metrics["clearance_min_m"] = clear, float(clear.min())
        if all(sig[k] is not None for k in ("u", "v", "r")):
            states[3:] = [_interp(t_ns, sig[k]) for k in ("u", "v", "r")]
        else:  # no body velocity in the log: from the pose
            states[3:] = body_velocity_from_pose(t, north, east, heading)
            a.notes.append("berthing speeds from differentiated poses (no body velocity in the log)")
        berth, why, a.contacts = berthing_metrics(params, harbour, t, states, clear)
        a.metrics.update(berth)
        a.unavailable.update(why)
        if a.metrics.get("berthing_speed_mps") is not None:
            a.notes.append(
                f"berthing speed {a.metrics['berthing_speed_mps']:.3f} m/s: {gentle(a.metrics['berthing_speed_mps'])}"
            )
    else:
        reason = pose_reason if not pose_ok else harbour_reason or "no map"
        for key in ("DNO_min_m", "clearance_min_m", *BERTHING_KEYS):
            unavailable(key, reason)

    # --- comfort and wear
    if pose_ok and all(sig[k] is not None for k in ("u", "v", "r")):
        c = M.comfort(t, *(_interp(t_ns, sig[k]) for k in ("u", "v", "r")))
        a.series["C"], a.metrics["C"] = c, float(c[-1])
    else:
        unavailable("C", pose_reason if not pose_ok else "needs the body velocity: " + "; ".join(
            missing[k] for k in ("u", "v", "r") if k in missing))  # fmt: skip
    if pose_ok and idx and len(rpm) == len(az) == len(idx):
        w = M.wear_and_tear(t, np.array(rpm), np.array(az))
        a.series["AWT"], a.metrics["AWT"] = w, float(w[-1])
    else:
        unavailable(
            "AWT", pose_reason if not pose_ok else "needs every thruster's motor_speed and azimuth_angle"
        )
    if pose_ok and all(sig[k] is not None for k in ("tau_x", "tau_y", "tau_n")):
        a.series["tau"] = np.vstack([_interp(t_ns, sig[k]) for k in ("tau_x", "tau_y", "tau_n")])
    if all(sig[k] is not None for k in ("waypoint_north", "waypoint_east", "waypoint_heading")):
        a.series["waypoint"] = np.array(
            [sig[k].values[-1] for k in ("waypoint_north", "waypoint_east", "waypoint_heading")]
        )
    if pose_ok and volts and len(volts) == len(amps):
        a.series["P_elec_W"] = sum(v * i for v, i in zip(volts, amps))
    if rpm:
        a.series["rpm"] = np.array(rpm)
    if az:
        a.series["azimuth"] = np.array(az)
    return a


def store_metrics(con, a: RunAnalysis) -> None:
    """Replace the run's end values in the `metrics` table (one transaction)."""
    now = dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
    con.begin()
    try:
        run_sql(con, "DELETE FROM metrics WHERE run_id = ?", [a.run["run_id"]])
        for k in METRIC_KEYS:
            run_sql(con, "INSERT INTO metrics VALUES (?, ?, ?, ?, ?, ?)",
                    [a.run["run_id"], k, a.metrics.get(k), UNITS[k], a.unavailable.get(k), now])  # fmt: skip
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
                con, f'SELECT "header.frame_id" FROM "{found[0][0]}" WHERE run_id = ? LIMIT 1', [run_id]
            )
            return str(rows[0][0]) if rows else ""
        except Exception:  # noqa: BLE001 - a pose type without a header
            return ""
    return ""
