"""Every output is checked before any work (issue 35): names the OS would refuse late, empty names,
folders where files go and files where folders go, unwritable places: exit 2, one line, nothing
written or committed. One table over the commands and their outputs."""

from __future__ import annotations

import os

import pytest

from planner_service import REPO_ROOT

GOLDEN = REPO_ROOT / "tests" / "golden" / "s1-ocp.mcap"
LONG = "n" * 300


def _cases(tmp):
    a_file = tmp / "a_file.txt"
    a_file.write_text("x")
    folder = tmp / "folder"
    folder.mkdir()
    (tmp / "loop1").symlink_to(tmp / "loop2")
    (tmp / "loop2").symlink_to(tmp / "loop1")
    db = ["--db", str(tmp / "t.duckdb")]
    return [
        (["plan", "--scenario", "s1", "-o", str(tmp / f"{LONG}.traj.json")], "longer than"),
        (["plan", "--scenario", "s1", "-o", str(tmp / "loop1")], "cannot follow the link"),
        (["plan", "--scenario", "s1", "-o", "/proc/x.traj.json"], "not writable"),
        (["analyze", str(GOLDEN), *db, "--plots", ""], "needs a folder name"),
        (["analyze", str(GOLDEN), *db, "--plots", str(a_file)], "exists and is not a folder"),
        (["analyze", str(GOLDEN), *db, "--rrd", str(folder)], "is a folder"),
        (["view", str(GOLDEN), "--rrd", str(folder)], "is a folder"),
        (["map", "show", "-o", str(tmp / "missing" / "m.png")], "does not exist"),
        (["map", "show", "-o", str(folder)], "is a folder"),
        (["sweep", "--out", ""], "needs a folder name"),
        (["sweep", "--out", str(a_file)], "exists and is not a folder"),
        (["replay", str(GOLDEN), "--plots", str(a_file)], "exists and is not a folder"),
        (["plan", "--scenario", "s1", "-o", str(tmp / "p.traj.json"), "--rrd", str(folder)], "is a folder"),
        (
            [
                "simulate",
                "--method",
                "mpc",
                "--scenario",
                "s1",
                "-o",
                str(tmp / "s.mcap"),
                "--rrd",
                str(folder),
            ],
            "is a folder",
        ),
    ]


@pytest.mark.parametrize("k", range(14))
def test_an_output_the_os_would_refuse_is_refused_before_any_work(run_cli, tmp_path, k):
    args, message = _cases(tmp_path)[k]
    before = sorted(p.name for p in tmp_path.rglob("*"))
    code, out, err = run_cli(*args)
    assert code == 2, (args, err)
    assert len(err.strip().splitlines()) == 1 and message in err, (args, err)
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # nothing written, no database


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes through file permissions")
def test_an_existing_read_only_file_is_refused(run_cli, tmp_path):
    target = tmp_path / "s1.traj.json"
    target.write_text("x")
    target.chmod(0o444)
    code, out, err = run_cli("plan", "--scenario", "s1", "-o", str(target))
    assert code == 2 and "cannot be written" in err
