"""--vessel wherever the model is used: the plan is made for the file given, its hash travels in
the trajectory file and the log, and flying a plan made for another vessel says so (issue 32)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from analytics.identify import apply_factors, with_thrust_gain
from sim.vessel import load_vessel, vessel_toml


@pytest.fixture(scope="module")
def heavy_file(tmp_path_factory) -> Path:
    """milliAmpere with twice the added mass, 1.5 x the damping and 0.6 of the thrust."""
    factors = {
        "added_m11": 2.0,
        "added_m22": 2.0,
        "added_m33": 2.0,
        "damping_surge": 1.5,
        "damping_sway": 1.5,
    }
    path = tmp_path_factory.mktemp("vessels") / "heavy.toml"
    path.write_text(vessel_toml(with_thrust_gain(apply_factors(load_vessel(), factors), 0.6)))
    return path


@pytest.fixture(scope="module")
def two_plans(heavy_file, tmp_path_factory):
    from dock.cli import main

    d = tmp_path_factory.mktemp("plans")
    default, heavy = d / "s1.traj.json", d / "s1-heavy.traj.json"
    assert main(["plan", "--scenario", "s1", "-o", str(default)]) == 0
    assert main(["plan", "--scenario", "s1", "--vessel", str(heavy_file), "-o", str(heavy)]) == 0
    return default, heavy


def test_a_heavier_vessel_gets_another_plan_and_its_hash_is_in_the_trajectory_file(two_plans, heavy_file):
    default, heavy = (json.loads(p.read_text()) for p in two_plans)
    assert heavy["vessel_sha256"] == load_vessel(heavy_file).sha256 == heavy["vessel"]["config_sha256"]
    assert default["vessel_sha256"] == load_vessel().sha256
    assert heavy["energy"] != pytest.approx(default["energy"], rel=1e-3)
    assert heavy["states"] != default["states"]


def test_flying_a_plan_with_another_vessel_warns_with_both_hashes_and_strict_refuses(
    two_plans, heavy_file, run_cli, tmp_path
):
    default, _ = two_plans
    code, out, err = run_cli(
        "simulate", str(default), "-o", str(tmp_path / "a.mcap"), "--vessel", str(heavy_file)
    )
    assert code == 0, err
    warning = next(line for line in err.splitlines() if "planned for vessel file" in line)
    assert load_vessel().sha256[:12] in warning and load_vessel(heavy_file).sha256[:12] in warning
    code, out, err = run_cli(
        "simulate",
        str(default),
        "-o",
        str(tmp_path / "b.mcap"),
        "--vessel",
        str(heavy_file),
        "--strict-vessel",
    )
    assert code == 2 and "--strict-vessel" in err and not (tmp_path / "b.mcap").exists()
    code, out, err = run_cli("simulate", str(default), "-o", str(tmp_path / "c.mcap"))
    assert code == 0 and "planned for vessel file" not in err


def test_the_log_records_the_vessel_it_was_flown_with(two_plans, heavy_file, run_cli, tmp_path):
    _, heavy = two_plans
    log = tmp_path / "heavy.mcap"
    code, out, err = run_cli("simulate", str(heavy), "-o", str(log), "--vessel", str(heavy_file), "--json")
    assert code == 0 and "planned for vessel file" not in err, err
    code, out, err = run_cli("log", "info", str(log), "--json")
    assert load_vessel(heavy_file).sha256 in out


def test_check_vessel_reports_the_plan_on_the_second_vessel_beside_its_own(heavy_file, run_cli, tmp_path):
    code, out, err = run_cli(
        "plan",
        "--scenario",
        "s1",
        "-o",
        str(tmp_path / "s1.traj.json"),
        "--check-vessel",
        str(heavy_file),
        "--json",
    )
    assert code == 0, err
    report = json.loads(out)["check_vessel"]
    assert report["vessel_sha256"] == load_vessel(heavy_file).sha256
    own, other = report["plan_vessel"], report["check_vessel"]
    for key in ("verification_min_clearance_m", "closed_loop_min_clearance_m", "final_position_error_m",
                "peak_thrust_demand_n", "verification_open_loop_drift_m"):  # fmt: skip
        assert own[key] is not None and other[key] is not None, key
    # the plan's inputs do not fly the heavier, weaker vessel where they fly the model
    assert other["verification_open_loop_drift_m"] > 3 * own["verification_open_loop_drift_m"]
    assert other["peak_thrust_demand_n"] > own["peak_thrust_demand_n"]


def test_check_vessel_works_without_the_top_level_cli_loaded(heavy_file, tmp_path):
    """planner_service's plan command on its own (a fresh interpreter, dock.cli never imported):
    --check-vessel flies the plan through planner_service.checked, not a hook dock.cli installs."""
    import subprocess
    import sys

    script = (
        "import sys, typer\n"
        "from planner_service.cli import plan as plan_command\n"
        "app = typer.Typer()\n"
        "app.command()(plan_command)\n"
        "try:\n"
        "    app(sys.argv[1:], standalone_mode=False)\n"
        "finally:\n"
        "    assert 'dock.cli' not in sys.modules and 'dock.pipeline' not in sys.modules\n"
    )
    out = tmp_path / "s1.traj.json"
    run = subprocess.run(
        [
            sys.executable,
            "-c",
            script,
            "--scenario",
            "s1",
            "-o",
            str(out),
            "--check-vessel",
            str(heavy_file),
            "--json",
        ],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    assert json.loads(run.stdout)["check_vessel"]["vessel_sha256"] == load_vessel(heavy_file).sha256
