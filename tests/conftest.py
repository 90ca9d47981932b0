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
def s1_traj_file(plans, params, harbour, scenarios, tmp_path_factory):
    """The S1 plan written as a trajectory file, as `dock plan` writes it."""
    from planner_service.messages import plan_request_msg, to_trajectory
    from planner_service.trajectory import write_trajectory

    sc = scenarios["s1"]
    options = PlanOptions(max_time_s=sc.max_time_s, docking=sc.docking)
    path = tmp_path_factory.mktemp("traj") / "s1.traj.json"
    write_trajectory(
        to_trajectory(
            plans["s1"], params, harbour, plan_request_msg(harbour, sc.start, sc.goal, options, "s1")
        ),
        path,
    )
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
