"""Shared fixtures: the bundled vessel, map and scenarios, and one real plan per scenario."""

from __future__ import annotations

from pathlib import Path

import pytest

from planner_service import DEFAULT_MAP, SCENARIOS_DIR
from planner_service.maps import load_map
from planner_service.planner import PlanOptions, plan
from planner_service.scenarios import load_scenario
from sim.vessel import load_vessel

DATA = Path(__file__).resolve().parent / "data"  # test data written by others, with licences (data/README.md)
SCENARIO_NAMES = ("s1", "s2", "s3")


@pytest.fixture(scope="session")
def params():
    return load_vessel()


@pytest.fixture(scope="session")
def harbour():
    return load_map(DEFAULT_MAP)


@pytest.fixture(scope="session")
def scenarios():
    return {name: load_scenario(SCENARIOS_DIR / f"{name}.toml") for name in SCENARIO_NAMES}


@pytest.fixture(scope="session")
def plans(params, harbour, scenarios):
    """One real IPOPT plan per bundled scenario, shared by the tests that inspect plans."""
    return {
        name: plan(
            params, harbour, sc.start, sc.goal, PlanOptions(max_time_s=sc.max_time_s, docking=sc.docking)
        )
        for name, sc in scenarios.items()
    }


@pytest.fixture(scope="session")
def s1_plan(params, harbour, scenarios):
    """The real IPOPT plan of S1 alone (for the tests that fly or view it)."""
    sc = scenarios["s1"]
    return plan(params, harbour, sc.start, sc.goal, PlanOptions(max_time_s=sc.max_time_s, docking=sc.docking))


@pytest.fixture(scope="session")
def s1_traj_file(s1_plan, params, harbour, scenarios, tmp_path_factory):
    """The S1 plan written as a trajectory file, as `dock plan` writes it."""
    from planner_service.messages import plan_request_msg, to_trajectory
    from planner_service.trajectory import write_trajectory

    sc = scenarios["s1"]
    options = PlanOptions(max_time_s=sc.max_time_s, docking=sc.docking)
    path = tmp_path_factory.mktemp("traj") / "s1.traj.json"
    write_trajectory(
        to_trajectory(s1_plan, params, harbour, plan_request_msg(harbour, sc.start, sc.goal, options, "s1")),
        path,
    )
    return path


@pytest.fixture(scope="session")
def synthetic_traj_file(params, harbour, tmp_path_factory):
    """A small trajectory file made without a solver (12 nodes along a line in open water, every
    section the writer fills): for the tests that only read and write the format."""
    import numpy as np

    from planner_service.proto import docking_pb2 as pb
    from planner_service.trajectory import (
        fill_states_inputs,
        new_provenance,
        state_msg,
        vessel_msg,
        write_trajectory,
    )

    t = 2.0 * np.arange(12)
    x = np.zeros((6, 12))
    x[0], x[1], x[3] = -450.0 + 0.5 * t, -330.0, 0.5
    u = np.zeros((2 * params.n_thrusters, 11))
    traj = pb.Trajectory(schema_version=1, method="ocp", vessel=vessel_msg(params), energy=1.0)
    traj.provenance.CopyFrom(new_provenance(harbour, pb.PlanRequest(scenario="synthetic"), "synthetic"))
    traj.frame.CopyFrom(
        pb.Frame(name="piren", origin_lat_deg=harbour.origin[0], origin_lon_deg=harbour.origin[1])
    )
    fill_states_inputs(traj, t, x, u)
    traj.astar_path.extend([pb.Point2(north=-450.0, east=-330.0), pb.Point2(north=-439.0, east=-330.0)])
    traj.solver.CopyFrom(pb.SolverReport(solver="none", status="synthetic", converged=True, iterations=0))
    traj.verification.CopyFrom(
        pb.VerificationReport(safe=True, min_clearance_m=5.0, max_dynamics_error_m=0.0)
    )
    traj.start.CopyFrom(state_msg(x[:, 0]))
    traj.goal.CopyFrom(state_msg(x[:, -1]))
    path = tmp_path_factory.mktemp("synthetic") / "synthetic.traj.json"
    write_trajectory(traj, path)
    return path


@pytest.fixture
def run_cli(capsys):
    """Run `dock ARGS...` in-process; returns (exit code, stdout, stderr)."""
    from dock.cli import main

    def run(*args: str):
        code = main([str(a) for a in args])
        out = capsys.readouterr()
        return code, out.out, out.err

    return run


def shared_path(*parts: str) -> Path:
    """A file of tests/data (copied from the project's external material); it must be there."""
    path = DATA.joinpath(*parts)
    assert path.exists(), f"test data {path} is missing (see tests/data/README.md)"
    return path
