"""Streaming ingest: bounded memory on a log with camera frames, heavy types skipped by default,
--include-topic / --exclude-topic globs (issue 15 item 9)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from heavy_log import write_heavy_log  # noqa: E402

GOLDEN_S1 = Path(__file__).parent / "golden" / "s1-ocp.mcap"


@pytest.fixture(scope="module")
def camera_log(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("heavy") / "camera.mcap"
    write_heavy_log(GOLDEN_S1, path, n_images=1200)  # ~280 MB of 320x240 rgb8 frames, uncompressed
    return path


@pytest.mark.slow
def test_a_log_of_camera_frames_ingests_within_a_fixed_memory_bound(camera_log, tmp_path, run_cli):
    runner = (
        "import resource, sys\n"
        "from dock.cli import analyze_main\n"
        "code = analyze_main(sys.argv[1:])\n"
        "print('MAXRSS', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)\n"
        "sys.exit(code)\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", runner, str(camera_log), "--db", str(tmp_path / "m.duckdb"), "--json"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    rss_mb = int(next(x.split()[1] for x in proc.stderr.splitlines() if x.startswith("MAXRSS"))) / 1024
    assert camera_log.stat().st_size > 250e6
    assert rss_mb < 400, f"peak RSS {rss_mb:.0f} MB for a {camera_log.stat().st_size / 1e6:.0f} MB log"
    doc = json.loads(proc.stdout)
    assert "heavy type" in doc["skipped_topics"]["/camera/image_raw"]
    assert doc["run"]["topic_counts"]["/camera/image_raw"] == 1200  # counted, not stored
    code, out, err = run_cli("analyze", GOLDEN_S1, "--db", tmp_path / "g.duckdb", "--json")
    assert code == 0, err
    assert doc["metrics"] == json.loads(out)["metrics"]  # the frames change no metric


def test_include_heavy_stores_frames_as_typed_arrays(camera_log, tmp_path, run_cli):
    import duckdb

    small = tmp_path / "few.mcap"
    write_heavy_log(GOLDEN_S1, small, n_images=5)
    db = tmp_path / "h.duckdb"
    code, out, err = run_cli("analyze", small, "--db", db, "--include-heavy", "--json")
    assert code == 0, err
    con = duckdb.connect(str(db), read_only=True)
    typ = con.execute(
        "SELECT data_type FROM information_schema.columns WHERE table_name = 't_camera_image_raw' "
        "AND column_name = 'data'"
    ).fetchall()
    n = con.execute("SELECT count(*), min(len(data)) FROM t_camera_image_raw").fetchall()[0]
    con.close()
    assert typ == [("UTINYINT[]",)] and n == (5, 320 * 240 * 3)


def test_topic_globs_choose_what_is_stored(tmp_path, run_cli):
    db = tmp_path / "g.duckdb"
    code, out, err = run_cli(
        "analyze",
        GOLDEN_S1,
        "--db",
        db,
        "--json",
        "--include-topic",
        "/navigation/*",
        "--include-topic",
        "/guidance/*",
        "--exclude-topic",
        "*/twist_body",
    )
    assert code == 0, err
    skipped = json.loads(out)["skipped_topics"]
    assert skipped["/navigation/twist_body"] == "excluded by --exclude-topic"
    assert "/navigation/pose" not in skipped and "/guidance/reference/pose" not in skipped
    assert any(
        t.startswith("/actuators") and why == "not selected by --include-topic" for t, why in skipped.items()
    )


@pytest.mark.slow
def test_an_ingest_killed_part_way_leaves_no_rows_behind(tmp_path, run_cli):
    db = tmp_path / "k.duckdb"
    big = tmp_path / "many.mcap"
    write_heavy_log(GOLDEN_S1, big, 0, repeat=60)  # enough messages for several committed batches
    script = (
        "import os, sys\n"
        "import analytics.ingest as ing\n"
        "calls = {'n': 0}\n"
        "real = ing._append\n"
        "def dying(con, table, data):\n"
        "    real(con, table, data)\n"
        "    calls['n'] += 1\n"
        "    if calls['n'] == 3:\n"
        "        os._exit(9)  # as kill -9: no cleanup runs\n"
        "ing._append = dying\n"
        f"ing.ingest(ing.connect({str(db)!r}), {str(big)!r})\n"
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 9, proc.stderr
    import duckdb

    from analytics.sql import ident

    raw = duckdb.connect(str(db), read_only=True)  # what the killed process left: committed batches
    left = sum(
        raw.execute("SELECT count(*) FROM " + ident(t)).fetchone()[0]
        for (t,) in raw.execute("SELECT table_name FROM tables").fetchall()
    )
    assert raw.execute("SELECT count(*) FROM runs").fetchone()[0] == 0 and left > 0
    raw.close()
    code, out, err = run_cli("analyze", big, "--db", db, "--json")  # connect() drops the orphans first
    assert code == 0, err
    doc = json.loads(out)
    assert doc["run"]["new"] is True
    con = duckdb.connect(str(db), read_only=True)
    n_pose = con.execute("SELECT count(*) FROM t_navigation_pose").fetchone()[0]
    con.close()
    assert n_pose == doc["run"]["topic_counts"]["/navigation/pose"]  # no orphan rows counted twice
