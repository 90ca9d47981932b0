"""The OCP planner end to end on the bundled scenarios, and its answers to bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from planner_service import DEFAULT_MAP, SCENARIOS_DIR
from planner_service.methods import body_velocities, inverse_dynamics
from planner_service.ocp import energy
from planner_service.verify import verify_plan
from planner_service.warm_start import thesis_guess as initial_guess
from sim.vessel import wrap_angle


@pytest.mark.parametrize("name", ["s1", "s2", "s3"])
def test_each_scenario_plans_converges_and_verifies_safe(plans, scenarios, name):
    r = plans[name]
    print(name, r.summary())
    assert r.ok, r.reason
    assert r.ocp.converged and r.verification.safe
    assert r.verification.min_clearance_m > 0.0
    assert r.verification.max_dynamics_error_m < 0.1
    assert r.t[-1] <= scenarios[name].max_time_s
    np.testing.assert_allclose(r.x[:, 0], scenarios[name].start, atol=1e-9)  # x_0 fixed
    np.testing.assert_allclose(r.x[:2, -1], scenarios[name].goal[:2], atol=1e-6)
    np.testing.assert_allclose(r.x[3:, -1], 0.0, atol=1e-6)  # at rest
    assert abs(wrap_angle(r.x[2, -1] - scenarios[name].goal[2])) < 1e-6
    assert np.hypot(r.u[0::2], r.u[1::2]).max() <= 500.0 * (1 + 1e-6)


def test_s3_keeps_its_transit_speed_and_ends_alongside_the_quay(plans, scenarios, harbour, params):
    r = plans["s3"]
    assert r.x[3, 0] == pytest.approx(1.0)
    poly, dist = harbour.nearest(*r.x[:2, -1])
    assert poly.id == "26" and dist < 2.0  # alongside polygon 26's quay edge
    assert r.verification.min_clearance_m < 0.5  # the hull comes close to the quay only at the berth
    assert any("docking relaxation" in n for n in r.notes)


def test_s2_goes_around_the_pontoon(plans, harbour):
    from shapely.geometry import LineString

    r = plans["s2"]
    track = LineString(r.x[:2].T)
    pontoon = next(p for p in harbour.polygons if p.id == "10")
    assert not track.intersects(pontoon.shape)
    assert len(r.astar_path) > 2


def test_ocp_uses_less_energy_than_the_timed_astar_guess(plans, params, scenarios):
    for name, r in plans.items():
        sc = scenarios[name]
        h = r.t[1] - r.t[0]
        guess = initial_guess(r.astar_path, sc.start[2], sc.goal[2], r.n_steps)
        t = h * np.arange(guess.shape[1])
        guess[3:] = body_velocities(t, guess[:3], sc.start[3:])  # timed at constant speed, from rest to rest
        e_guess = energy(inverse_dynamics(params, t, guess), h)
        print(name, "OCP", r.energy, "A* guess", e_guess)
        assert r.energy < e_guess


def test_verification_catches_a_hull_that_hits_land(plans, params, harbour):
    r = plans["s1"]
    x = r.x.copy()
    x[1] -= 40.0  # shift the whole plan 40 m west, into the Ravnkloa quay
    report = verify_plan(params, harbour, r.t, x, r.u, np.r_[x[:2, -1], r.x[2, -1], 0, 0, 0])
    assert not report.safe
    assert any(v.kind == "collision" for v in report.violations)


@pytest.mark.parametrize("shift_m", [0.0, 12.0, 40.0])  # the S3 berth as planned, closer to land, into it
def test_the_verifications_hull_sweep_is_exact_where_it_matters(plans, params, harbour, shift_m):
    """exact_near_minimum_only measures hull polygons only near the closest approach: its minimum
    and the states that touch land equal the full sweep's, and elsewhere it never exceeds it."""
    from planner_service.verify import NEAREST_PROBES, PROBE_EVERY, hull_clearance, reintegrate

    r = plans["s3"]
    _, states = reintegrate(params, r.t, r.x, r.u, 0.1, from_nodes=True)  # the sweep's 0.1 s samples
    assert states.shape[1] > 4 * NEAREST_PROBES * PROBE_EVERY  # more probes than the bound measures
    states[1] -= shift_m
    full, full_ids = hull_clearance(params, harbour, states)
    quick, quick_ids = hull_clearance(params, harbour, states, exact_near_minimum_only=True)
    k = int(np.argmin(full))
    assert quick.min() == pytest.approx(full.min(), abs=1e-9) and quick_ids[k] == full_ids[k]
    assert ((quick <= 0) == (full <= 0)).all()
    assert (quick <= full + 1e-9).all()
    if shift_m == 40.0:
        assert (full <= 0).any()


def test_a_track_far_from_land_reports_its_distance_as_a_lower_bound(params, harbour):
    """With no land within the corridor every state gets the track's distance to land, measured on
    the track simplified to 1 cm: at most 1 cm below the exact distance, never above it."""
    from shapely.geometry import LineString

    from planner_service.verify import CORRIDOR_M, FAR_TRACK_TOL_M, hull_clearance

    n0, n1, e0, e1 = harbour.extent
    k = np.linspace(0.0, 1.0, 5001)  # 500 m of 0.1 m samples with a wiggle, 200 m north of the map
    states = np.zeros((6, len(k)))
    states[0] = n1 + 200.0 + 3.0 * np.sin(20.0 * k)
    states[1] = e0 + 500.0 * k
    states[2] = 0.3
    exact, exact_id = harbour.clearance(LineString(states[:2].T))
    clear, ids = hull_clearance(params, harbour, states, exact_near_minimum_only=True)
    assert exact > CORRIDOR_M
    assert (clear <= exact).all() and (clear >= exact - FAR_TRACK_TOL_M - 1e-9).all()
    assert set(ids) == {exact_id}


def test_verification_catches_dynamics_and_bounds(plans, params, harbour, scenarios):
    r = plans["s1"]
    u = r.u * 3.0  # inputs that neither match the states nor respect the 500 N disc
    report = verify_plan(params, harbour, r.t, r.x, u, scenarios["s1"].goal)
    kinds = {v.kind for v in report.violations}
    assert not report.safe and "dynamics" in kinds


# --- CLI: plan end to end, and bad input ---------------------------------------------------------


def test_plan_cli_writes_a_verified_trajectory(run_cli, tmp_path):
    out = tmp_path / "s1.traj.json"
    plot = tmp_path / "s1.png"
    code, stdout, err = run_cli(
        "plan", "--scenario", SCENARIOS_DIR / "s1.toml", "-o", out, "--json", "--plot", plot
    )
    assert code == 0, err
    summary = json.loads(stdout)
    for key in (
        "status",
        "converged",
        "safe",
        "duration_s",
        "n_steps",
        "energy",
        "min_clearance_m",
        "astar_time_s",
        "solve_time_s",
        "total_time_s",
        "iterations",
    ):
        assert key in summary
    assert summary["converged"] and summary["safe"]
    doc = json.loads(out.read_text())
    assert doc["schema_version"] == 1 and doc["verification"]["safe"] is True
    assert len(doc["t"]) == len(doc["states"]) == len(doc["inputs"]) + 1
    assert doc["provenance"]["map_sha256"] and doc["provenance"]["library_versions"]["casadi"]
    assert plot.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("style", ["equals", "space"])
def test_negative_coordinates_both_ways(run_cli, tmp_path, style):
    out = tmp_path / "x.traj.json"
    start, goal = "-452,-334,48.5", "-420.15,-329.34,-45"
    args = [f"--start={start}", f"--goal={goal}"] if style == "equals" else ["--start", start, "--goal", goal]
    code, stdout, err = run_cli("plan", "--map", DEFAULT_MAP, *args, "-o", out, "--json")
    assert code == 0, err
    assert json.loads(stdout)["safe"]


C_SHAPE = [
    [0, 0],
    [40, 0],
    [40, 40],
    [22, 40],
    [22, 30],
    [30, 30],
    [30, 10],
    [10, 10],
    [10, 30],
    [18, 30],
    [18, 40],
    [0, 40],
]


@pytest.mark.parametrize(
    "args, message",
    [
        (["--start=-452,-368,0", "--goal=-420,-329,0"], "start (-452.00, -368.00) is inside land polygon 26"),
        (["--start=-452,-334,0", "--goal=-452,-368,0"], "goal (-452.00, -368.00) is inside land polygon 26"),
        (
            ["--start=-426.13,-345.15,0", "--goal=-452,-334,0"],
            "start (-426.13, -345.15) is inside the 3 m obstacle band of polygon 26",
        ),
        (
            ["--start=-452,-334,0", "--goal=-426.13,-345.15,50", "--no-dock"],
            "inside the 3 m obstacle band of polygon 26",
        ),
        (["--start=-452,-334,0", "--goal=-425.52,-345.66,50"], "the hull needs at least 1.50 m"),
        (["--start=nan,-334,0", "--goal=-420,-329,0"], "--start.north: must be finite"),
        (["--start=-452,-334,0", "--goal=-420,inf,0"], "--goal.east: must be finite"),
        (["--start=-452,-334", "--goal=-420,-329,0"], "--start: expected N,E,HDG or N,E,HDG,U,V,R"),
        (["--start=-452,abc,0", "--goal=-420,-329,0"], "--start.east: 'abc' is not a number"),
        (["--start=1e9,-334,0", "--goal=-420,-329,0"], "out of bounds"),
        (["--start=-452,-334,0,9,0,0", "--goal=-420,-329,0"], "speed (9.0, 0.0) m/s is out of bounds"),
        (["--start=-452,-334,0", "--goal=-420,-329,0", "--time-step", "0"], "option time_step_s=0.0"),
    ],
)
def test_bad_input_exits_2_with_a_clear_message(run_cli, tmp_path, args, message):
    out = tmp_path / "bad.traj.json"
    code, stdout, err = run_cli("plan", "--map", DEFAULT_MAP, *args, "-o", out)
    assert code == 2, err
    assert message in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()


def test_unreachable_goal_exits_2(run_cli, tmp_path):
    m = {
        "name": "pocket",
        "frame": {"name": "ned", "origin": {"lat": 63.4, "lon": 10.4}},
        "polygons": [{"id": "c-quay", "vertices": C_SHAPE}],
    }
    path = tmp_path / "pocket.json"
    path.write_text(json.dumps(m))
    code, _, err = run_cli(
        "plan", "--map", path, "--start=-20,20,0", "--goal=20,20,0", "-o", tmp_path / "x.json"
    )
    assert code == 2
    assert "goal unreachable from start" in err


# slow by construction: a 0.1 s step at 0.05 m/s gives thousands of nodes, far beyond 0.1 s of IPOPT
SLOW = ("--max-time", "10")  # S1 cannot be flown in 10 s at 1 m/s: the solver fails, deterministically


def test_unconverged_solve_is_not_written_as_a_trajectory(run_cli, tmp_path):
    out = tmp_path / "s2.traj.json"
    code, _, err = run_cli("plan", "--scenario", SCENARIOS_DIR / "s2.toml", "-o", out, *SLOW)
    assert code == 3
    assert "did not converge" in err
    assert not out.exists()
    failed = json.loads((tmp_path / "s2.traj.json.failed.json").read_text())
    assert failed["solver"]["converged"] is False
    assert failed["verification"]["safe"] is False  # an unconverged iterate is never marked safe
    assert failed["verification"]["violations"][0]["kind"] == "solver"
    code, _, err = run_cli("simulate", tmp_path / "s2.traj.json.failed.json", "-o", tmp_path / "f.mcap")
    assert code == 2 and "the solver did not converge" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "f.mcap").exists()


def test_a_failed_replan_moves_the_previous_plan_aside(run_cli, tmp_path):
    out = tmp_path / "s1.traj.json"
    assert run_cli("plan", "--scenario", SCENARIOS_DIR / "s1.toml", "-o", out)[0] == 0
    code, _, err = run_cli("plan", "--scenario", SCENARIOS_DIR / "s1.toml", "-o", out, *SLOW)
    assert code == 3 and "moved the earlier" in err
    assert not out.exists()  # the requested name holds no plan this request did not produce
    previous = json.loads((tmp_path / "s1.traj.json.previous").read_text())
    assert previous["solver"]["converged"] is True
