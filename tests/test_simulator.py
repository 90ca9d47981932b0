"""The closed-loop simulator: tracking, DP in wind, allocation, actuator limits, logs, determinism."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sim.allocation import NscaAllocator
from sim.controller import DpController
from sim.environment import WindConfig
from sim.fixedlayout import FixedLayout
from sim.logwriter import SAMPLE, MessageFactory, _columns, make_typestore, topics, write_bag, write_mcap
from sim.loop import SimConfig, simulate
from sim.publisher import TrajectoryPublisher
from sim.vessel import configuration_matrix, wrap_angle

TRACKING_BOUND_M = 1.5


@pytest.fixture(scope="module")
def flights(plans, params):
    """Each bundled plan flown in calm water (default sensor faults on)."""
    return {name: simulate(params, r.t, r.x, SimConfig(seed=1)) for name, r in plans.items()}


@pytest.mark.parametrize("name", ["s1", "s2", "s3"])
@pytest.mark.slow
def test_calm_water_tracking(flights, plans, name, params):
    log = flights[name]
    err = np.hypot(log.state[0] - log.ref_pose[0], log.state[1] - log.ref_pose[1])
    summary = log.summary(np.array([t.max_rpm for t in params.thrusters]))
    print(name, summary)
    assert err.max() < TRACKING_BOUND_M
    goal = plans[name].x[:, -1]
    assert np.hypot(*(log.state[:2, -1] - goal[:2])) < 0.3
    assert np.degrees(abs(wrap_angle(log.state[2, -1] - goal[2]))) < 3.0


def test_actuator_rates_and_limits_are_never_exceeded(flights, params):
    for log in flights.values():
        dt = np.diff(log.t)
        for i, t in enumerate(params.thrusters):
            assert np.abs(log.rpm[i]).max() <= t.max_rpm + 1e-6
            assert (np.abs(np.diff(log.rpm[i])) / dt).max() <= t.max_rpm_rate * (1 + 1e-6)
            az_rate = np.degrees(np.abs(wrap_angle(np.diff(log.azimuth[i]))) / dt)
            assert az_rate.max() <= t.max_azimuth_rate_dps * (1 + 1e-6)
            thrust = np.abs(t.thrust(log.rpm[i]))
            assert thrust.max() <= t.max_thrust_n + 1e-6


def test_dp_station_keeping_in_constant_wind(params):
    """5 m/s from the beam, no gusts: integral action brings the vessel back to the setpoint."""
    t = np.array([0.0, 1.0])
    x = np.zeros((6, 2))
    wind = WindConfig(speed_mps=5.0, from_deg=90.0, gust_intensity=0.0, direction_std_deg=0.0)
    cfg = SimConfig(extra_time_s=400.0, wind=wind)
    log = simulate(params, t, x, cfg)
    err = np.hypot(log.state[0], log.state[1])
    late = log.t > 300.0
    assert err.max() < 3.0  # bounded throughout
    assert err[late].max() < 0.15  # converged: the integral carries the wind load
    assert np.degrees(np.abs(wrap_angle(log.state[2][late]))).max() < 1.0
    assert np.abs(log.wind_load[1]).max() > 10.0  # the wind really pushes


def test_anti_windup_clamp_is_respected(params):
    ctl = DpController(params)
    ref = TrajectoryPublisher(np.array([0.0, 1.0]), np.zeros((6, 2)))(5.0)
    far = np.array([50.0, -40.0, 2.0, 0.0, 0.0, 0.0])
    for _ in range(5000):
        ctl.update(far, ref, 0.1)
        assert (np.abs(ctl.integral_term()) <= np.array(ctl.gains.integral_limit) + 1e-9).all()
    np.testing.assert_allclose(np.abs(ctl.integral_term()), ctl.gains.integral_limit)


def test_allocation_reproduces_feasible_tau_exactly(params):
    alloc = NscaAllocator(params)
    rng = np.random.default_rng(5)
    T = configuration_matrix(params)
    checked = 0
    for _ in range(300):
        tau = np.r_[rng.uniform(-500, 500), rng.uniform(-300, 300), rng.uniform(-400, 400)]
        a = alloc.allocate(tau, azimuth_now=rng.uniform(-np.pi, np.pi, 2))
        if a.saturated:  # beyond the thrusters: checked by the saturation-priority test below
            continue
        checked += 1
        np.testing.assert_allclose(a.tau_achieved, tau, atol=1e-9)
        np.testing.assert_allclose(T @ a.forces.ravel(), tau, atol=1e-9)
        # the commands reproduce the forces: thrust(rpm) along the azimuth
        for i, t in enumerate(params.thrusters):
            thrust = t.thrust(a.rpm[i])
            np.testing.assert_allclose(
                thrust * np.array([np.cos(a.azimuth[i]), np.sin(a.azimuth[i])]), a.forces[i], atol=1e-6
            )
            assert abs(a.rpm[i]) <= t.max_rpm + 1e-9
    assert checked >= 150, f"only {checked} of 300 demands were feasible: the test checks too little"


def test_allocation_prefers_reversing_over_a_half_turn(params):
    alloc = NscaAllocator(params)
    a = alloc.allocate([-100.0, 0.0, 0.0], azimuth_now=[0.0, 0.0])
    np.testing.assert_allclose(a.azimuth, 0.0, atol=1e-9)  # no 180 deg turn
    assert (a.rpm < 0).all()


def test_saturation_priority_yaw_then_sway_then_surge(params):
    alloc = NscaAllocator(params)
    L = params.thrusters[0].x_m
    # all saturated: huge demand in every axis
    a = alloc.allocate([2000.0, 2000.0, 600.0], azimuth_now=[0.0, 0.0])
    assert a.saturated
    assert a.tau_achieved[2] == pytest.approx(600.0)  # yaw moment kept
    assert a.tau_achieved[1] < 2000.0  # sway cut
    assert np.all(np.hypot(a.forces[:, 0], a.forces[:, 1]) <= 500.0 + 1e-6)
    # yaw alone beyond the limit: clamped, sway zero
    a = alloc.allocate([0.0, 100.0, 5000.0], azimuth_now=[0.0, 0.0])
    assert a.tau_achieved[2] == pytest.approx(2 * L * 500.0)
    assert a.tau_achieved[1] == pytest.approx(0.0, abs=1e-9)


def test_fixed_layout_bytes_equal_rosbags(flights):
    """The fast encoder writes exactly what rosbags writes, and decodes back to the same numbers."""
    from sim.fixedlayout import _replace

    log = flights["s1"]
    for version in (1, 2):
        store = make_typestore(version)
        ser = store.serialize_ros1 if version == 1 else store.serialize_cdr
        factory = MessageFactory(store)
        for topic, msgtype, cols, idx in _columns(log):
            if factory.ros1 and "header.stamp.sec" in cols:
                cols["header.seq"] = np.arange(1, len(idx) + 1)
            layout = FixedLayout(store, ser, msgtype, factory.build(msgtype, SAMPLE))
            fast = layout.encode(cols)
            for k in (0, len(idx) // 2, len(idx) - 1):
                row = {name: c[k].item() for name, c in cols.items()}
                row = {n: int(v) if "stamp" in n or "seq" in n else float(v) for n, v in row.items()}
                slow = bytes(ser(_replace(factory.build(msgtype, SAMPLE), row), msgtype))
                assert fast[k] == slow, (version, topic)
            back = layout.decode(fast)
            for name, c in cols.items():
                np.testing.assert_array_equal(back[name], c)


@pytest.fixture(scope="module")
def written_logs(flights, tmp_path_factory):
    d = tmp_path_factory.mktemp("logs")
    meta = {"dock": {"scenario": "s1", "seed": "1"}}
    n_mcap = write_mcap(d / "s1.mcap", flights["s1"], meta)
    n_bag = write_bag(d / "s1.bag", flights["s1"], meta)
    return d, n_mcap, n_bag


def _read_rosbags(path: Path):
    from rosbags.highlevel import AnyReader

    out = {}
    with AnyReader([path]) as r:
        for c, ts, raw in r.messages():
            out.setdefault(c.topic, []).append((ts, r.deserialize(raw, c.msgtype)))
    return out


def test_log_round_trip_with_rosbags(written_logs, flights):
    d, n_mcap, n_bag = written_logs
    log = flights["s1"]
    K = len(log.t)
    for name in ("s1.mcap", "s1.bag"):
        msgs = _read_rosbags(d / name)
        assert set(msgs) == set(topics(2))
        assert sum(len(v) for v in msgs.values()) == n_mcap == n_bag
        assert len(msgs["/navigation/pose"]) == K and len(msgs["/guidance/waypoint"]) == len(range(0, K, 10))
        pose = msgs["/navigation/pose"][K // 2][1].pose
        assert pose.position.x == log.state[0, K // 2] and pose.position.y == log.state[1, K // 2]
        yaw = 2 * np.arctan2(pose.orientation.z, pose.orientation.w)
        assert wrap_angle(yaw - log.state[2, K // 2]) == pytest.approx(0.0, abs=1e-12)
        az = [m.data for _, m in msgs["/actuators/actuator_1/azimuth_angle"]]
        np.testing.assert_allclose(az, np.degrees(log.azimuth[0]))
        volts = np.array([m.motor_voltage for _, m in msgs["/actuators/actuator_2/thruster/motor_state"]])
        np.testing.assert_array_equal(volts, log.voltage[1])
        assert np.isnan(volts).any() or (volts < 20).any() or (volts > 30).any()  # faults are in the log
        prov = json.loads(msgs["/dock/provenance"][0][1].data)
        assert prov["scenario"] == "s1"
        stamps = [ts for _, ts in []] or [ts for ts, _ in msgs["/navigation/pose"]]
        assert stamps == sorted(stamps) and stamps[0] == log.start_time_ns


def test_mcap_is_chunked_indexed_and_readable_by_mcap(written_logs):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    d, n_mcap, _ = written_logs
    with open(d / "s1.mcap", "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary.statistics.message_count == n_mcap
        assert summary.chunk_indexes and all(ci.compression == "zstd" for ci in summary.chunk_indexes)
        assert all(ci.message_index_offsets for ci in summary.chunk_indexes)
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        names = {m.name: m.metadata for m in reader.iter_metadata()}
        assert names["dock"]["seed"] == "1"
        count = sum(1 for _ in reader.iter_decoded_messages(topics=["/navigation/twist_body"]))
        assert (
            count
            == summary.statistics.channel_message_counts[
                next(cid for cid, ch in summary.channels.items() if ch.topic == "/navigation/twist_body")
            ]
        )


@pytest.mark.slow
def test_same_seed_same_log(plans, params, tmp_path):
    r = plans["s1"]
    wind = WindConfig(speed_mps=4.0, from_deg=200.0)
    paths = []
    for k, seed in enumerate((3, 3, 4)):
        log = simulate(params, r.t, r.x, SimConfig(seed=seed, wind=wind, extra_time_s=5.0))
        paths.append(tmp_path / f"run{k}.mcap")
        write_mcap(paths[-1], log, {"dock": {"seed": str(seed)}})

    def payloads(p):
        from mcap.reader import make_reader

        with open(p, "rb") as fh:
            return [(m.channel_id, m.log_time, m.data) for _, _, m in make_reader(fh).iter_messages()]

    a, b, c = (payloads(p) for p in paths)
    assert a == b
    assert a != c


# --- CLI ------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_simulate_cli_json_summary(run_cli, s1_traj_file, tmp_path):
    out = tmp_path / "s1.mcap"
    code, stdout, err = run_cli(
        "simulate", s1_traj_file, "-o", out, "--json", "--wind", "3@45", "--seed", "2"
    )
    assert code == 0, err
    summary = json.loads(stdout)
    for key in (
        "duration_s",
        "final_position_error_m",
        "final_heading_error_deg",
        "max_position_error_m",
        "E_mech",
        "E_elec_kJ",
    ):
        assert isinstance(summary[key], float)
    assert out.exists() and not list(tmp_path.glob("*.tmp"))


def _edit(src: Path, dst: Path, fn) -> Path:
    doc = json.loads(src.read_text())
    fn(doc)
    dst.write_text(json.dumps(doc))
    return dst


@pytest.mark.parametrize(
    "edit, args, message",
    [
        (lambda d: d.update(schema_version=7), [], "schema_version 7 is not supported"),
        (lambda d: d["states"][2].update(east="NaN"), [], "states[2] holds NaN"),
        (lambda d: d["t"].__setitem__(2, 0.5), [], "t is not strictly increasing"),
        (lambda d: d["verification"].update(safe=False), [], "marked it unsafe"),
        (None, ["--wind", "fast"], "--wind 'fast': expected SPEED@DEGREES"),
        (None, ["--current", "5@90"], "--current '5@90': speed must be <= 3 m/s"),
        (None, ["--format", "csv"], "--format 'csv'"),
    ],
)
def test_simulate_bad_input_exits_2(run_cli, s1_traj_file, tmp_path, edit, args, message):
    traj = _edit(s1_traj_file, tmp_path / "t.traj.json", edit) if edit else s1_traj_file
    out = tmp_path / "x.mcap"
    code, _, err = run_cli("simulate", traj, "-o", out, *args)
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_allow_unsafe_flies_an_unsafe_plan(run_cli, s1_traj_file, tmp_path):
    traj = _edit(s1_traj_file, tmp_path / "u.traj.json", lambda d: d["verification"].update(safe=False))
    code, _, err = run_cli("simulate", traj, "-o", tmp_path / "u.mcap", "--allow-unsafe", "--extra-time", "0")
    assert code == 0, err


def test_ros1_bags_number_header_seq_per_topic(flights, tmp_path):
    """ROS 1 publishers number their own messages from 1: the bag's header.seq is per topic."""
    from rosbags.rosbag1 import Reader

    from sim.logwriter import write_bag

    path = tmp_path / "s1.bag"
    write_bag(path, flights["s1"], {"dock": {"test": "seq"}}, mode="ocp-tp")
    store = make_typestore(1)
    seqs: dict[str, list[int]] = {}
    with Reader(path) as reader:
        for conn, _, raw in reader.messages():
            msg = store.deserialize_ros1(raw, conn.msgtype)
            if hasattr(msg, "header"):
                seqs.setdefault(conn.topic, []).append(msg.header.seq)
    assert len(seqs) > 5
    for topic, values in seqs.items():
        assert values == list(range(1, len(values) + 1)), topic


def test_the_light_ros2_typestore_defines_each_message_as_ros2_humble_does():
    """make_typestore(2) registers only the standard messages the logs use: each must be exactly
    rosbags' Humble definition (fields, constants, the schema written into MCAP), or readers would
    decode the logs wrongly; and every topic's type must be in it."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from sim.logwriter import CUSTOM_MSGS, ROS2_STANDARD_MSGS

    light = make_typestore(2)
    full = get_typestore(Stores.ROS2_HUMBLE)
    custom = {}
    for name, text in CUSTOM_MSGS.items():
        custom.update(get_types_from_msg(text, name))
    full.register(custom)
    for name in [*ROS2_STANDARD_MSGS, *CUSTOM_MSGS]:
        assert light.fielddefs[name] == full.fielddefs[name], name
        assert light.generate_msgdef(name, ros_version=2) == full.generate_msgdef(name, ros_version=2), name
    every = topics(4, contact=True, replan=True).values()
    assert set(every) <= set(light.fielddefs)
    Time, Header = light.types["builtin_interfaces/msg/Time"], light.types["std_msgs/msg/Header"]
    msg = light.types["std_msgs/msg/String"]("x")
    assert bytes(light.serialize_cdr(msg, "std_msgs/msg/String")) == bytes(full.serialize_cdr(
        full.types["std_msgs/msg/String"]("x"), "std_msgs/msg/String"))  # fmt: skip
    assert Header(Time(1, 2), "piren").stamp.nanosec == 2
