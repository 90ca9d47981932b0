"""The comparison methods (thesis §5.1) and the study."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from planner_service import SCENARIOS_DIR
from sim.names import CROSSING_KEYS, TRAFFIC_KEYS

APPLIES = [
    ("s1", "trf"),
    ("s1", "app"),
    ("s2", "app"),
    ("s3", "app"),
]  # thesis Tables 5.5, 5.7, 5.9 (OCP: test_planner)


@pytest.mark.parametrize("scenario, method", APPLIES)
def test_method_plans_a_feasible_trajectory(run_cli, tmp_path, scenario, method):
    out = tmp_path / f"{scenario}-{method}.traj.json"
    code, stdout, err = run_cli(
        "plan", "--scenario", SCENARIOS_DIR / f"{scenario}.toml", "--method", method, "-o", out, "--json"
    )
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["safe"] and summary["min_clearance_m"] > 0
    doc = json.loads(out.read_text())
    assert doc["method"] == method and doc["verification"]["bounds_ok"]
    assert abs(doc["states"][-1]["u"]) < 1e-9 and abs(doc["states"][-1]["v"]) < 1e-9  # ends at rest


@pytest.mark.parametrize("scenario", ["s2", "s3"])
def test_trf_refuses_without_a_free_straight_line(run_cli, tmp_path, scenario):
    code, _, err = run_cli(
        "plan", "--scenario", SCENARIOS_DIR / f"{scenario}.toml", "--method", "trf", "-o", tmp_path / "x.json"
    )
    assert code == 2
    assert "TRF cannot guarantee obstacle avoidance" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.json").exists()


@pytest.mark.parametrize("scenario", ["s2", "s3"])
def test_mpc_refuses_a_goal_outside_its_convex_region(run_cli, tmp_path, scenario):
    out = tmp_path / "m.mcap"
    code, _, err = run_cli(
        "simulate", "--method", "mpc", "--scenario", SCENARIOS_DIR / f"{scenario}.toml", "-o", out
    )
    assert code == 2
    assert "outside the convex feasible region" in err
    assert not out.exists()


@pytest.mark.slow
def test_mpc_docks_s1_in_closed_loop(run_cli, tmp_path):
    out = tmp_path / "s1-mpc.mcap"
    code, stdout, err = run_cli(
        "simulate",
        "--method",
        "mpc",
        "--scenario",
        SCENARIOS_DIR / "s1.toml",
        "-o",
        out,
        "--json",
        "--extra-time",
        "10",
    )
    assert code == 0, err
    summary = json.loads(stdout)
    # the printed cost's heading term is weak near the goal: the heading wanders a few degrees after arrival
    assert summary["final_position_error_m"] < 0.5 and summary["final_heading_error_deg"] < 10.0
    code, stdout, err = run_cli(
        "analyze", out, "--db", tmp_path / "m.duckdb", "--window", "0:arrival", "--json"
    )
    assert code == 0, err
    window = json.loads(stdout)["window"]
    assert window["end_s"] < summary["duration_s"]  # it arrived (0.5 m, 5 deg) before the run ended


def test_convex_region_excludes_land_and_holds_the_start(harbour, scenarios):
    import numpy as np
    from shapely.geometry import Point

    from planner_service.mpc import convex_region, inside

    start = scenarios["s1"].start
    planes = convex_region(harbour, start, 60.0, 3.0)
    assert inside(planes, start) and inside(planes, scenarios["s1"].goal)
    # sample the region: no point of it lies within 3 m of land
    rng = np.random.default_rng(0)
    pts = start[:2] + rng.uniform(-60, 60, (4000, 2))
    pts = pts[[inside(planes, p) for p in pts]]
    assert len(pts) > 100
    near = [p for p in pts if harbour.clearance(Point(*p))[0] < 3.0 - 1e-6]
    assert not near


@pytest.mark.slow
def test_reduced_study_runs_and_reports(run_cli, tmp_path):
    code, out, err = run_cli(
        "study", "--only", "s1:ocp,s1:trf", "--out", tmp_path / "report", "--jobs", "2", "--json"
    )
    assert code == 0, err
    runs = json.loads(out)["runs"]
    assert [(r["scenario"], r["method"]) for r in runs] == [("s1", "ocp"), ("s1", "trf")]
    # one IAE window rule for every method: start 0, end at arrival (0.5 m, 5 deg)
    assert {r["window"]["rule"] for r in runs} == {"0 s to arrival (0.5 m, 5 deg)"}
    assert all(r["window"]["start_s"] == 0.0 and r["window"]["end_s"] > 30.0 for r in runs)
    for r in runs:
        assert set(r["metrics"]) == {
            "E_elec_kJ",
            "E_mech",
            "IAE",
            "IAEW",
            "DNO_min_m",
            "clearance_min_m",
            "C",
            "AWT",
            "contacts",
            "impact_speed_max_mps",
            "berthing_speed_mps",
            *CROSSING_KEYS,  # unavailable here: S1 does not end at a berth
            *TRAFFIC_KEYS,  # unavailable here: no other vessels in the log
        }
        assert all(r["metrics"][k] is None and r["unavailable"][k] for k in CROSSING_KEYS + TRAFFIC_KEYS)
    report = (tmp_path / "report" / "report.md").read_text()
    assert "| OCP-TP |" in report and "0.56 (1.00)" in report and "**Finding**" in report
    assert (tmp_path / "report" / "s1_trajectories.png").exists()
    code, _, err = run_cli("study", "--only", "s2:trf", "--out", tmp_path / "bad")
    assert code == 2 and "not every run is in the thesis matrix" in err


def _published(t_plan, x_plan, dt=0.1):
    from sim.publisher import TrajectoryPublisher

    pub = TrajectoryPublisher(t_plan - t_plan[0], x_plan)
    ts = np.arange(0.0, float(t_plan[-1] - t_plan[0]), dt)
    refs = [pub(t) for t in ts]
    return (
        ts,
        np.array([r.pose for r in refs]).T,
        np.array([r.velocity for r in refs]).T,
        np.array([r.acceleration for r in refs]).T,
    )


def test_trf_stays_consistent_under_saturation(params):
    """A long open-water move saturates the filter's speed: the published acceleration is the
    derivative of the published velocity, and nothing asks more than 0.13 m/s^2."""
    from planner_service.methods import trf
    from planner_service.obstacles import ObstacleSet

    empty = ObstacleSet(np.zeros((0, 5)), [], (0.0, 0.0, 0.0, 0.0), [])
    start, goal = np.zeros(6), np.array([0.0, 150.0, math.radians(90.0), 0.0, 0.0, 0.0])
    t, x = trf(params, start, goal, empty, 0.0)
    ts, pose, vel, acc = _published(t, x)
    speed = np.hypot(vel[0], vel[1])
    assert speed.max() == pytest.approx(params.max_surge_mps, rel=1e-6)  # it does saturate
    mid = ts + 0.05  # inside each publisher interval the acceleration is the velocity's slope
    from sim.publisher import TrajectoryPublisher

    pub = TrajectoryPublisher(t - t[0], x)
    slope = np.array([(pub(m + 0.01).velocity - pub(m - 0.01).velocity) / 0.02 for m in mid[:-1]]).T
    published = np.array([pub(m).acceleration for m in mid[:-1]]).T
    assert np.abs(slope - published).max() < 1e-6
    saturated = speed[:-1] > params.max_surge_mps - 1e-6
    assert (
        saturated.sum() > 100 and np.abs(published[:2, saturated]).max() < 1e-3
    )  # no phantom acceleration (was 0.24)
    assert np.hypot(acc[0], acc[1]).max() <= 0.13


def test_trf_reference_on_s1_stays_within_the_sea_trial_acceleration(params, harbour, scenarios):
    from planner_service.planner import PlanOptions, plan

    sc = scenarios["s1"]
    r = plan(params, harbour, sc.start, sc.goal, PlanOptions(method="trf", max_time_s=sc.max_time_s))
    assert r.ok, r.reason
    ts, pose, vel, _ = _published(r.t, r.x)
    surge = np.cos(pose[2]) * vel[0] + np.sin(pose[2]) * vel[1]
    assert np.abs(np.diff(surge) / np.diff(ts)).max() <= 0.13


@pytest.mark.slow
def test_mpc_reaches_the_s1_goal_without_a_slew_limit(params, harbour, scenarios, plans):
    from dock.closed_loop import run_mpc
    from planner_service.mpc import MpcOptions
    from sim.loop import SimConfig
    from sim.vessel import wrap_angle

    assert not hasattr(MpcOptions(), "force_rate_n_per_s")
    sc = scenarios["s1"]
    log, report = run_mpc(params, harbour, sc.start, sc.goal, sc.max_time_s, SimConfig(seed=0))
    d = np.hypot(log.state[0] - sc.goal[0], log.state[1] - sc.goal[1])
    h = np.degrees(np.abs(wrap_angle(log.state[2] - sc.goal[2])))
    assert np.any((d < 0.5) & (h < 5.0)) and d[-1] < 0.5  # arrives, and stays within 0.5 m
    ocp = simulate_energy(params, plans["s1"])
    ratio = log.summary(np.array([t.max_rpm for t in params.thrusters]))["E_mech"] / ocp
    print(f"MPC / OCP-TP E_mech on S1: {ratio:.2f}")
    assert ratio > 1.0  # the OCP-TP stays the lowest-energy method


def simulate_energy(params, result) -> float:
    from sim.loop import SimConfig, simulate

    log = simulate(params, result.t, result.x, SimConfig(seed=0))
    return log.summary(np.array([t.max_rpm for t in params.thrusters]))["E_mech"]
