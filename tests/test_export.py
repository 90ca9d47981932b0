"""`dock export`: a plan and a log's executed track as TUM, CSV and a Foxglove MCAP (issue 16 item 4)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

GOLDEN_S1 = Path(__file__).parent / "golden" / "s1-ocp.mcap"


def test_a_plan_exports_to_tum_with_the_documented_frame(run_cli, tmp_path, s1_traj_file):
    from planner_service.trajectory import read_trajectory

    out = tmp_path / "plan.tum"
    code, stdout, err = run_cli("export", s1_traj_file, "--format", "tum", "-o", out)
    assert code == 0, err
    rows = np.loadtxt(out)
    assert rows.ndim == 2 and rows.shape[1] == 8  # t x y z qx qy qz qw, as evo reads it
    traj = read_trajectory(s1_traj_file)
    # one clock (issue 35): a plan's times run from its departure on the wall clock by default
    np.testing.assert_allclose(rows[:, 0], traj.message.departure_unix + traj.t - traj.t[0], atol=1e-6)
    assert run_cli("export", s1_traj_file, "--format", "tum", "--t0", "zero", "-o", out)[0] == 0
    np.testing.assert_allclose(np.loadtxt(out)[:, 0], traj.t - traj.t[0], atol=1e-9)
    np.testing.assert_allclose(rows[:, 1:3].T, traj.x[:2], atol=1e-6)
    yaw = 2 * np.arctan2(rows[:, 6], rows[:, 7])  # about the down axis
    np.testing.assert_allclose(np.cos(yaw), np.cos(traj.x[2]), atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(rows[:, 4:], axis=1), 1.0, atol=1e-9)


def test_a_log_exports_its_executed_track_to_tum_and_csv(run_cli, tmp_path):
    tum, csv = tmp_path / "track.tum", tmp_path / "track.csv"
    assert run_cli("export", GOLDEN_S1, "--format", "tum", "-o", tum)[0] == 0
    assert run_cli("export", GOLDEN_S1, "--format", "csv", "-o", csv)[0] == 0
    rows = np.loadtxt(tum)
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert rows.shape[1] == 8 and table.shape == (len(rows), 4)
    assert rows[0, 0] > 1.5e9  # log time, seconds since the epoch
    np.testing.assert_allclose(table[:, 1:3], rows[:, 1:3])
    assert (np.diff(rows[:, 0]) > 0).all()


def test_the_mcap_scene_reads_back_with_the_path_and_the_harbour(run_cli, tmp_path, s1_traj_file):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = tmp_path / "scene.mcap"
    code, _, err = run_cli("export", s1_traj_file, "--format", "mcap", "-o", out)
    assert code == 0, err
    with open(out, "rb") as fh:
        decoded = {
            ch.topic: (schema.name, msg)
            for schema, ch, _, msg in make_reader(
                fh, decoder_factories=[DecoderFactory()]
            ).iter_decoded_messages()
        }
    assert decoded["/plan"][0] == "nav_msgs/msg/Path"
    assert decoded["/harbour"][0] == "visualization_msgs/msg/MarkerArray"
    path, markers = decoded["/plan"][1], decoded["/harbour"][1]
    assert len(path.poses) > 10 and len(markers.markers) == 53  # every polygon of the bundled map
    assert all(m.type == 4 and len(m.points) >= 4 for m in markers.markers)  # closed line strips
    q = path.poses[0].pose.orientation
    assert math.isclose(q.x**2 + q.y**2 + q.z**2 + q.w**2, 1.0, rel_tol=1e-9)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--format", "kml"], "--format 'kml': must be one of tum, csv, mcap"),
        (["--format", "tum", "-o", "/no/such/folder/x.tum"], "does not exist"),
    ],
)
def test_bad_export_requests_exit_2(run_cli, tmp_path, s1_traj_file, args, message):
    if "-o" not in args:
        args = [*args, "-o", str(tmp_path / "x")]
    code, _, err = run_cli("export", s1_traj_file, *args)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1


def test_a_file_that_is_neither_log_nor_plan_exits_2(run_cli, tmp_path):
    junk = tmp_path / "notes.txt"
    junk.write_text("hello")
    code, _, err = run_cli("export", junk, "-o", tmp_path / "x.tum")
    assert code == 2 and "notes.txt" in err
    assert not (tmp_path / "x.tum").exists()
