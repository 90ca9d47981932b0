"""Crossings (issue 33): berths in maps, quay-to-quay plans, the berth phase in the closed loop."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from conftest import shared_path
from planner_service.berths import find_berth
from planner_service.crossing import Crossing, speed_zones
from planner_service.maps import load_map, map_to_json, parse_map_text, save_map
from planner_service.planner import Conditions, PlanOptions, plan
from planner_service.zones import in_zone
from sim.berth import RangeSensor
from sim.errors import InputError

DIRECTIONS = [("ravnkloa", "canal-north"), ("canal-north", "ravnkloa")]


@pytest.fixture(scope="module")
def crossing_files(params, harbour, tmp_path_factory):
    """Both directions planned for 6 m/s from 315 deg, written as trajectory files."""
    from planner_service.messages import plan_trajectory
    from planner_service.planner import Conditions
    from planner_service.trajectory import write_trajectory
    from sim.environment import Forecast, WindConfig

    out = {}
    for a, b in DIRECTIONS:
        crossing = Crossing(find_berth(harbour, a, "a"), find_berth(harbour, b, "b"))
        forecast = Forecast(wind=WindConfig(speed_mps=6.0, from_deg=315.0))
        traj, result = plan_trajectory(params, harbour, None, None, PlanOptions(), Conditions(forecast=forecast, crossing=crossing))
        path = tmp_path_factory.mktemp("crossing") / f"{a}-{b}.traj.json"
        write_trajectory(traj, path)
        out[(a, b)] = (path, result, crossing)
    return out


@pytest.mark.parametrize("a,b", DIRECTIONS)
def test_crossing_plan_is_verified_moored_to_moored_within_the_speed_limit(params, harbour, a, b):
    crossing = Crossing(find_berth(harbour, a, "a"), find_berth(harbour, b, "b"))
    options = PlanOptions()
    result = plan(params, harbour, None, None, options, conditions=Conditions(crossing=crossing))
    assert result.ok, result.reason
    np.testing.assert_allclose(result.x[:3, 0], crossing.start.moored_state[:3], atol=1e-6)
    np.testing.assert_allclose(result.x[:2, -1], crossing.goal.moored_state[:2], atol=0.05)
    assert abs(math.remainder(result.x[2, -1] - crossing.goal.moored_state[2], 2 * math.pi)) < math.radians(
        0.5
    )
    # the speed limit near both quays, on the plan's nodes and on the verification's fine samples
    zones = speed_zones(params, crossing, options)
    speed = np.hypot(result.x[3], result.x[4])
    for zone in zones:
        inside = in_zone(zone, result.x[:2].T)
        assert inside.sum() >= 3  # the plan starts and ends in a zone
        assert speed[inside].max() <= options.near_quay_speed_mps + 0.01
    assert result.verification.max_near_quay_speed_mps <= options.near_quay_speed_mps + 0.01
    names = [p[0] for p in result.phases]
    order = ["undock", "transit", "approach", "berth"]
    assert names[0] == "undock" and names[-1] == "berth" and "transit" in names
    assert names == sorted(names, key=order.index)  # in order; an empty phase is left out
    assert result.phases[-1][2] == pytest.approx(result.t[-1])


def test_a_plan_without_berths_has_no_phases_and_no_speed_zones(plans):
    result = plans["s3"]
    assert result.phases == []
    assert result.max_near_quay_speed_mps is None


def test_bad_crossings_exit_2_or_3(run_cli, tmp_path):
    out = tmp_path / "x.traj.json"
    code, _, err = run_cli("plan", "--from-berth", "nowhere", "--to-berth", "ravnkloa", "-o", out)
    assert code == 2 and "ravnkloa, canal-north" in err and "nowhere" in err
    code, _, err = run_cli("plan", "--from-berth", "ravnkloa", "--to-berth", "ravnkloa", "-o", out)
    assert code == 2 and "two berths" in err
    code, _, err = run_cli(
        "plan", "--from-berth", "ravnkloa", "--start=-430,-300,0", "--to-berth", "canal-north", "-o", out
    )
    assert code == 2 and "give one" in err
    code, _, err = run_cli(
        "plan", "--from-berth", "ravnkloa", "--to-berth", "canal-north", "--max-time", "20", "-o", out
    )
    assert code == 3 and "near-quay speed limit" in err
    assert not out.exists()


def _berth_doc(**change) -> dict:
    berth = {
        "id": "b",
        "name": "test",
        "polygon": "60",
        "edge": [0, 1],
        "side": "port",
        "fender_m": 0.3,
        "moored": {"north": -422.15, "east": -285.808, "heading_deg": 62.86},
        "approach_deg": -27.1,
    }
    berth.update(change)
    return berth


@pytest.mark.parametrize(
    "change,reason",
    [
        ({"polygon": "nope"}, "is not in the map"),
        ({"edge": [0, 2]}, "not adjacent"),
        ({"side": "starboard"}, "not on the starboard side"),
        ({"moored": {"north": -412.0, "east": -285.8, "heading_deg": 62.86}}, "lies on land"),
        ({"moored": {"north": -440.0, "east": -260.0, "heading_deg": 62.86}}, "off its quay edge"),
        ({"moored": {"north": -422.15, "east": -285.808, "heading_deg": 10.0}}, "not along the quay edge"),
        ({"fender_m": -1}, "fender_m"),
    ],
)
def test_an_invalid_berth_is_refused_naming_it(harbour, change, reason):
    doc = map_to_json(harbour)
    doc["berths"] = [_berth_doc(**change)]
    with pytest.raises(InputError, match=reason) as exc:
        parse_map_text(json.dumps(doc), "m.json")
    assert "berth b" in str(exc.value)


def test_a_moored_pose_that_overlaps_land_for_the_vessel_exits_2(params, harbour):
    from dataclasses import replace

    from planner_service.berths import check_for_vessel

    berth = find_berth(harbour, "ravnkloa", "x")
    close = replace(
        berth,
        north=berth.north - 0.9 * berth.geometry.normal[0],
        east=berth.east - 0.9 * berth.geometry.normal[1],
    )
    with pytest.raises(InputError, match="overlaps land"):
        check_for_vessel(params, harbour, close)
    far = replace(
        berth,
        north=berth.north + 2 * berth.geometry.normal[0],
        east=berth.east + 2 * berth.geometry.normal[1],
    )
    with pytest.raises(InputError, match="off its quay edge"):
        check_for_vessel(params, harbour, far)


def test_maps_with_berths_round_trip_through_import_info_and_show(run_cli, harbour, tmp_path):
    src = shared_path("external", "maps", "trondheim_harbour_polygons_psbmpc.geojson")
    out = tmp_path / "again.json"
    from planner_service import DEFAULT_MAP

    code, stdout, err = run_cli(
        "map", "import", src, "-o", out, "--crop=-1500,1500,-1500,2500", "--berths", DEFAULT_MAP
    )
    assert code == 0, err
    again = load_map(out)
    assert [b.to_json() for b in again.berths] == [b.to_json() for b in harbour.berths]
    saved = tmp_path / "saved.json"
    save_map(again, saved)
    assert load_map(saved) == again
    code, stdout, _ = run_cli("map", "info", out, "--json")
    info = json.loads(stdout)
    assert {b["id"] for b in info["berths"]} == {"ravnkloa", "canal-north"}
    assert {"id", "name", "north", "east", "heading_deg"} <= set(info["berths"][0])
    code, _, err = run_cli(
        "map", "show", out, "-o", tmp_path / "m.png", "--around=-425,-315", "--radius", "40"
    )
    assert code == 0, err and (tmp_path / "m.png").stat().st_size > 1000


def test_the_range_sensor_reads_the_true_distance_within_its_noise_and_drops_out_beyond_1_m():
    import shapely

    wall = [shapely.LineString([(5.0, -10.0), (5.0, 10.0)])]  # a quay face 5 m north of the origin
    sensor = RangeSensor("bow", 0.0, 0.0, 0.0, dropout=0.0)  # at the centre, looking ahead
    rng = np.random.default_rng(1)
    for distance in (0.2, 0.5, 0.9):
        state = np.array([5.0 - distance, 0.0, 0.0, 0.0, 0.0, 0.0])
        readings = np.array([sensor.read(state, wall, rng) for _ in range(400)])
        assert abs(readings.mean() - distance) < 3 * sensor.noise_m / math.sqrt(400) + 1e-3
        assert 0.5 * sensor.noise_m < readings.std() < 1.5 * sensor.noise_m
    far = np.array([3.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert all(math.isnan(sensor.read(far, wall, rng)) for _ in range(20))
    dropping = RangeSensor("bow", 0.0, 0.0, 0.0, dropout=0.5)
    near = np.array([4.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    lost = np.mean([math.isnan(dropping.read(near, wall, rng)) for _ in range(400)])
    assert 0.4 < lost < 0.6


def _fly(path, wind: str, seed: int, **berth):
    from dock.pipeline import FlightOptions, fly_trajectory_file
    from sim.berth import BerthConfig
    from sim.environment import parse_wind
    from sim.loop import SimConfig
    from sim.vessel import load_vessel

    params = load_vessel()
    flight, _ = fly_trajectory_file(
        path,
        SimConfig(seed=seed, wind=parse_wind(wind)),
        flight=FlightOptions(berth_cfg=BerthConfig(**berth)),
    )
    return flight.log, flight.log.summary(np.array([t.max_rpm for t in params.thrusters]), params)


def test_a_crossing_flown_in_gusty_wind_berths_gently_and_holds(crossing_files):
    path, _, _ = crossing_files[("ravnkloa", "canal-north")]
    log, summary = _fly(path, "6@315", seed=1)
    assert summary["contacts_outside_berth"] == 0
    assert summary["berth_impact_speed_mps"] < 0.1
    assert summary["hold_slide_m"] < 0.2
    assert summary["hold_force_n"] > 0
    assert [name for _, name in log.phase_events][-2:] == ["berth", "hold"]
    assert summary["contacts"] >= 1  # the berthing itself is a touch, counted


def test_without_a_push_the_ferry_slides_along_the_quay(crossing_files):
    """Wind along the quay (from astern of the moored ferry): pushed against the fenders, friction holds
    it; with no push there is no friction, and it slides (the fixed hold, which does not react)."""
    path, _, crossing = crossing_files[("ravnkloa", "canal-north")]
    along = (math.degrees(crossing.goal.moored_state[2]) + 180.0) % 360.0
    _, held = _fly(path, f"6@{along:.1f}", seed=2, hold_s=40.0, measured=False)
    _, loose = _fly(path, f"6@{along:.1f}", seed=2, hold_s=40.0, hold_force_n=0.0, measured=False)
    assert held["hold_slide_m"] < 0.2
    assert loose["hold_slide_m"] > 2 * held["hold_slide_m"] + 0.3


def test_analyze_computes_the_crossing_metrics_from_the_log(crossing_files, tmp_path, run_cli):
    """The written log gives analyze the same crossing as the simulator's own summary: it finds the
    berths from the poses and the map, the berth phase from the geometry, the push from its topic."""
    path, _, _ = crossing_files[("ravnkloa", "canal-north")]
    log_file = tmp_path / "crossing.mcap"
    code, out, err = run_cli("simulate", path, "-o", log_file, "--wind", "6@315", "--seed", "1", "--json")
    assert code == 0, err
    sim = json.loads(out)
    code, out, err = run_cli("analyze", log_file, "--db", tmp_path / "t.duckdb", "--json")
    assert code == 0, err
    got = json.loads(out)["metrics"]
    assert got["contacts_outside_berth"] == sim["contacts_outside_berth"] == 0
    assert got["berth_impact_speed_mps"] < 0.1
    assert got["hold_force_n"] == pytest.approx(sim["hold_force_n"], rel=0.05)
    assert got["hold_slide_m"] < 0.2
    assert got["undock_clearance_gain_m"] == pytest.approx(sim["undock_clearance_gain_m"], abs=0.05)
    from mcap.reader import make_reader

    with open(log_file, "rb") as f:
        topics = {c.topic for c in make_reader(f).get_summary().channels.values()}
    assert {"/guidance/phase", "/dynamic_positioning/hold_force", "/sim/range/port_fore"} <= topics


def test_a_run_that_ends_at_no_berth_has_the_crossing_metrics_unavailable(harbour, params):
    from analytics.berthing import logged_crossing_metrics

    t = np.arange(0.0, 10.0, 0.1)
    states = np.zeros((6, len(t)))
    states[0], states[1] = -436.0, -226.0  # mid-canal (scenario S3's start)
    metrics, why, phases = logged_crossing_metrics(params, harbour, t, states, np.full(len(t), 5.0))
    assert metrics == {} and why == {} and phases == []


def test_the_study_s_crossing_block_runs_and_reports(run_cli, tmp_path):
    out = tmp_path / "study"
    code, _, err = run_cli("study", "--only", "crossing-canal-north-ravnkloa", "--out", out, "--jobs", "1")
    assert code == 0, err
    report = (out / "report.md").read_text()
    assert "## Crossing block" in report and "| canal-north → ravnkloa | 0 |" in report


def test_the_views_draw_berths_phases_and_range_sensors(crossing_files, tmp_path, run_cli):
    from collections import Counter

    import rerun.chunk as rc

    path, _, _ = crossing_files[("canal-north", "ravnkloa")]
    log_file, rrd = tmp_path / "c.mcap", tmp_path / "c.rrd"
    assert run_cli("simulate", path, "-o", log_file, "--hold", "20")[0] == 0
    code, _, err = run_cli("analyze", log_file, "--db", tmp_path / "a.duckdb", "--rrd", rrd)
    assert code == 0, err
    rows = Counter()
    for chunk in rc.RrdReader(rrd).store().stream():
        rows[chunk.entity_path] += chunk.num_rows
    for entity in ("/map/berths/fenders", "/map/berths/moored", "/berth/phase", "/berth/range/port_fore"):
        assert rows[entity] > 0, entity


@pytest.fixture(scope="module")
def calm_crossing(params, harbour, tmp_path_factory):
    """ravnkloa -> canal-north planned without a forecast."""
    from planner_service.messages import plan_trajectory
    from planner_service.planner import Conditions
    from planner_service.trajectory import write_trajectory

    crossing = Crossing(find_berth(harbour, "ravnkloa", "a"), find_berth(harbour, "canal-north", "b"))
    traj, result = plan_trajectory(
        params, harbour, None, None, PlanOptions(), conditions=Conditions(crossing=crossing)
    )
    assert result.ok, result.reason
    path = tmp_path_factory.mktemp("calm") / "calm.traj.json"
    write_trajectory(traj, path)
    return path


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_a_calm_plan_in_6_mps_holds_on_what_it_measures(calm_crossing, seed):
    """The forecast said calm; 6 m/s from 315 blows. The fixed hold (the calm figure, ~200 N) slid
    0.44 and 2.0 m in these seeds; the hold that reacts to its slide raises the push and stays put."""
    _, fixed = _fly(calm_crossing, "6@315", seed=seed, measured=False)
    log, held = _fly(calm_crossing, "6@315", seed=seed)
    assert held["contacts_outside_berth"] == 0
    assert held["hold_slide_m"] <= 0.2 < fixed["hold_slide_m"]
    assert held["hold_force_n"] > fixed["hold_force_n"]
    assert held["hold_missing_force_n"] == 0.0 and held["hold_saturated_s"] == 0.0  # within what it can give


@pytest.mark.slow
def test_a_hold_beyond_the_thrusters_is_saturated_and_the_log_says_so(tmp_path, run_cli):
    plan_file, log_file = tmp_path / "storm.traj.json", tmp_path / "storm.mcap"
    code, out, err = run_cli("plan", "--from-berth", "ravnkloa", "--to-berth", "canal-north", "--wind", "10@315",
                             "--allow-outside-envelope", "-o", plan_file)  # fmt: skip
    assert code == 0 and "needs 1561 N" in err, err
    code, out, err = run_cli(
        "simulate", plan_file, "-o", log_file, "--wind", "10@315", "--seed", "0", "--json"
    )
    assert code == 0, err
    sim = json.loads(out)
    assert sim["hold_saturated_s"] > 0 and sim["hold_missing_force_n"] > 1.0
    code, out, err = run_cli("analyze", log_file, "--db", tmp_path / "s.duckdb", "--json")
    got = json.loads(out)["metrics"]
    assert got["hold_missing_force_n"] == pytest.approx(sim["hold_missing_force_n"], rel=0.05)
    from mcap.reader import make_reader

    with open(log_file, "rb") as fh:
        events = [
            m.data for _, ch, m in make_reader(fh).iter_messages(topics=["/dynamic_positioning/hold_event"])
        ]
    assert any(b"hold saturated" in e for e in events)


def test_a_forecast_beyond_the_hold_exits_3_naming_both_forces(run_cli, tmp_path):
    out = tmp_path / "storm.traj.json"
    code, stdout, err = run_cli("plan", "--from-berth", "ravnkloa", "--to-berth", "canal-north", "--wind", "12@315",
                                "-o", out, "--json")  # fmt: skip
    assert code == 3 and "needs 2160 N" in err and "give 1000 N towards the quay" in err and not out.exists()
    code, stdout, err = run_cli("plan", "--from-berth", "ravnkloa", "--to-berth", "canal-north", "--wind", "12@315",
                                "-o", out, "--json", "--allow-outside-envelope")  # fmt: skip
    assert code in (0, 3) and "warning" in err and "outside" not in stdout


@pytest.mark.slow
def test_the_envelope_of_a_small_grid_has_the_expected_shape(tmp_path, run_cli):
    """Calm is safe; 12 m/s from 315 deg is beyond the thrusters (the hold fails); a second run does
    only what is missing; the JSON, envelope.json and the polar plot are written."""
    out = tmp_path / "env"
    args = ("envelope", "--from-berth", "ravnkloa", "--to-berth", "canal-north", "--wind", "0,12", "--wind-from", "315",
            "--seeds", "1", "--out", out, "--workers", "1", "--json")  # fmt: skip
    code, stdout, err = run_cli(*args)
    assert code == 0, err
    got = json.loads(stdout)
    (direction,) = got["directions"]
    calm, storm = direction["cells"]
    assert (calm["wind_mps"], calm["ok_runs"], calm["runs"]) == (0.0, 1, 1)
    assert storm["ok_runs"] == 0 and "hold" in storm["failed"]
    assert direction["max_wind_mps"] == 0.0
    assert json.loads((out / "envelope.json").read_text())["directions"] == got["directions"]
    assert (out / "envelope.png").stat().st_size > 10_000
    code, stdout, err = run_cli(*args)
    assert code == 0 and json.loads(stdout)["ran_now"] == 0
    # the planner reads the measured envelope: 4 m/s from 315 deg is beyond it (safe only calm here)
    plan = ("plan", "--from-berth", "ravnkloa", "--to-berth", "canal-north", "-o", tmp_path / "p.json",
            "--envelope", out / "envelope.json")  # fmt: skip
    code, stdout, err = run_cli(*plan, "--wind", "4@300")
    assert code == 3 and "the measured envelope" in err and "allows 0 m/s" in err, err
    code, stdout, err = run_cli(*plan, "--wind", "4@300", "--vessel", "milliampere-4az")
    assert code == 2 and "the envelope of vessel sha256" in err, err


@pytest.mark.parametrize(
    "flag, value, message",
    [
        ("--wind", "0,nan", "speeds must be in [0, 30] m/s"),
        ("--wind", "0,-1", "speeds must be in [0, 30] m/s"),
        ("--wind", "0,31", "speeds must be in [0, 30] m/s"),
        ("--wind", "4,4", "a speed repeats"),
        ("--wind-from", "0,360", "the same direction as 0"),
        ("--wind-from", "0,inf", "directions must be finite"),
        ("--seeds", "0", "--seeds 0"),
    ],
)
def test_bad_envelope_grids_exit_2_naming_the_value(tmp_path, run_cli, flag, value, message):
    args = {"--wind": "0,6", "--wind-from": "0", "--seeds": "1"} | {flag: value}
    code, out, err = run_cli("envelope", "--from-berth", "ravnkloa", "--to-berth", "canal-north", "--out", tmp_path / "e",
                             *[x for kv in args.items() for x in kv])  # fmt: skip
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "e").exists()


def test_an_envelope_of_a_million_runs_is_refused_with_the_count(tmp_path, run_cli):
    winds = ",".join(f"{0.01 * k:g}" for k in range(1000))
    dirs = ",".join(f"{0.3 * k:g}" for k in range(1000))
    code, out, err = run_cli("envelope", "--from-berth", "ravnkloa", "--to-berth", "canal-north", "--wind", winds,
                             "--wind-from", dirs, "--seeds", "1", "--out", tmp_path / "e")  # fmt: skip
    assert code == 2 and "1,000,000 runs" in err
