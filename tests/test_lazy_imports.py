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


def _loaded(args: list[str], cwd) -> list[str]:
    run = subprocess.run(
        [sys.executable, "-c", RUNNER, json.dumps(HEAVY), *map(str, args)],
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
