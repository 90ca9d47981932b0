"""The comparison methods (thesis §5.1) and the study."""

from __future__ import annotations

import json

import pytest

from planner_service import SCENARIOS_DIR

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


def test_mpc_docks_s1_in_closed_loop(run_cli, tmp_path):
    out = tmp_path / "s1-mpc.mcap"
    code, stdout, err = run_cli("simulate", "--method", "mpc", "--scenario", SCENARIOS_DIR / "s1.toml", "-o", out,
                                "--json", "--extra-time", "10")  # fmt: skip
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["final_position_error_m"] < 0.5 and summary["final_heading_error_deg"] < 5.0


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


def test_reduced_study_runs_and_reports(run_cli, tmp_path):
    code, out, err = run_cli(
        "study", "--only", "s1:ocp,s1:trf", "--out", tmp_path / "report", "--jobs", "2", "--json"
    )
    assert code == 0, err
    runs = json.loads(out)["runs"]
    assert [(r["scenario"], r["method"]) for r in runs] == [("s1", "ocp"), ("s1", "trf")]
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
        }
    report = (tmp_path / "report" / "report.md").read_text()
    assert "| OCP-TP |" in report and "0.56 (1.00)" in report and "**Finding**" in report
    assert (tmp_path / "report" / "s1_trajectories.png").exists()
    code, _, err = run_cli("study", "--only", "s2:trf", "--out", tmp_path / "bad")
    assert code == 2 and "not every run is in the thesis matrix" in err
