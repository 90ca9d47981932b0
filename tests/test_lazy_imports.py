"""Each command loads only what it uses: its common form, run in a fresh interpreter (in process
there, as `dock` runs it), leaves the heavy libraries it does not need out of sys.modules."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from planner_service import SCENARIOS_DIR

HEAVY = ("scipy", "rerun", "duckdb", "matplotlib", "grpc", "pyarrow", "dask", "pyais", "mcap", "rosbags")

RUNNER = """
import contextlib, io, json, sys
from dock.cli import main
with contextlib.redirect_stdout(io.StringIO()):
    code = main(sys.argv[2:])
heavy = json.loads(sys.argv[1])
print(json.dumps({"code": code, "loaded": [h for h in heavy if any(m == h or m.startswith(h + ".") for m in sys.modules)]}))
"""


def _loaded(args: list[str], cwd, heavy=HEAVY) -> list[str]:
    """Which of `heavy` (module names) the command `args` leaves in sys.modules, in a fresh interpreter."""
    run = subprocess.run(
        [sys.executable, "-c", RUNNER, json.dumps(heavy), *map(str, args)],
        cwd=cwd,
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    out = json.loads(run.stdout.strip().splitlines()[-1])
    assert out["code"] in (0, None), (args, out)
    return out["loaded"]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A plan of S1 and its flight's log, made by the CLI."""
    from dock.cli import main

    d = tmp_path_factory.mktemp("lazy")
    assert main(["plan", "--scenario", "s1", "-o", str(d / "s1.traj.json")]) == 0
    assert main(["simulate", str(d / "s1.traj.json"), "-o", str(d / "s1.mcap")]) == 0
    return d


@pytest.mark.parametrize(
    "command, allowed",
    [
        (["map", "info"], set()),
        (["plan", "--scenario", "s1", "-o", "p.traj.json"], {"scipy"}),  # scipy's Dijkstra: the A* search
        (["simulate", "{d}/s1.traj.json", "-o", "s.mcap"], {"rosbags"}),  # its typestore lays out the messages
        (["analyze", "{d}/s1.mcap"], {"duckdb", "pyarrow", "mcap", "rosbags"}),
        (["traffic", "info", str(SCENARIOS_DIR / "s3-crossing-boat.nmea")], {"pyais"}),
    ],
)
def test_a_command_loads_only_the_heavy_libraries_it_uses(files, tmp_path, command, allowed):
    args = [a.format(d=files) for a in command]
    assert set(_loaded(args, tmp_path)) <= allowed


def test_flying_a_plan_loads_neither_the_planner_nor_rosbags_full_typestores(files, tmp_path):
    """`dock simulate` reads, re-verifies and flies a plan: the planner (CasADi's OCP, the A*
    search) and rosbags' ~250 ROS 2 message classes are not what it needs (0.1-0.2 s each)."""
    heavy = ("planner_service.planner", "planner_service.ocp", "rosbags.typesys.stores.ros2_humble")
    assert _loaded(["simulate", files / "s1.traj.json", "-o", "s.mcap"], tmp_path, heavy) == []


def test_analyzing_a_log_that_carries_its_schemas_makes_no_ros2_default_types(files, tmp_path):
    """An MCAP log carries every definition it uses: analyze builds its typestore from those alone,
    not from rosbags' ROS 2 store (~250 message classes made at 0.2-0.3 s)."""
    heavy = ("rosbags.typesys.stores.ros2_humble", "planner_service.planner")
    assert _loaded(["analyze", files / "s1.mcap", "--db", "a.duckdb"], tmp_path, heavy) == []
