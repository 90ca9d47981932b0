"""Write a simulation log like a milliAmpere sea-trial log (docs/design.md §6).

ROS 2 MCAP (default): one .mcap file (foxglove-sdk's writer), zstd-compressed chunks, summary with statistics and chunk and
message indexes, schemas as ros2msg text with their dependencies, CDR messages, and MCAP metadata
records for provenance. ROS 1 .bag on request: written by rosbags' rosbag1 writer with the message
definitions and MD5 sums in the connection headers. Both also carry the provenance as one JSON
std_msgs/String on `/dock/provenance`, since ROS 1 bags have no metadata records.

Messages are serialised by rosbags; since a log holds tens of thousands of messages of a few
fixed-size types, each type's template is serialised once and the numbers written into copies of it
(sim.fixedlayout; tests check the bytes equal rosbags' own).

Custom message types (package `dock_msgs`, definitions included in the files):
  NorthEastHeading: std_msgs/Header header, float64 north, float64 east, float64 heading
  MotorState:       std_msgs/Header header, float64 motor_voltage [V], float64 motor_current [A],
                    float64 motor_power [W, electrical input], float64 motor_speed [rpm]
  Contact:          std_msgs/Header header (stamp = first touch), float64 north, float64 east,
                    float64 impact_speed [m/s], float64 penetration [m], float64 duration [s]
  Replan:           std_msgs/Header header, float64 solve_time_s, string status
  VesselState:      string id, float64 north, east [m], course [rad], speed [m/s], length, beam [m]
  VesselArray:      std_msgs/Header header, VesselState[] vessels
and nmea_msgs/Sentence (std_msgs/Header header, string sentence), as the nmea_msgs package has it.
A log with traffic (sim.traffic.world) has /sim/traffic (the true vessels, 2 Hz), /perception/vessels
(what the AIS receiver knows, at each report) and /sensors/ais/nmea (every sentence as received).
`/sim/contact` is in a log simulated with contact checks (a map), with one message per event (none
when the hull never touched); `/guidance/replan` is in a log simulated with re-planning.
Actuator topics are numbered from 1 in the vessel file's thruster order; azimuths are in degrees.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from sim import jsonout
from sim.fixedlayout import FixedLayout
from sim.loop import SimLog

CUSTOM_MSGS = {
    "dock_msgs/msg/NorthEastHeading": "std_msgs/Header header\nfloat64 north\nfloat64 east\nfloat64 heading\n",
    "dock_msgs/msg/MotorState": (
        "std_msgs/Header header\nfloat64 motor_voltage\nfloat64 motor_current\nfloat64 motor_power\nfloat64 motor_speed\n"
    ),
    "dock_msgs/msg/Contact": (
        "std_msgs/Header header\nfloat64 north\nfloat64 east\nfloat64 impact_speed\nfloat64 penetration\n"
        "float64 duration\n"
    ),
    "dock_msgs/msg/Replan": "std_msgs/Header header\nfloat64 solve_time_s\nstring status\n",
    "dock_msgs/msg/VesselState": (
        "string id\nfloat64 north\nfloat64 east\nfloat64 course\nfloat64 speed\nfloat64 length\nfloat64 beam\n"
    ),
    "dock_msgs/msg/VesselArray": "std_msgs/Header header\ndock_msgs/VesselState[] vessels\n",
    "nmea_msgs/msg/Sentence": "std_msgs/Header header\nstring sentence\n",
    # a thruster's references as milliAmpere logs them: throttle [% of full], angle [deg]
    "dock_msgs/msg/ActuatorReference": "std_msgs/Header header\nfloat64 throttle_reference\nfloat64 angle_reference\n",
}
# the standard messages the logs use, as ROS 2 Humble defines them (rosbags' ros2_humble store,
# Apache-2.0): registered into an empty typestore, they spare every `dock simulate` the import of
# rosbags' full stores (~250 message classes, 0.1-0.2 s); tests/test_simulator.py holds them against it
ROS2_STANDARD_MSGS = {
    "builtin_interfaces/msg/Time": "int32 sec\nuint32 nanosec\n",
    "std_msgs/msg/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "std_msgs/msg/String": "string data\n",
    "std_msgs/msg/Float64": "float64 data\n",
    "geometry_msgs/msg/Point": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/msg/Quaternion": "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n",
    "geometry_msgs/msg/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/msg/Pose": "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n",
    "geometry_msgs/msg/PoseStamped": "std_msgs/Header header\ngeometry_msgs/Pose pose\n",
    "geometry_msgs/msg/Twist": "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n",
    "geometry_msgs/msg/TwistStamped": "std_msgs/Header header\ngeometry_msgs/Twist twist\n",
    "geometry_msgs/msg/Wrench": "geometry_msgs/Vector3 force\ngeometry_msgs/Vector3 torque\n",
    "geometry_msgs/msg/WrenchStamped": "std_msgs/Header header\ngeometry_msgs/Wrench wrench\n",
    "sensor_msgs/msg/Range": (
        "uint8 ULTRASOUND=0\nuint8 INFRARED=1\nstd_msgs/Header header\nuint8 radiation_type\nfloat32 field_of_view\n"
        "float32 min_range\nfloat32 max_range\nfloat32 range\n"
    ),
}
CONTACT_FIELDS = ("north", "east", "impact_speed", "penetration", "duration")
FRAME_ID = "piren"
LOG_FORMATS = ("mcap", "bag")


def make_typestore(ros_version: int):
    """The typestore the logs are written with: ROS 2's standard messages the logs use (from their
    definitions, not rosbags' whole Humble store) or ROS 1 Noetic's store, plus dock_msgs."""
    ros2 = ros_version == 2
    store = get_typestore(Stores.EMPTY if ros2 else Stores.ROS1_NOETIC)
    types = {}
    for name, text in {**(ROS2_STANDARD_MSGS if ros2 else {}), **CUSTOM_MSGS}.items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


def topics(n_thrusters: int, contact: bool = False, replan: bool = False) -> dict[str, str]:
    """Topic -> message type of a log (docs/design.md §6); `contact`/`replan`: the simulator's event topics."""
    out = {
        "/navigation/pose": "geometry_msgs/msg/PoseStamped",
        "/navigation/twist_body": "geometry_msgs/msg/TwistStamped",
        "/guidance/reference/pose": "dock_msgs/msg/NorthEastHeading",
        "/guidance/reference/velocity": "dock_msgs/msg/NorthEastHeading",
        "/guidance/reference/acceleration": "dock_msgs/msg/NorthEastHeading",
        "/guidance/waypoint": "dock_msgs/msg/NorthEastHeading",
        "/dynamic_positioning/control_action": "geometry_msgs/msg/Wrench",
        "/supervisor/mode": "std_msgs/msg/String",
        "/dock/provenance": "std_msgs/msg/String",
    }
    for i in range(1, n_thrusters + 1):
        out[f"/actuators/actuator_{i}/azimuth_angle"] = "std_msgs/msg/Float64"
        out[f"/actuators/actuator_{i}/thruster/motor_state"] = "dock_msgs/msg/MotorState"
        out[f"/actuator_ref_{i}"] = "dock_msgs/msg/ActuatorReference"
    if contact:
        out["/sim/contact"] = "dock_msgs/msg/Contact"
    if replan:
        out["/guidance/replan"] = "dock_msgs/msg/Replan"
    return out


def log_topics(log: SimLog) -> dict[str, str]:
    out = topics(log.rpm.shape[0], contact=log.min_clearance_m is not None, replan=bool(log.replans))
    if log.phase_events:  # a crossing's berth phase (docs/design.md §9)
        out["/guidance/phase"] = "std_msgs/msg/String"
        out["/dynamic_positioning/hold_force"] = "geometry_msgs/msg/WrenchStamped"
        out["/dynamic_positioning/hold_demand"] = "std_msgs/msg/Float64"  # the push the hold wanted [N]
        out["/dynamic_positioning/hold_event"] = "std_msgs/msg/String"  # saturated / unsaturated
        out.update({f"/sim/range/{name}": "sensor_msgs/msg/Range" for name in log.ranges})
    if log.encounters:  # the plan's COLREGs encounters, one JSON object each (docs/design.md §10)
        out["/guidance/encounter"] = "std_msgs/msg/String"
    if log.traffic is not None:  # other vessels (docs/design.md §9)
        out["/sim/traffic"] = out["/perception/vessels"] = "dock_msgs/msg/VesselArray"
        out["/sensors/ais/nmea"] = "nmea_msgs/msg/Sentence"
    return out


AIS_SLOT_S = 60.0 / 2250  # one TDMA slot of the AIS channel


def traffic_events(log: SimLog) -> list:
    """A run's traffic topics as (t, topic, type, fields): the true vessels at TRUTH_RATE_HZ, the
    receiver's vessels at every report and each NMEA line, within the log's time."""
    world = log.traffic
    if world is None:
        return []
    from sim.traffic.world import TRUTH_RATE_HZ

    t_end = float(log.t[-1])
    ticks = np.arange(0.0, t_end + 1e-9, 1.0 / TRUTH_RATE_HZ)
    array = "dock_msgs/msg/VesselArray"
    out = [
        (float(t), "/sim/traffic", array, {"vessels": vs}) for t, vs in zip(ticks, world.true_states(ticks))
    ]
    out += [
        (t, "/perception/vessels", array, {"vessels": vs}) for t, vs in world.perceived() if 0 <= t <= t_end
    ]
    same_second: dict[float, int] = {}
    for t_unix, line in world.lines:  # sentences of one second in successive AIS slots (26.7 ms)
        slot = same_second[t_unix] = same_second.get(t_unix, -1) + 1
        t = t_unix - world.departure_unix + AIS_SLOT_S * slot
        if 0.0 <= t <= t_end:
            out.append((t, "/sensors/ais/nmea", "nmea_msgs/msg/Sentence", {"sentence": line}))
    return out


RANGE_SENSOR = {
    "radiation_type": 0,
    "field_of_view": 0.26,
    "min_range": 0.1,
    "max_range": 1.0,
}  # ULTRASOUND, 15 deg


def berth_events(log: SimLog) -> list:
    """A crossing's berth topics as (t, topic, type, fields): the phase at each change, the hold push
    and every range reading at each log tick (NaN: no echo or a dropout)."""
    if not log.phase_events:
        return []
    out = [(t, "/guidance/phase", "std_msgs/msg/String", {"data": name}) for t, name in log.phase_events]
    out += [(t, "/dynamic_positioning/hold_event", "std_msgs/msg/String", {"data": text})
            for t, text in log.hold_events or ()]  # fmt: skip
    fx, fy, n = log.hold_force[:3]
    demand = log.hold_force[3] if len(log.hold_force) > 3 else None
    for k, t in enumerate(log.t.tolist()):
        out.append((t, "/dynamic_positioning/hold_force", "geometry_msgs/msg/WrenchStamped",
                    {"X": float(fx[k]), "Y": float(fy[k]), "N": float(n[k])}))  # fmt: skip
        if demand is not None and demand[k] > 0:
            out.append((t, "/dynamic_positioning/hold_demand", "std_msgs/msg/Float64", {"data": float(demand[k])}))
        for name, values in log.ranges.items():
            out.append(
                (
                    t,
                    f"/sim/range/{name}",
                    "sensor_msgs/msg/Range",
                    {**RANGE_SENSOR, "range": float(values[k])},
                )
            )
    return out


# --- message construction ------------------------------------------------------------------------


class MessageFactory:
    """Builds message objects of one typestore from flat field dicts (the same code for ROS 1 and 2)."""

    def __init__(self, store):
        self.T = store.types
        self.ros1 = "seq" in self.T["std_msgs/msg/Header"].__dataclass_fields__

    def header(self, f):
        stamp = self.T["builtin_interfaces/msg/Time"](sec=f["sec"], nanosec=f["nanosec"])
        if self.ros1:  # ROS 1 headers carry a sequence number
            return self.T["std_msgs/msg/Header"](seq=f["seq"], stamp=stamp, frame_id=FRAME_ID)
        return self.T["std_msgs/msg/Header"](stamp=stamp, frame_id=FRAME_ID)

    def vec(self, x, y, z):
        return self.T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)

    def build(self, msgtype: str, f: dict):
        T = self.T
        if msgtype == "geometry_msgs/msg/PoseStamped":
            pose = T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=f["x"], y=f["y"], z=0.0),
                orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=f["qz"], w=f["qw"]),
            )
            return T[msgtype](header=self.header(f), pose=pose)
        if msgtype == "geometry_msgs/msg/TwistStamped":
            twist = T["geometry_msgs/msg/Twist"](
                linear=self.vec(f["u"], f["v"], 0.0), angular=self.vec(0.0, 0.0, f["r"])
            )
            return T[msgtype](header=self.header(f), twist=twist)
        if msgtype == "dock_msgs/msg/NorthEastHeading":
            return T[msgtype](header=self.header(f), north=f["north"], east=f["east"], heading=f["heading"])
        if msgtype == "dock_msgs/msg/MotorState":
            return T[msgtype](header=self.header(f), **{k: f[k] for k in MOTOR_FIELDS})
        if msgtype == "dock_msgs/msg/ActuatorReference":
            return T[msgtype](header=self.header(f), **{k: f[k] for k in REFERENCE_FIELDS})
        if msgtype == "geometry_msgs/msg/Wrench":
            return T[msgtype](force=self.vec(f["X"], f["Y"], 0.0), torque=self.vec(0.0, 0.0, f["N"]))
        if msgtype == "geometry_msgs/msg/WrenchStamped":
            return T[msgtype](header=self.header(f), wrench=self.build("geometry_msgs/msg/Wrench", f))
        if msgtype == "sensor_msgs/msg/Range":
            fields = {k: f[k] for k in ("field_of_view", "min_range", "max_range", "range")}
            return T[msgtype](header=self.header(f), radiation_type=np.uint8(f["radiation_type"]), **fields)
        if msgtype == "dock_msgs/msg/Contact":
            return T[msgtype](header=self.header(f), **{k: f[k] for k in CONTACT_FIELDS})
        if msgtype == "dock_msgs/msg/Replan":
            return T[msgtype](header=self.header(f), solve_time_s=f["solve_time_s"], status=f["status"])
        if msgtype == "dock_msgs/msg/VesselArray":
            state = T["dock_msgs/msg/VesselState"]
            return T[msgtype](header=self.header(f), vessels=[state(**v) for v in f["vessels"]])
        if msgtype == "nmea_msgs/msg/Sentence":
            return T[msgtype](header=self.header(f), sentence=f["sentence"])
        if msgtype == "std_msgs/msg/Float64":
            return T[msgtype](data=f["data"])
        if msgtype == "std_msgs/msg/String":
            return T[msgtype](data=f["data"])
        raise KeyError(msgtype)


MOTOR_FIELDS = ("motor_voltage", "motor_current", "motor_power", "motor_speed")
REFERENCE_FIELDS = ("throttle_reference", "angle_reference")


def tick_modes(log: SimLog, mode: str) -> list[str]:
    """/supervisor/mode at every log tick: `mode`, or DIRECT_MODE inside the log's direct spans."""
    from sim.excitation import DIRECT_MODE
    spans = log.direct_spans if log.direct_spans is not None else np.zeros((0, 2))
    inside = np.zeros(len(log.t), dtype=bool)
    for a, b in spans:
        inside |= (log.t >= a) & (log.t < b)
    return [DIRECT_MODE if d else mode for d in inside]


def _columns(log: SimLog) -> list[tuple[str, str, dict[str, np.ndarray], np.ndarray]]:
    """(topic, type, columns by field path, tick indices) for every fixed-size topic of the log."""
    K = len(log.t)
    ticks = np.arange(K)
    stamps = log.start_time_ns + np.round(log.t * 1e9).astype(np.int64)
    sec, nsec = (stamps // 10**9).astype(np.int64), (stamps % 10**9).astype(np.int64)
    x, nav = log.state, ticks
    if log.nav_ticks is not None:  # the navigation sensor's own rate and noise (sim.navigation)
        x, nav = log.nav_state, log.nav_ticks
    pose = {
        "pose.position.x": x[0],
        "pose.position.y": x[1],
        "pose.orientation.z": np.sin(0.5 * x[2]),
        "pose.orientation.w": np.cos(0.5 * x[2]),
    }
    twist = {"twist.linear.x": x[3], "twist.linear.y": x[4], "twist.angular.z": x[5]}
    out = [
        ("/navigation/pose", "geometry_msgs/msg/PoseStamped", pose, nav),
        ("/navigation/twist_body", "geometry_msgs/msg/TwistStamped", twist, nav),
    ]
    for name, arr in (("pose", log.ref_pose), ("velocity", log.ref_vel), ("acceleration", log.ref_acc)):
        out.append(
            (
                f"/guidance/reference/{name}",
                "dock_msgs/msg/NorthEastHeading",
                {"north": arr[0], "east": arr[1], "heading": arr[2]},
                ticks,
            )
        )
    out.append(
        (
            "/dynamic_positioning/control_action",
            "geometry_msgs/msg/Wrench",
            {"force.x": log.tau[0], "force.y": log.tau[1], "torque.z": log.tau[2]},
            ticks,
        )
    )
    max_rpm = log.max_rpm if log.max_rpm is not None else np.full(log.rpm.shape[0], 1000.0)
    for i in range(log.rpm.shape[0]):
        out.append(
            (
                f"/actuators/actuator_{i + 1}/azimuth_angle",
                "std_msgs/msg/Float64",
                {"data": np.degrees(log.azimuth[i])},
                ticks,
            )
        )
        motor = dict(zip(MOTOR_FIELDS, (log.voltage[i], log.current[i], log.power[i], log.rpm[i])))
        out.append(
            (f"/actuators/actuator_{i + 1}/thruster/motor_state", "dock_msgs/msg/MotorState", motor, ticks)
        )
        refs = {
            "throttle_reference": 100.0 * log.rpm_cmd[i] / max_rpm[i],
            "angle_reference": np.degrees(log.azimuth_cmd[i]),
        }
        out.append((f"/actuator_ref_{i + 1}", "dock_msgs/msg/ActuatorReference", refs, ticks))
    slow = ticks[::10]  # 1 Hz
    g = log.goal
    out.append(
        (
            "/guidance/waypoint",
            "dock_msgs/msg/NorthEastHeading",
            {
                "north": np.full(len(slow), g[0]),
                "east": np.full(len(slow), g[1]),
                "heading": np.full(len(slow), g[2]),
            },
            slow,
        )
    )
    for _topic, msgtype, cols, idx in out:
        if "Stamped" in msgtype or msgtype.startswith("dock_msgs"):
            cols.update({"header.stamp.sec": sec[idx], "header.stamp.nanosec": nsec[idx]})
    return out


def log_columns(log: SimLog) -> dict[str, tuple[np.ndarray, dict[str, np.ndarray]]]:
    """Every fixed-size topic of the log as (log times [ns], {field path: values}): what a written
    log of the run carries, before anything is encoded (the sweep computes metrics from these)."""
    stamps = log.start_time_ns + np.round(log.t * 1e9).astype(np.int64)
    factory = MessageFactory(make_typestore(2))
    out = {}
    for topic, msgtype, cols, idx in _columns(log):
        # the fields a message sets to constants (z, the quaternion's x and y, ...) as columns too
        for name, value in _numeric_leaves(factory.build(msgtype, SAMPLE)):
            cols.setdefault(name, np.full(len(idx), float(value)))
        out[topic] = (stamps[idx], cols)
    for t, topic, _, fields in traffic_events(log):  # sequences of messages: a list per message
        if topic == "/sim/traffic":
            t_ns, cols = out.setdefault(topic, ([], {"vessels": []}))
            t_ns.append(log.start_time_ns + int(round(t * 1e9)))
            cols["vessels"].append(fields["vessels"])
    return out


def _numeric_leaves(msg, prefix: str = ""):
    for key in msg.__dataclass_fields__:
        if key == "__msgtype__":
            continue
        value = getattr(msg, key)
        if hasattr(value, "__dataclass_fields__"):
            yield from _numeric_leaves(value, f"{prefix}{key}.")
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            yield f"{prefix}{key}", value


SAMPLE = {
    "sec": 0,
    "nanosec": 0,
    "seq": 0,
    "x": 0.0,
    "y": 0.0,
    "qz": 0.0,
    "qw": 1.0,
    "u": 0.0,
    "v": 0.0,
    "r": 0.0,
    "north": 0.0,
    "east": 0.0,
    "heading": 0.0,
    "X": 0.0,
    "Y": 0.0,
    "N": 0.0,
    "data": 0.0,
    **dict.fromkeys(MOTOR_FIELDS, 0.0),
    **dict.fromkeys(REFERENCE_FIELDS, 0.0),
}


def encoded_messages(
    log: SimLog, store, serialize, mode: str, provenance: dict
) -> list[tuple[int, str, bytes]]:
    """Every message of the log as (log_time_ns, topic, serialised bytes), in time order."""
    factory = MessageFactory(store)
    stamps = log.start_time_ns + np.round(log.t * 1e9).astype(np.int64)
    per_tick: list[list[tuple[str, bytes]]] = [[] for _ in range(len(log.t))]
    for topic, msgtype, cols, idx in _columns(log):
        if factory.ros1 and "header.stamp.sec" in cols:  # ROS 1 numbers each topic's messages from 1
            cols["header.seq"] = np.arange(1, 1 + len(idx), dtype=np.int64)
        layout = FixedLayout(store, serialize, msgtype, factory.build(msgtype, SAMPLE))
        for k, data in zip(idx.tolist(), layout.encode(cols)):
            per_tick[k].append((topic, data))
    string = "std_msgs/msg/String"
    prov = bytes(serialize(factory.build(string, {"data": json.dumps(provenance, sort_keys=True)}), string))
    modes = tick_modes(log, mode)
    mode_msgs = {m: bytes(serialize(factory.build(string, {"data": m}), string)) for m in set(modes)}
    out = [(int(stamps[0]), "/dock/provenance", prov)]
    for k, msgs in enumerate(per_tick):
        ns = int(stamps[k])
        out += [(ns, topic, data) for topic, data in msgs]
        if k % 10 == 0 or modes[k] != modes[k - 1]:  # at 1 Hz, and at every switch
            out.append((ns, "/supervisor/mode", mode_msgs[modes[k]]))
    events = []  # sparse, timed between ticks: serialised one by one, then merged in time order
    for c in log.contacts:
        events.append(
            (
                c.t_start,
                "/sim/contact",
                "dock_msgs/msg/Contact",
                {
                    "north": c.north,
                    "east": c.east,
                    "impact_speed": c.impact_speed,
                    "penetration": c.penetration,
                    "duration": c.t_end - c.t_start,
                },
            )
        )
    for r in log.replans:
        events.append(
            (
                r.t,
                "/guidance/replan",
                "dock_msgs/msg/Replan",
                {"solve_time_s": r.solve_time_s, "status": r.status},
            )
        )
    events += berth_events(log)
    events += traffic_events(log)
    events += [(float(e.get("t_s", 0.0)), "/guidance/encounter", "std_msgs/msg/String",
                {"data": jsonout.dumps(e, sort_keys=True)}) for e in log.encounters or ()]  # fmt: skip
    seqs: dict[str, int] = {}
    for t, topic, msgtype, fields in events:
        ns = log.start_time_ns + int(round(t * 1e9))
        seqs[topic] = seqs.get(topic, 0) + 1  # per topic, as ROS 1 publishers number them
        header = {"sec": ns // 10**9, "nanosec": ns % 10**9, "seq": seqs[topic]}
        out.append((ns, topic, bytes(serialize(factory.build(msgtype, {**header, **fields}), msgtype))))
    out.sort(key=lambda m: m[0])  # stable: ticks keep their order
    return out


# --- writers -------------------------------------------------------------------------------------


def write_mcap(
    path: str | Path, log: SimLog, metadata: dict[str, dict[str, str]], mode: str = "ocp-tp", **writer_options
) -> int:
    """Write a ROS 2 MCAP file atomically; returns the message count.

    Written by foxglove-sdk's MCAP writer (Rust; zstd chunks of 1 MiB, every index, CRCs and the
    statistics), about 4x faster than the pure-Python `mcap.writer.Writer`, whose per-message work
    bounded the simulator's real-time factor. `writer_options` (compression, chunk_size,
    use_chunking, index_types, ...) select that pure-Python writer instead, for the file variants
    the reader is tested on."""
    store = make_typestore(2)
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    provenance = {k: v for rec in metadata.values() for k, v in rec.items()}
    messages = encoded_messages(log, store, store.serialize_cdr, mode, provenance)
    schemas = {
        topic: (msgtype, store.generate_msgdef(msgtype, ros_version=2)[0])
        for topic, msgtype in log_topics(log).items()
    }
    metadata = {name: {k: str(v) for k, v in record.items()} for name, record in metadata.items()}
    write = _write_with_mcap if writer_options else _write_with_foxglove
    write(tmp, schemas, messages, metadata, **writer_options)
    tmp.replace(path)
    return len(messages)


def _write_with_foxglove(path: Path, schemas, messages, metadata) -> None:
    import foxglove
    from foxglove.mcap import MCAPCompression, MCAPWriteOptions

    context = foxglove.Context()  # this file's channels only (a sweep writes logs side by side)
    options = MCAPWriteOptions(
        compression=MCAPCompression.Zstd, profile="ros2", chunk_size=1024 * 1024, compression_threads=0
    )
    writer = foxglove.open_mcap(path, allow_overwrite=True, context=context, writer_options=options)
    try:
        log = {
            topic: foxglove.Channel(
                topic,
                message_encoding="cdr",
                schema=foxglove.Schema(name=msgtype, encoding="ros2msg", data=text.encode()),
                context=context,
            ).base.log  # the Rust channel's log(bytes, log_time): skips the wrapper's type checks
            for topic, (msgtype, text) in schemas.items()
        }
        for ns, topic, data in messages:
            log[topic](data, ns)
        for name, record in metadata.items():
            writer.write_metadata(name, record)
    finally:
        writer.close()


def _write_with_mcap(path: Path, schemas, messages, metadata, **writer_options) -> None:
    from mcap.writer import CompressionType, Writer

    with path.open("wb") as stream:
        options = {"compression": CompressionType.ZSTD, "chunk_size": 1024 * 1024, **writer_options}
        writer = Writer(stream, **options)
        writer.start(profile="ros2", library="ferry-dock sim")
        channels = {}
        for topic, (msgtype, text) in schemas.items():
            schema = writer.register_schema(name=msgtype, encoding="ros2msg", data=text.encode())
            channels[topic] = writer.register_channel(topic=topic, message_encoding="cdr", schema_id=schema)
        for ns, topic, data in messages:
            writer.add_message(channels[topic], log_time=ns, data=data, publish_time=ns)
        for name, record in metadata.items():
            writer.add_metadata(name, record)
        writer.finish()


def write_bag(
    path: str | Path,
    log: SimLog,
    metadata: dict[str, dict[str, str]],
    mode: str = "ocp-tp",
    compression: str | None = None,
    chunk_bytes: int | None = None,
) -> int:
    """Write a ROS 1 bag atomically; returns the message count. `compression`: None, "bz2" or "lz4";
    `chunk_bytes`: the chunk size (rosbags' default is 1 MiB, as rosbag record's 768 KiB is close)."""
    from rosbags.rosbag1 import Writer

    store = make_typestore(1)
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp.bag")
    tmp.unlink(missing_ok=True)
    provenance = {k: v for rec in metadata.values() for k, v in rec.items()}
    messages = encoded_messages(log, store, store.serialize_ros1, mode, provenance)
    writer = Writer(tmp)
    if compression:  # before the bag is opened (rosbags refuses it after)
        writer.set_compression(getattr(Writer.CompressionFormat, compression.upper()))
    if chunk_bytes:
        writer.chunk_threshold = chunk_bytes
    with writer:
        conns = {
            topic: writer.add_connection(topic, msgtype, typestore=store)
            for topic, msgtype in log_topics(log).items()
        }
        for ns, topic, data in messages:
            writer.write(conns[topic], ns, data)
    tmp.replace(path)
    return len(messages)
