"""Trajectory files: the protobuf schema, the writer and the validating reader."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from planner_service import REPO_ROOT
from planner_service.trajectory import parse_trajectory, read_trajectory, to_json, write_trajectory
from sim.errors import InputError

PROTO_DIR = REPO_ROOT / "planner_service" / "proto"


def test_round_trip(s1_traj_file, s1_plan):
    loaded = read_trajectory(s1_traj_file)
    r = s1_plan
    np.testing.assert_array_equal(loaded.t, r.t)
    np.testing.assert_array_equal(loaded.x, r.x)
    np.testing.assert_array_equal(loaded.u, r.u)
    msg = loaded.message
    assert msg.verification.safe and msg.solver.converged
    assert len(msg.astar_path) == len(r.astar_path)
    assert msg.provenance.request.scenario == "s1"


def test_json_keeps_proto_field_names(synthetic_traj_file):
    doc = json.loads(synthetic_traj_file.read_text())
    for key in (
        "schema_version",
        "provenance",
        "vessel",
        "frame",
        "t",
        "states",
        "inputs",
        "astar_path",
        "solver",
        "verification",
    ):
        assert key in doc
    assert set(doc["states"][0]) == {"north", "east", "heading", "u", "v", "r"}
    assert set(doc["inputs"][0]["thrusters"][0]) == {"fx", "fy"}
    for key in ("status", "converged", "iterations", "solve_time_s", "objective"):
        assert key in doc["solver"]
    for key in ("safe", "min_clearance_m", "max_dynamics_error_m"):
        assert key in doc["verification"]


def _mutated(path, fn):
    doc = json.loads(path.read_text())
    fn(doc)
    return json.dumps(doc)


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d.update(schema_version=2), "schema_version 2 is not supported"),
        (lambda d: d["t"].__setitem__(3, "NaN"), "t[3] holds NaN"),
        (lambda d: d["states"][5].update(north="Infinity"), "states[5] holds NaN or inf"),
        (lambda d: d["t"].__setitem__(4, 1.0), "t is not strictly increasing at index 4"),
        (lambda d: d["states"].pop(), "states has"),
        (lambda d: d["inputs"].pop(), "inputs has"),
        (lambda d: d.update(bogus=1), "does not match the Trajectory schema"),
    ],
)
def test_reader_rejects_broken_files(synthetic_traj_file, mutate, message):
    with pytest.raises(InputError, match=message.replace("[", r"\[").replace("]", r"\]")):
        parse_trajectory(_mutated(synthetic_traj_file, mutate), "x.traj.json")


def test_writer_is_atomic(synthetic_traj_file, tmp_path):
    loaded = read_trajectory(synthetic_traj_file)
    target = tmp_path / "t.traj.json"
    write_trajectory(loaded.message, target)
    assert target.read_text() == to_json(loaded.message) + "\n"
    assert not list(tmp_path.glob("*.tmp"))


def test_generated_code_matches_the_proto(tmp_path):
    pytest.importorskip("grpc_tools")
    # the command that made the committed code, run from the repository root
    cmd = [
        sys.executable,
        "-m",
        "grpc_tools.protoc",
        "-I.",
        f"--python_out={tmp_path}",
        f"--pyi_out={tmp_path}",
        f"--grpc_python_out={tmp_path}",
        "planner_service/proto/docking.proto",
    ]
    subprocess.run(cmd, check=True, cwd=REPO_ROOT)
    for name in ("docking_pb2.py", "docking_pb2.pyi", "docking_pb2_grpc.py"):
        fresh = (tmp_path / "planner_service" / "proto" / name).read_text()
        assert fresh == (PROTO_DIR / name).read_text(), f"{name} is stale: regenerate it"
