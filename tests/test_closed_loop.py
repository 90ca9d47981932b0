"""Closed-loop safety (issue 11): contact with land, berthing metrics, feed-forward variants,
forecast-aware plans and re-planning in the loop. Real IPOPT plans, real simulations, real logs."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from analytics import metrics as M
from dock.closed_loop import fly_with_replanning
from dock.pipeline import FlightOptions
from planner_service.checked import land_contact
from planner_service.planner import Conditions, PlanOptions, plan
from sim.contact import penetration_bound
from sim.environment import parse_forecast, parse_wind
from sim.loop import SimConfig, simulate
from sim.vessel import tau_from_forces, wrap_angle

S3_GOAL = np.array([-426.13, -345.15, math.radians(50.2)])  # alongside polygon 26's quay, port side to it


@pytest.fixture(scope="module")
def land(params, harbour):
    return land_contact(params, harbour)


def push_into_quay(speed: float = 0.5, seconds: float = 12.0):
    """A reference that moves the vessel sideways (to port) through the S3 quay at `speed`."""
    psi = S3_GOAL[2]
    starboard = np.array([-math.sin(psi), math.cos(psi)])
    t = np.arange(0.0, seconds + 1e-9, 0.5)
    x = np.zeros((6, len(t)))
    x[:2] = (S3_GOAL[:2] + 1.5 * starboard)[:, None] - speed * t[None, :] * starboard[:, None]
    x[2], x[4] = psi, -speed
    return t, x


@pytest.fixture(scope="module")
def pushed(params, land):
    t, x = push_into_quay()
    return simulate(params, t, x, SimConfig(extra_time_s=0.0, seed=0), land=land)


def test_a_hull_pushed_into_a_quay_is_stopped_by_the_fender(pushed, params, land):
    assert pushed.contacts, "the hull never touched the quay"
    first = pushed.contacts[0]
    assert first.impact_speed == pytest.approx(0.5, rel=0.10)
    bound = penetration_bound(params, first.impact_speed)
    assert max(c.penetration for c in pushed.contacts) < bound < 0.06
    # the hull never passed through the land: the centre stays on the water side of the quay line
    assert land.clearances(pushed.state[:, -1:])[0] == 0.0  # still pressed against it at the end
    summary = pushed.summary(np.array([t.max_rpm for t in params.thrusters]))
    assert summary["contacts"] == len(pushed.contacts) and summary["min_clearance_m"] == 0.0


def test_contact_log_topic_and_the_analytics_agree_with_the_simulator(pushed, run_cli, tmp_path):
    from rosbags.highlevel import AnyReader

    from sim.logwriter import make_typestore, write_mcap

    log_path = tmp_path / "push.mcap"
    write_mcap(log_path, pushed, {"dock": {"scenario": "push", "frame": "piren"}})
    with AnyReader([log_path], default_typestore=make_typestore(2)) as reader:
        conns = [c for c in reader.connections if c.topic == "/sim/contact"]
        msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=conns)]
    assert len(msgs) == len(pushed.contacts)
    assert msgs[0].impact_speed == pytest.approx(pushed.contacts[0].impact_speed)
    code, out, err = run_cli("analyze", log_path, "--db", tmp_path / "t.duckdb", "--json")
    assert code == 0, err
    doc = json.loads(out)
    m = doc["metrics"]
    assert m["contacts"] >= 1
    assert m["impact_speed_max_mps"] == pytest.approx(pushed.contacts[0].impact_speed, rel=0.10)
    assert m["berthing_speed_mps"] == pytest.approx(0.5, rel=0.10)
    assert any("HARD" in n for n in doc["notes"])  # 0.5 m/s is above the 0.3 m/s berthing limit


def _iae(log) -> float:
    p_e, psi_e = M.tracking_error(*log.state[:3], *log.ref_pose)
    return float(M.iae(log.t, p_e, psi_e)[-1])


@pytest.mark.slow
def test_full_feedforward_tracks_s1_better_than_the_thesis_feedforward(plans, params):
    r = plans["s1"]
    iae = {
        ff: _iae(simulate(params, r.t, r.x, SimConfig(seed=1, feedforward=ff))) for ff in ("thesis", "full")
    }
    assert iae["full"] < 0.5 * iae["thesis"], iae


def test_forecast_aware_plan_holds_station_against_the_mean_wind(params, harbour, scenarios):
    """A plan from rest to rest at the same point in steady wind: its thrust balances the wind load."""
    goal = scenarios["s1"].goal.copy()
    forecast = parse_forecast("6@315", None)
    r = plan(params, harbour, goal, goal, PlanOptions(), conditions=Conditions(forecast=forecast))
    assert r.ok, r.reason
    for k in (0, r.u.shape[1] // 2, -1):
        tau = np.array(tau_from_forces(params, r.u[:, k]))
        wind = np.array(forecast.load(r.x[2, k], r.x[3, k], r.x[4, k]))
        assert np.linalg.norm(tau + wind) <= 0.05 * np.linalg.norm(wind)


def test_replanning_in_calm_water_reproduces_the_plan(plans, params, harbour):
    r = plans["s1"]
    cfg = SimConfig(seed=1)
    plain = simulate(params, r.t, r.x, cfg)
    options = PlanOptions(max_time_s=float(r.t[-1]))
    log = fly_with_replanning(params, harbour, r.t, r.x, r.u, options, cfg, FlightOptions(replan_every=10.0))
    assert log.replans and all(rec.status == "ok" for rec in log.replans), [rec.status for rec in log.replans]
    # no reference jump beyond what the reference moves in a tick plus the tracking error then
    step = np.hypot(*np.diff(log.ref_pose[:2], axis=1))
    moved = np.hypot(*log.ref_vel[:2, :-1]) * np.diff(log.t)
    err = np.hypot(*(log.state[:2] - log.ref_pose[:2]))[:-1]
    assert np.all(step <= moved + err + 0.01)
    assert np.hypot(*(log.state[:2, -1] - plain.state[:2, -1])) < 0.05
    assert abs(wrap_angle(log.state[2, -1] - plain.state[2, -1])) < math.radians(1.0)


@pytest.mark.slow
def test_s3_in_6_mps_wind_forecast_plan_with_anemometer_feedforward_has_no_contact(
    params, harbour, scenarios, land
):
    """The wind block's safe variant. (With the forecast mean alone, `full`, gusts at the berth still
    press the hull gently against the quay in some seeds: README, report.)"""
    sc = scenarios["s3"]
    forecast = parse_forecast("6@315", None)
    r = plan(
        params,
        harbour,
        sc.start,
        sc.goal,
        PlanOptions(max_time_s=sc.max_time_s, docking=sc.docking),
        conditions=Conditions(forecast=forecast),
    )
    assert r.ok, r.reason
    cfg = SimConfig(seed=0, wind=parse_wind("6@315"), feedforward="anemometer", forecast=forecast)
    log = simulate(params, r.t, r.x, cfg, land=land)
    assert log.contacts == [] and log.min_clearance_m > 0.05


def test_simulate_json_reports_contacts_and_replans(run_cli, s1_traj_file, tmp_path):
    out = tmp_path / "s1.mcap"
    code, stdout, err = run_cli(
        "simulate", s1_traj_file, "-o", out, "--json", "--replan-every", "20", "--extra-time", "5"
    )
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["contacts"] == 0 and summary["min_clearance_m"] > 1.0
    assert summary["replans"] >= 1 and summary["replan_failures"] == 0
    assert 0.0 < summary["replan_time_max_s"] < 20.0


@pytest.mark.parametrize(
    "args, message",
    [
        (["--replan-every", "0"], "--replan-every 0: must be > 0 s"),
        (["--replan-every", "0.5"], "--replan-every 0.5: must be at least 1 s"),
        (["--feedforward", "magic"], "--feedforward 'magic': must be one of"),
        (["--wind", "5@"], "--wind '5@': expected SPEED@DEGREES"),
        (["--seed", "-1"], "--seed -1: must be >= 0"),
    ],
)
def test_simulate_closed_loop_options_bad_input(run_cli, s1_traj_file, tmp_path, args, message):
    out = tmp_path / "x.mcap"
    code, _, err = run_cli("simulate", s1_traj_file, "-o", out, *args)
    assert code == 2, err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_simulate_refuses_a_map_other_than_the_plans(run_cli, s1_traj_file, tmp_path, harbour):
    from planner_service import DEFAULT_MAP

    other = tmp_path / "other.json"
    doc = json.loads(DEFAULT_MAP.read_text())
    doc["name"] = "other"
    other.write_text(json.dumps(doc))
    out = tmp_path / "x.mcap"
    code, _, err = run_cli("simulate", s1_traj_file, "-o", out, "--map", other)
    assert code == 2 and "differs from the map" in err and "--force-map" in err
    assert not out.exists()
    code, _, err = run_cli(
        "simulate", s1_traj_file, "-o", out, "--map", other, "--force-map", "--extra-time", "0"
    )
    assert code == 0, err


@pytest.mark.parametrize(
    "args, message",
    [
        (["--wind", "25@315"], "outside the wind model's validity (0..20 m/s)"),
        (["--current", "1.5@90"], "(0..1 m/s)"),
        (["--wind", "x"], "--wind 'x': expected SPEED@DEGREES"),
    ],
)
def test_plan_forecast_bad_input(run_cli, tmp_path, args, message):
    from planner_service import SCENARIOS_DIR

    out = tmp_path / "p.traj.json"
    code, _, err = run_cli("plan", "--scenario", SCENARIOS_DIR / "s1.toml", "-o", out, *args)
    assert code == 2, err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_forecast_travels_in_the_trajectory_file_and_into_the_feedforward(run_cli, tmp_path):
    from planner_service import SCENARIOS_DIR
    from planner_service.checked import plan_forecast
    from planner_service.trajectory import read_trajectory

    out = tmp_path / "w.traj.json"
    code, _, err = run_cli(
        "plan", "--scenario", SCENARIOS_DIR / "s1.toml", "--wind", "6@315", "-o", out, "--json"
    )
    assert code == 0, err
    traj = read_trajectory(out)
    assert traj.message.forecast.wind_speed_mps == 6.0 and traj.message.forecast.wind_from_deg == 315.0
    assert traj.message.provenance.request.forecast.wind_speed_mps == 6.0
    assert plan_forecast(traj.message).wind.gust_intensity == 0.0  # a forecast is the mean, no gusts


def test_min_clearance_shortcut_is_exact(plans, land):
    for r in plans.values():
        assert land.min_clearance(r.x) == pytest.approx(float(land.clearances(r.x).min()), abs=1e-12)


def test_the_rerun_map_marks_each_contact(pushed, run_cli, tmp_path):
    import rerun.chunk as rc

    from sim.logwriter import write_mcap

    log_path = tmp_path / "push.mcap"
    write_mcap(log_path, pushed, {"dock": {"scenario": "push", "frame": "piren"}})
    rrd = tmp_path / "push.rrd"
    code, _, err = run_cli("view", log_path, "--rrd", rrd)
    assert code == 0, err
    paths = {chunk.entity_path for chunk in rc.RrdReader(rrd).store().stream()}
    assert "/map/contacts" in paths
