"""Trajectories out (`dock export`): a plan or a log's executed track as TUM, CSV or an MCAP that
Foxglove shows (nav_msgs/Path of the track, the harbour as visualization_msgs/MarkerArray).

Frame mapping (TUM and MCAP): x = north, y = east, z = down (0), orientation = the heading as a
rotation about the down axis (NED): q = (w, x, y, z) = (cos psi/2, 0, 0, sin psi/2). TUM's time is
seconds: from the plan's start for a plan, the log time (seconds since the epoch) for a log, so
`evo_ape tum plan.tum track.tum` compares them after aligning (--align, as the clocks differ).
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from analytics.tables import column_name
from sim.errors import InputError, field_error

FORMATS = ("tum", "csv", "mcap")


@dataclass
class Track:
    """A pose track: time [s] and north, east [m], heading [rad]; `what` says where it came from."""

    t: np.ndarray
    north: np.ndarray
    east: np.ndarray
    heading: np.ndarray
    what: str
    frame: str = ""
    t0_unix_s: float = 0.0  # the wall-clock time of t = 0 (a plan's departure, a log's first pose)
    time_base: str = (
        "t_s"  # the time column's name: t_unix_s (wall clock) or t_s (from t = 0 or a given time)
    )


def track_of(path: str | Path, topic_map: str | Path | None = None) -> Track:
    """The states of a trajectory file (*.traj.json), or the executed track of a log (its pose
    signals, through the topic map, as `analyze` reads them)."""
    from analytics.reader import sniff

    path = Path(path)
    if path.is_file() and sniff(path) == "unknown":  # not a log: a trajectory file (or an error saying why)
        from planner_service.trajectory import read_trajectory

        traj = read_trajectory(path)
        msg = traj.message
        return Track(
            traj.t - traj.t[0], traj.x[0], traj.x[1], traj.x[2], "plan", msg.frame.name, msg.departure_unix
        )
    from analytics.analyze import metadata_frame
    from analytics.ingest import connect, ingest
    from analytics.topicmap import load_series, load_topic_map

    tmap = load_topic_map(topic_map)
    with tempfile.TemporaryDirectory() as tmp:
        con = connect(Path(tmp) / "export.duckdb")
        try:
            run_id = ingest(con, path).run_id
            series = {}
            for key in ("north", "east", "heading"):
                s, why = load_series(con, run_id, tmap.signals[key])
                if s is None:
                    raise InputError(f"{path}: no executed track ({key}: {why})")
                series[key] = s
            frame = metadata_frame(con, run_id) or ""
        finally:
            con.close()
    t_ns = series["north"].t_ns
    east = np.interp(t_ns, series["east"].t_ns, series["east"].values)
    heading = np.interp(t_ns, series["heading"].t_ns, np.unwrap(series["heading"].values))
    return Track(
        (t_ns - t_ns[0]) / 1e9, series["north"].values, east, heading, "log", frame, int(t_ns[0]) / 1e9
    )


T0_CHOICES = ("log", "zero")


def on_clock(track: Track, t0: str) -> Track:
    """The track's times on the chosen clock: `log` (default) the wall clock, a plan's from its
    departure and a log's its log time, so a plan and the log of its flight share time stamps;
    `zero` from the track's own start; a number: seconds since that Unix time."""
    import dataclasses

    if t0 == "log":
        if track.what == "plan" and track.t0_unix_s <= 0:
            raise InputError(
                "t0 log: the plan records no departure time (planned before departures were); use t0 zero",
                ("t0",),
            )
        return dataclasses.replace(track, t=track.t + track.t0_unix_s, time_base="t_unix_s")
    if t0 == "zero":
        return dataclasses.replace(track, time_base="t_s")
    try:
        origin = float(t0)
    except ValueError:
        raise field_error("t0", f"{t0!r}: must be log, zero or seconds since the Unix epoch") from None
    if not np.isfinite(origin):
        raise field_error("t0", f"{t0!r}: must be finite")
    return dataclasses.replace(
        track, t=track.t + track.t0_unix_s - origin, time_base=f"t_since_{origin:.0f}_s"
    )


def quaternion_ned(heading: np.ndarray) -> np.ndarray:
    """(N, 4) quaternions [qx, qy, qz, qw] of a rotation by `heading` about the down axis."""
    return np.c_[np.zeros_like(heading), np.zeros_like(heading), np.sin(heading / 2), np.cos(heading / 2)]


def write_tum(track: Track, out: Path) -> None:
    q = quaternion_ned(track.heading)
    rows = np.c_[track.t, track.north, track.east, np.zeros_like(track.t), q]
    _atomic(out, lambda fh: np.savetxt(fh, rows, fmt="%.9f", delimiter=" "))


def write_csv(track: Track, out: Path) -> None:
    rows = np.c_[track.t, track.north, track.east, np.degrees(track.heading)]
    header = f"{track.time_base},north_m,east_m,heading_deg"
    _atomic(out, lambda fh: np.savetxt(fh, rows, fmt="%.9f", delimiter=",", header=header, comments=""))


def write_scene_mcap(track: Track, out: Path, harbour=None) -> None:
    """nav_msgs/Path on /track (or /plan) and the harbour's polygons as a MarkerArray on /harbour."""
    from mcap.writer import CompressionType, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    msgs = _SceneMessages(store.types)
    t0_ns = int(round(track.t[0] * 1e9))  # the track's first time on its clock (export's --t0)
    path_msg = msgs.path(track, t0_ns)
    polygons = harbour.polygons if harbour is not None else ()
    markers = [msgs.ring_marker(k, poly, t0_ns) for k, poly in enumerate(polygons)]
    topic = "/plan" if track.what == "plan" else "/track"

    def write(fh) -> None:
        w = Writer(fh, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="ferry-dock export")
        for name, msg, msgtype in (
            (topic, path_msg, "nav_msgs/msg/Path"),
            (
                "/harbour",
                store.types["visualization_msgs/msg/MarkerArray"](markers=markers),
                "visualization_msgs/msg/MarkerArray",
            ),
        ):
            text, _ = store.generate_msgdef(msgtype, ros_version=2)
            schema = w.register_schema(name=msgtype, encoding="ros2msg", data=text.encode())
            channel = w.register_channel(topic=name, message_encoding="cdr", schema_id=schema)
            w.add_message(
                channel, log_time=t0_ns, publish_time=t0_ns, data=bytes(store.serialize_cdr(msg, msgtype))
            )
        w.add_metadata(
            "dock_export",
            {
                "source": track.what,
                "frame": track.frame or "ned",
                "frame_mapping": "x=north y=east z=down, yaw=heading",
            },
        )
        w.finish()

    _atomic(out, write, binary=True)


class _SceneMessages:
    """The ROS 2 messages of a scene (rosbags' Humble types): stamps, headers, a Path, ring markers."""

    def __init__(self, types):
        self.T = types

    def header(self, ns: int):
        T = self.T
        stamp = T["builtin_interfaces/msg/Time"](sec=int(ns // 10**9), nanosec=int(ns % 10**9))
        return T["std_msgs/msg/Header"](stamp=stamp, frame_id="ned")

    def point(self, n: float, e: float):
        return self.T["geometry_msgs/msg/Point"](x=float(n), y=float(e), z=0.0)

    def pose(self, n: float, e: float, q=(0.0, 0.0, 0.0, 1.0)):
        T = self.T
        orientation = T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3])
        return T["geometry_msgs/msg/Pose"](position=self.point(n, e), orientation=orientation)

    def path(self, track: Track, t0_ns: int):
        T = self.T
        q = quaternion_ned(track.heading)
        poses = [
            T["geometry_msgs/msg/PoseStamped"](
                header=self.header(int(round(t * 1e9))), pose=self.pose(n, e, qq)
            )
            for t, n, e, qq in zip(track.t, track.north, track.east, q)
        ]
        return T["nav_msgs/msg/Path"](header=self.header(t0_ns), poses=poses)

    def ring_marker(self, k: int, poly, t0_ns: int):
        """A polygon's outline as a closed LINE_STRIP marker in the harbour namespace."""
        T = self.T
        ring = [self.point(n, e) for n, e in poly.vertices] + [self.point(*poly.vertices[0])]
        return T["visualization_msgs/msg/Marker"](
            header=self.header(t0_ns),
            ns="harbour",
            id=k,
            type=4,
            action=0,  # LINE_STRIP, ADD
            pose=self.pose(0.0, 0.0),
            scale=T["geometry_msgs/msg/Vector3"](x=0.3, y=0.0, z=0.0),
            color=T["std_msgs/msg/ColorRGBA"](r=0.55, g=0.45, b=0.3, a=1.0),
            lifetime=T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0),
            frame_locked=False,
            points=ring,
            colors=[],
            texture_resource="",
            texture=T["sensor_msgs/msg/CompressedImage"](
                header=self.header(0), format="", data=np.zeros(0, np.uint8)
            ),
            uv_coordinates=[],
            text=str(poly.id),
            mesh_resource="",
            mesh_file=T["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, np.uint8)),
            mesh_use_embedded_materials=False,
        )


def _atomic(out: Path, write, binary: bool = False) -> None:
    tmp = out.with_name(out.name + ".tmp")
    with open(tmp, "wb" if binary else "w") as fh:
        write(fh)
    tmp.replace(out)  # never a half-written file under the requested name


def export(path: str | Path, fmt: str, out: Path, topic_map=None, harbour=None, t0: str = "log") -> Track:
    if fmt not in FORMATS:
        raise field_error("format", f"{fmt!r}: must be one of {', '.join(FORMATS)}")
    track = on_clock(track_of(path, topic_map), t0)
    if fmt == "mcap" and track.t.min() < 0:
        raise field_error(
            "t0", f"{t0}: the track starts {-track.t.min():.3f} s before it; MCAP times cannot be negative"
        )
    if len(track.t) < 2 or not np.isfinite(np.c_[track.t, track.north, track.east, track.heading]).all():
        raise InputError(f"{path}: the track has {len(track.t)} samples or non-finite values")
    {"tum": write_tum, "csv": write_csv}.get(fmt, lambda tr, o: write_scene_mcap(tr, o, harbour))(track, out)
    return track


SIGNAL_COLUMNS = (
    "north",
    "east",
    "heading",
    "ref_north",
    "ref_east",
    "ref_heading",
    "P_elec_W",
    "E_elec_kJ",
    "E_mech",
    "p_e",
    "psi_e",
    "IAE",
    "C",
    "AWT",
)
# the exported name of each signal: its unit in the name (IAE, C, AWT and E_mech are the thesis's
# dimensionless indices; rpm is a unit)
CSV_NAMES = {
    "north": "north_m",
    "east": "east_m",
    "heading": "heading_rad",
    "ref_north": "ref_north_m",
    "ref_east": "ref_east_m",
    "ref_heading": "ref_heading_rad",
    "p_e": "p_e_m",
    "psi_e": "psi_e_rad",
}


def write_signals_csv(analysis, out_dir: Path) -> Path:
    """The signals a run's metrics were computed from, on their common time base, one CSV per run:
    DIR/run_<run uuid>.csv (so exports of many runs accumulate). Time twice: `t_s` from the first
    pose and `t_unix_s` on the log's clock (the clock `dock export` uses by default). Columns missing
    from a log are left out; per-thruster shaft speed and azimuth are rpm_<i>, azimuth_<i>_rad."""
    out_dir.mkdir(parents=True, exist_ok=True)
    names, cols = ["t_s", "t_unix_s"], [analysis.t, analysis.t + analysis.t0_unix_s]
    for key in SIGNAL_COLUMNS:
        v = analysis.series.get(key)
        if isinstance(v, np.ndarray) and v.shape == analysis.t.shape:
            names.append(CSV_NAMES.get(key) or column_name(key))
            cols.append(v)
    for key in ("rpm", "azimuth"):
        v = analysis.series.get(key)
        if isinstance(v, np.ndarray) and v.ndim == 2 and v.shape[1] == len(analysis.t):
            for i, row in enumerate(v, start=1):
                names.append(f"{key}_{i}" if key == "rpm" else f"{key}_{i}_rad")
                cols.append(row)
    target = out_dir / f"run_{analysis.run['run_uuid']}.csv"
    _atomic(
        target,
        lambda fh: np.savetxt(  # the epoch time to the nanosecond, the rest to 9 significant digits
            fh,
            np.c_[tuple(cols)],
            fmt=["%.9g", "%.9f"] + ["%.9g"] * (len(cols) - 2),
            delimiter=",",
            header=",".join(names),
            comments="",
        ),
    )
    return target
