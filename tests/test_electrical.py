"""Electrical energy from real milliAmpere-shaped logs (issue 19): ordered channel fallbacks, dead
channels, the plausibility check. The logs are written here with the mcap library and rosbags' CDR
serialisation, shaped like the vessel's 2025 DP logs: four thrusters whose motor_state carries
motor_voltage (NaN throughout), motor_current, motor_power (0 throughout), motor_speed,
battery_voltage and battery_current."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

T, HZ, N_THR = 60.0, 10, 4
BATTERY_V = 25.0
RPM = 600.0
MOTOR_STATE = (
    "std_msgs/Header header\nfloat64 motor_voltage\nfloat64 motor_current\nfloat64 motor_power\n"
    "float64 motor_speed\nfloat64 battery_voltage\nfloat64 battery_current\n"
)


def shaft_current(params) -> float:
    """The current whose V*I equals the shaft-power estimate k_P |n|^3 / eta at RPM and BATTERY_V."""
    th = params.thrusters[0]
    return th.k_power * RPM**3 / params.drive_efficiency / BATTERY_V


def write_milliampere_log(
    path, current_a: list[float], motor_voltage=math.nan, motor_power=0.0, battery_voltage=BATTERY_V
) -> None:
    from mcap.writer import Writer

    store = get_typestore(Stores.ROS2_HUMBLE)
    store.register(get_types_from_msg(MOTOR_STATE, "milliampere_msgs/msg/MotorState"))
    T_ = store.types
    t = np.arange(int(T * HZ) + 1) / HZ
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        chans = {}
        topics = {"/navigation/pose": "geometry_msgs/msg/PoseStamped"}
        topics.update(
            {
                f"/actuators/actuator_{i}/thruster/motor_state": "milliampere_msgs/msg/MotorState"
                for i in range(1, N_THR + 1)
            }
        )
        for topic, msgtype in topics.items():
            text, _ = store.generate_msgdef(msgtype, ros_version=2)
            sid = w.register_schema(name=msgtype, encoding="ros2msg", data=text.encode())
            chans[topic] = (w.register_channel(topic=topic, message_encoding="cdr", schema_id=sid), msgtype)
        for tk in t:
            ns = 1_700_000_000 * 10**9 + int(round(tk * 1e9))
            stamp = T_["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
            header = T_["std_msgs/msg/Header"](stamp=stamp, frame_id="piren")
            pose = T_["geometry_msgs/msg/PoseStamped"](
                header=header,
                pose=T_["geometry_msgs/msg/Pose"](
                    position=T_["geometry_msgs/msg/Point"](x=-440.0, y=-330.0 + 0.1 * tk, z=0.0),
                    orientation=T_["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
                ),
            )
            msgs = {"/navigation/pose": pose}
            for i in range(1, N_THR + 1):
                msgs[f"/actuators/actuator_{i}/thruster/motor_state"] = T_["milliampere_msgs/msg/MotorState"](
                    header=header,
                    motor_voltage=motor_voltage,
                    motor_current=current_a[i - 1],
                    motor_power=motor_power,
                    motor_speed=RPM,
                    battery_voltage=battery_voltage,
                    battery_current=26.0,
                )
            for topic, msg in msgs.items():
                cid, msgtype = chans[topic]
                w.add_message(
                    cid, log_time=ns, publish_time=ns, data=bytes(store.serialize_cdr(msg, msgtype))
                )
        w.finish()


def analyze(run_cli, path, db):
    code, out, err = run_cli("analyze", path, "--db", db, "--json")
    assert code == 0, err
    return json.loads(out)


def test_battery_voltage_stands_in_for_a_dead_motor_voltage(run_cli, tmp_path, params):
    amps = shaft_current(params)
    path = tmp_path / "ma.mcap"
    write_milliampere_log(path, [amps] * N_THR)
    doc = analyze(run_cli, path, tmp_path / "m.duckdb")
    assert doc["metrics"]["E_elec_kJ"] == pytest.approx(N_THR * BATTERY_V * amps * T / 1000.0, rel=1e-9)
    for i in map(str, range(1, N_THR + 1)):
        src = doc["signals"]["electrical"][i]
        assert src["power"] == "battery_voltage x motor_current"
        assert "NaN" in src["dead"]["voltage.motor_voltage"]
        assert "constant 0" in src["dead"]["power.motor_power"]
        assert not src["plausibility"]["flagged"] and src["plausibility"]["ratio"] == pytest.approx(
            1.0, rel=1e-6
        )
    # the App. A filter counts real wild points only: the dead channel is not "replaced"
    assert "voltage_1" in doc["filter"] and doc["filter"]["voltage_1"]["source"] == "battery_voltage"
    assert all(f["replaced"] == 0 for f in doc["filter"].values())
    # the source is stored with the run
    import duckdb

    con = duckdb.connect(str(tmp_path / "m.duckdb"), read_only=True)
    rows = con.execute("SELECT thruster, source FROM signal_sources ORDER BY thruster").fetchall()
    con.close()
    assert [r[0] for r in rows] == ["1", "2", "3", "4"]
    assert json.loads(rows[0][1])["power"] == "battery_voltage x motor_current"


def test_a_channel_with_no_valid_sample_is_called_dead(run_cli, tmp_path, params):
    path = tmp_path / "dead.mcap"
    write_milliampere_log(path, [shaft_current(params)] * N_THR, battery_voltage=math.nan)
    doc = analyze(run_cli, path, tmp_path / "d.duckdb")
    assert doc["metrics"]["E_elec_kJ"] is None
    reason = doc["unavailable"]["E_elec_kJ"]
    assert "voltage_1: no live channel" in reason and "all 601 samples NaN" in reason
    assert "--nominal-voltage" in reason
    assert "voltage_1" not in doc["filter"]  # not reported as 601 of 601 samples replaced


def test_a_current_four_times_too_large_is_flagged(run_cli, tmp_path, params):
    amps = shaft_current(params)
    path = tmp_path / "x4.mcap"
    write_milliampere_log(path, [amps, 4 * amps, amps, amps])
    doc = analyze(run_cli, path, tmp_path / "x.duckdb")
    flags = {i: s["plausibility"]["flagged"] for i, s in doc["signals"]["electrical"].items()}
    assert flags == {"1": False, "2": True, "3": False, "4": False}
    assert doc["signals"]["electrical"]["2"]["plausibility"]["ratio"] == pytest.approx(4.0, rel=1e-6)
    assert any("thruster 2's electrical energy is 4.0x" in n for n in doc["notes"])


def test_a_topic_map_field_list_must_hold_field_paths(tmp_path):
    from analytics.topicmap import load_topic_map
    from sim.errors import InputError

    bad = tmp_path / "bad.toml"
    bad.write_text('[thrusters]\nvoltage = { topic = "/a_{i}", field = [] }\n')
    with pytest.raises(InputError, match="field must be a field path or a list"):
        load_topic_map(bad)
