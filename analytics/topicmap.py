"""Topic maps: which topic and field carry each signal, and loading signals from DuckDB.

Signals are matched by topic and field path, never by message type name (real logs use their own
package names). Loaded series are sorted by time, duplicated stamps collapsed (the last sample wins)
and converted to SI units. Time order rule: a sample stamped earlier than one its topic already
delivered (in the order the log holds them) is dropped from the signal: a block of stamps that jumps
back would otherwise interleave two stretches of the run. They stay in the database and are counted
in the run's `time_anomalies`.
"""

from __future__ import annotations

import json
import re
import tomllib
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from analytics.ingest import run_sql
from analytics.sql import ident
from sim.defaults import SAFETY_RADIUS_M
from sim.errors import InputError, read_toml


@dataclass(frozen=True)
class SignalSpec:
    topic: str
    field: str  # the first field path
    unit: str = ""
    transform: str = ""
    fallbacks: tuple[str, ...] = ()  # further field paths, tried in order when `field` is dead

    def alternatives(self) -> list[SignalSpec]:
        """One spec per field path, in the order they are tried."""
        return [SignalSpec(self.topic, f, self.unit, self.transform) for f in (self.field, *self.fallbacks)]

    def for_thruster(self, i: int) -> SignalSpec:
        return SignalSpec(self.topic.format(i=i), self.field, self.unit, self.transform, self.fallbacks)


@dataclass(frozen=True)
class TopicMap:
    signals: dict[str, SignalSpec]
    thruster_signals: dict[str, SignalSpec]  # topic/field with "{i}"
    thruster_count: str | int
    max_rpm: float
    source: str
    # tracked vessels (docs/design.md §9 dock_msgs/VesselArray): the first of these topics in a log is read
    vessel_topics: tuple[str, ...] = ("/sim/traffic", "/perception/vessels")
    vessel_field: str = "vessels"
    safety_radius_m: float = SAFETY_RADIUS_M


# quaternion_yaw: <field>.x/.y/.z/.w -> yaw about the down axis. geodetic_north / geodetic_east:
# <field> is a latitude [deg] beside a `longitude` field (sensor_msgs/NavSatFix), converted to NED
# [m] at the map's origin with pymap3d (the map's geodetic origin; milliAmpere's `piren` by default)
TRANSFORMS = ("", "quaternion_yaw", "geodetic_north", "geodetic_east")


def _spec(entry, where: str) -> SignalSpec:
    if not isinstance(entry, dict) or "topic" not in entry or "field" not in entry:
        raise InputError(f"{where}: each signal needs a topic and a field")
    unknown = set(entry) - {"topic", "field", "unit", "transform"}
    if unknown:
        raise InputError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}")
    if entry.get("transform", "") not in TRANSFORMS:
        raise InputError(
            f"{where}: transform must be one of {', '.join(t for t in TRANSFORMS if t)} or absent"
        )
    fields = entry["field"] if isinstance(entry["field"], list) else [entry["field"]]
    if not fields or not all(isinstance(f, str) and f for f in fields):
        raise InputError(f"{where}: field must be a field path or a list of them (tried in order)")
    return SignalSpec(
        str(entry["topic"]),
        fields[0],
        str(entry.get("unit", "")),
        str(entry.get("transform", "")),
        tuple(fields[1:]),
    )


def load_topic_map(override: str | Path | None = None) -> TopicMap:
    """The built-in map, with an optional TOML override merged over it."""
    doc = tomllib.loads((resources.files("analytics") / "data" / "default_topics.toml").read_text())
    source = "built-in"
    if override is not None:
        path = Path(override)
        extra = read_toml(path, "topic map")
        unknown = set(extra) - {"signals", "thrusters", "vessels"}
        if unknown:
            raise InputError(
                f"{path}: unknown table(s) {', '.join(sorted(unknown))} (expected [signals], [thrusters], [vessels])"
            )
        doc.setdefault("vessels", {})
        for table in ("signals", "thrusters", "vessels"):
            value = extra.get(table, {})
            if not isinstance(value, dict):
                raise InputError(f"{path}: [{table}] must be a table, got {type(value).__name__}")
            doc[table].update(value)
        source = f"built-in + {path}"
    signals = {k: _spec(v, f"topic map [signals].{k}") for k, v in doc["signals"].items()}
    th = dict(doc["thrusters"])
    count = th.pop("count", "auto")
    max_rpm = th.pop("max_rpm", 1000.0)
    if isinstance(max_rpm, bool) or not isinstance(max_rpm, (int, float)) or not 0.0 < max_rpm <= 1e5:
        raise InputError(f"topic map [thrusters].max_rpm {max_rpm!r}: must be a number in (0, 100000] rpm")
    max_rpm = float(max_rpm)
    if count != "auto" and not (isinstance(count, int) and 0 <= count <= 16):
        raise InputError("topic map [thrusters].count must be 'auto' or a number of thrusters (0-16)")
    thr = {k: _spec(v, f"topic map [thrusters].{k}") for k, v in th.items()}
    return TopicMap(signals, thr, count, max_rpm, source, *_vessels(doc.get("vessels", {})))


def _vessels(table) -> tuple:
    """The [vessels] table: topics (tried in order), field, safety_radius_m."""
    if not isinstance(table, dict) or set(table) - {"topics", "field", "safety_radius_m"}:
        raise InputError("topic map [vessels]: a table of topics (a list), field and safety_radius_m")
    topics = table.get("topics", ["/sim/traffic", "/perception/vessels"])
    if not isinstance(topics, list) or not all(isinstance(t, str) and t for t in topics):
        raise InputError("topic map [vessels].topics must be a list of topic names")
    radius = table.get("safety_radius_m", SAFETY_RADIUS_M)
    if isinstance(radius, bool) or not isinstance(radius, (int, float)) or not 0.0 <= radius <= 200.0:
        raise InputError(f"topic map [vessels].safety_radius_m {radius!r}: must be a number in [0, 200] m")
    return tuple(topics), str(table.get("field", "vessels")), float(radius)


def thruster_indices(tmap: TopicMap, topics: set[str]) -> list[int]:
    """Thruster numbers whose topics exist (or 1..count when the count is given)."""
    if tmap.thruster_count != "auto":
        return list(range(1, int(tmap.thruster_count) + 1))
    specs = list(tmap.thruster_signals.values())
    return [i for i in range(0, 17) if any(s.topic.format(i=i) in topics for s in specs)]


@dataclass
class Series:
    t_ns: np.ndarray  # int64
    values: np.ndarray  # float64 (SI units)


def _columns(con, table: str) -> dict[str, str]:
    """Column name -> DuckDB type of a topic table."""
    return dict(
        run_sql(
            con, "SELECT column_name, data_type FROM information_schema.columns WHERE table_name = ?", [table]
        )
    )


NUMERIC_TYPE = re.compile(r"(BOOLEAN|U?(TINY|SMALL|BIG|HUGE)?INT(EGER)?|FLOAT|DOUBLE|REAL|DECIMAL.*)")


def needed_columns(spec: SignalSpec) -> list[str]:
    """The field paths (flattened column names) a signal is computed from."""
    if spec.transform == "quaternion_yaw":
        return [f"{spec.field}.{c}" for c in "xyzw"]
    if spec.transform.startswith("geodetic_"):
        prefix = spec.field.rpartition(".")[0]
        return [spec.field, f"{prefix}.longitude" if prefix else "longitude"]
    return [spec.field]


# fetch(spec) -> (t_ns int64 in arrival order, [values of each needed column]) or a reason (str)
Fetch = Callable[[SignalSpec], "tuple[np.ndarray, list[np.ndarray]] | str"]


def database_fetch(con, run_id: int) -> Fetch:
    """The columns of a stored run's topic tables (analytics.ingest), in arrival order."""

    def fetch(spec: SignalSpec):
        found = run_sql(
            con,
            "SELECT table_name, message_count FROM topics WHERE run_id = ? AND topic = ?",
            [run_id, spec.topic],
        )
        if not found:
            return f"topic {spec.topic} not in the log"
        table, n = found[0]
        if not n:
            return f"topic {spec.topic} has no messages"
        cols = _columns(con, table)
        need = needed_columns(spec)
        missing = [c for c in need if c not in cols]
        if missing:
            return f"topic {spec.topic} has no field {missing[0]}"
        # a field of another type is named, not cast (a failed CAST would abort analyze's transaction)
        wrong = [c for c in need if not NUMERIC_TYPE.fullmatch(cols[c])]
        if wrong:
            return f"topic {spec.topic} field {wrong[0]} is {cols[wrong[0]]}, not a number"
        sel = ", ".join(f"CAST({ident(c)} AS DOUBLE)" for c in need)
        order = "arrival" if "arrival" in cols else "log_time_ns"  # older databases lack it
        try:
            rows = con.execute(
                f"SELECT log_time_ns, {sel} FROM {ident(table)} WHERE run_id = ? ORDER BY {order}", [run_id]
            ).fetchnumpy()
        except Exception as exc:  # noqa: BLE001 - a non-numeric field
            return f"topic {spec.topic} field {spec.field} is not numeric ({type(exc).__name__})"
        keys = list(rows)
        t = np.asarray(rows[keys[0]], dtype=np.int64)
        seen = times.get(spec.topic)
        if seen is not None and len(seen) == len(t) and np.array_equal(seen, t):
            t = seen  # one time array per topic, whichever of its fields are read
        times[spec.topic] = t
        return t, [np.asarray(rows[k], dtype=float) for k in keys[1:]]

    def messages(topic: str, field_name: str):
        """(t_ns, [decoded value]) of a field holding a sequence of messages (ingest stores it as
        JSON text), or why not."""
        found = run_sql(con, "SELECT table_name FROM topics WHERE run_id = ? AND topic = ?", [run_id, topic])
        if not found:
            return f"topic {topic} not in the log"
        cols = _columns(con, found[0][0])
        if field_name not in cols:
            return f"topic {topic} has no field {field_name}"
        rows = con.execute(
            f"SELECT log_time_ns, {ident(field_name)} FROM {ident(found[0][0])} WHERE run_id = ? ORDER BY log_time_ns",
            [run_id],
        ).fetchall()
        return np.array([r[0] for r in rows], dtype=np.int64), [
            json.loads(r[1]) if r[1] else [] for r in rows
        ]

    def texts(spec: SignalSpec):
        """(t_ns, [str]) of a text field (e.g. /supervisor/mode's data), in log time, or why not."""
        found = run_sql(con, "SELECT table_name FROM topics WHERE run_id = ? AND topic = ?", [run_id, spec.topic])
        if not found:
            return f"topic {spec.topic} not in the log"
        if spec.field not in _columns(con, found[0][0]):
            return f"topic {spec.topic} has no field {spec.field}"
        rows = con.execute(
            f"SELECT log_time_ns, CAST({ident(spec.field)} AS VARCHAR) FROM {ident(found[0][0])} "
            "WHERE run_id = ? ORDER BY log_time_ns",
            [run_id],
        ).fetchall()
        return np.array([r[0] for r in rows], dtype=np.int64), [r[1] or "" for r in rows]

    # one time array per topic while any of its fields is held; freed with the last of them
    times: weakref.WeakValueDictionary[str, np.ndarray] = weakref.WeakValueDictionary()
    fetch.messages = messages
    fetch.texts = texts
    return fetch


def columns_fetch(topics: dict[str, tuple[np.ndarray, dict[str, np.ndarray]]]) -> Fetch:
    """The same for columns in memory: {topic: (t_ns, {field path: values})}, e.g. a simulated run's
    (sim.logwriter.log_columns) before anything is encoded, so the sweep computes its metrics
    from exactly the signals a log of the run would carry."""

    def fetch(spec: SignalSpec):
        if spec.topic not in topics:
            return f"topic {spec.topic} not in the log"
        t_ns, cols = topics[spec.topic]
        if len(t_ns) == 0:
            return f"topic {spec.topic} has no messages"
        need = needed_columns(spec)
        missing = [c for c in need if c not in cols]
        if missing:
            return f"topic {spec.topic} has no field {missing[0]}"
        return np.asarray(t_ns, dtype=np.int64), [np.asarray(cols[c], dtype=float) for c in need]

    def messages(topic: str, field_name: str):
        if topic not in topics or field_name not in topics[topic][1]:
            return f"topic {topic} not in the log"
        return np.asarray(topics[topic][0], dtype=np.int64), list(topics[topic][1][field_name])

    fetch.messages = messages
    return fetch


def load_series(
    con, run_id: int, spec: SignalSpec, keep_nan: bool = False, origin: tuple[float, float] | None = None
) -> tuple[Series | None, str]:
    """(series, "") or (None, reason) for one signal of a stored run. `origin` (lat, lon [deg]) is
    where geodetic transforms put NED's origin (default: milliAmpere's `piren` frame)."""
    return fetch_series(database_fetch(con, run_id), spec, keep_nan, origin)


def fetch_series(
    fetch: Fetch, spec: SignalSpec, keep_nan: bool = False, origin: tuple[float, float] | None = None
) -> tuple[Series | None, str]:
    """One signal from fetched columns: time order, transform, unit, duplicates, finiteness."""
    got = fetch(spec)
    if isinstance(got, str):
        return None, got
    t, vals = got
    # (each step copies only when it changes something: an hour of 100 Hz signals is many arrays)
    if len(t) > 1 and not (t[1:] >= t[:-1]).all():  # the time order rule: drop what goes back, then sort
        keep = np.r_[True, t[1:] >= np.maximum.accumulate(t)[:-1]]
        t, vals = t[keep], [v[keep] for v in vals]
        by_time = np.argsort(t, kind="stable")
        t, vals = t[by_time], [v[by_time] for v in vals]
    if spec.transform == "quaternion_yaw":
        x, y, z, w = vals
        v = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    elif spec.transform.startswith("geodetic_"):
        import pymap3d

        from planner_service.maps import PIREN_ORIGIN

        lat0, lon0 = origin or PIREN_ORIGIN
        n, e, _ = pymap3d.geodetic2ned(vals[0], vals[1], 0.0, lat0, lon0, 0.0)
        v = np.asarray(n if spec.transform == "geodetic_north" else e, dtype=float)
    else:
        v = vals[0]
    if spec.unit == "deg":
        v = np.radians(v)
    # duplicated stamps: keep the last sample of each
    if len(t) > 1 and (t[1:] == t[:-1]).any():
        keep = np.r_[t[1:] != t[:-1], True]
        t, v = t[keep], v[keep]
    if not keep_nan:
        ok = np.isfinite(v)
        if not ok.all():
            t, v = t[ok], v[ok]
        if len(t) == 0:
            return None, f"topic {spec.topic} field {spec.field} has no finite values"
    return Series(t, v), ""


# --- a draft topic map from a log's topics and types (analyze --suggest-topics) -----------------

# per message type (package/Type, "msg" dropped): the signals it can carry and their field paths
_POSE_FIELDS = {
    "geometry_msgs/PoseStamped": "pose",
    "geometry_msgs/PoseWithCovarianceStamped": "pose.pose",
    "nav_msgs/Odometry": "pose.pose",
}
_TWIST_FIELDS = {
    "geometry_msgs/TwistStamped": "twist",
    "geometry_msgs/TwistWithCovarianceStamped": "twist.twist",
    "nav_msgs/Odometry": "twist.twist",
}


def suggest_topic_map(topics: list[tuple[str, str]]) -> str:
    """A draft topic-map TOML for a log's (topic, type) pairs: pose and body velocity from
    PoseStamped / PoseWithCovarianceStamped / Odometry / TwistStamped topics (the first by name,
    alternatives as comments), else the position from a NavSatFix (geodetic, NED at the map origin)
    and the heading from an Imu; everything else listed as a comment to map by hand."""

    def short(msgtype: str) -> str:
        return msgtype.replace("/msg/", "/")

    def rank(topic: str) -> tuple:  # prefer the names a navigation stack uses
        return (not any(k in topic for k in ("navigation", "odom", "pose", "filtered")), topic)

    poses = sorted(((t, m) for t, m in topics if short(m) in _POSE_FIELDS), key=lambda x: rank(x[0]))
    twists = sorted(((t, m) for t, m in topics if short(m) in _TWIST_FIELDS), key=lambda x: rank(x[0]))
    lines = [
        "# Draft topic map from the log's topics and types: check each entry, then",
        "# analyze LOG --topic-map this.toml",
        "# x/y are read as north/east (NED, as milliAmpere logs); a ROS ENU frame has x east, y north: swap them",
        "",
        "[signals]",
    ]
    if poses:
        topic, msgtype = poses[0]
        base = _POSE_FIELDS[short(msgtype)]
        lines += [
            f'north = {{ topic = "{topic}", field = "{base}.position.x", unit = "m" }}  # {short(msgtype)}',
            f'east = {{ topic = "{topic}", field = "{base}.position.y", unit = "m" }}',
            f'heading = {{ topic = "{topic}", field = "{base}.orientation", transform = "quaternion_yaw", unit = "rad" }}',
        ]
        lines += [f"# another pose source: {t} ({short(m)})" for t, m in poses[1:]]
    elif fixes := [t for t, m in topics if short(m) == "sensor_msgs/NavSatFix"]:
        imus = [t for t, m in topics if short(m) == "sensor_msgs/Imu"]
        lines += [
            f'north = {{ topic = "{fixes[0]}", field = "latitude", transform = "geodetic_north", unit = "m" }}  # NavSatFix, NED at the map origin',
            f'east = {{ topic = "{fixes[0]}", field = "latitude", transform = "geodetic_east", unit = "m" }}',
        ]
        if imus:
            lines.append(
                f'heading = {{ topic = "{imus[0]}", field = "orientation", transform = "quaternion_yaw", unit = "rad" }}'
                "  # Imu: check it is yaw about down (NED), not ENU"
            )
        else:
            lines.append("# no heading source found (NavSatFix has none): map heading by hand")
    else:
        lines.append(
            "# no pose topic found (PoseStamped, PoseWithCovarianceStamped, Odometry or NavSatFix): map it by hand"
        )
    if twists:
        topic, msgtype = twists[0]
        base = _TWIST_FIELDS[short(msgtype)]
        lines += [
            f'u = {{ topic = "{topic}", field = "{base}.linear.x", unit = "m/s" }}  # {short(msgtype)}, body frame',
            f'v = {{ topic = "{topic}", field = "{base}.linear.y", unit = "m/s" }}',
            f'r = {{ topic = "{topic}", field = "{base}.angular.z", unit = "rad/s" }}',
        ]
    used = {t for t, _ in poses[:1] + twists[:1]}
    if not poses:
        used |= {t for t, m in topics if short(m) in ("sensor_msgs/NavSatFix", "sensor_msgs/Imu")}
    rest = [(t, m) for t, m in sorted(topics) if t not in used]
    if rest:
        lines += ["", "# other topics in the log (map them by hand if they carry a signal):"]
        lines += [f"#   {t}  {short(m)}" for t, m in rest]
    return "\n".join(lines) + "\n"
