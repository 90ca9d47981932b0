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
        # the peak of this process's own memory (VmHWM [KiB]): getrusage's ru_maxrss keeps the
        # peak of the forked image before exec, i.e. of the pytest process that starts it
        "import sys\n"
        "from dock.cli import analyze_main\n"
        "code = analyze_main(sys.argv[1:])\n"
        "print('MAXRSS', next(l.split()[1] for l in open('/proc/self/status') if l.startswith('VmHWM')), file=sys.stderr)\n"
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


def test_include_heavy_stores_frames_in_pieces_beside_their_messages(camera_log, tmp_path, run_cli):
    """--include-heavy stores the frames: their other fields in the topic table with the byte
    count, the bytes in 16 KiB pieces in <table>_bytes, which reassemble to the frame exactly."""
    import duckdb
    import numpy as np

    from analytics.ingest import PIECE_BYTES

    small = tmp_path / "few.mcap"
    write_heavy_log(GOLDEN_S1, small, n_images=5)
    pixels = np.random.default_rng(7).integers(0, 255, 320 * 240 * 3, dtype=np.uint8)  # heavy_log's frame
    db = tmp_path / "h.duckdb"
    code, out, err = run_cli("analyze", small, "--db", db, "--include-heavy", "--json")
    assert code == 0, err
    con = duckdb.connect(str(db), read_only=True)
    rows = con.execute(
        "SELECT arrival, data_bytes, width, height FROM t_camera_image_raw ORDER BY arrival"
    ).fetchall()
    assert len(rows) == 5 and all(r[1:] == (320 * 240 * 3, 320, 240) for r in rows)
    for arrival, size, _, _ in rows:
        pieces = con.execute(
            "SELECT piece, data FROM t_camera_image_raw_bytes WHERE arrival = ? AND field = 'data' ORDER BY piece",
            [arrival],
        ).fetchall()
        assert [p for p, _ in pieces] == list(range(-(-size // PIECE_BYTES)))
        assert all(len(d) <= PIECE_BYTES for _, d in pieces)
        assert b"".join(d for _, d in pieces) == pixels.tobytes()
    con.close()
    code, out, err = run_cli(
        "analyze", small, "--db", db, "--include-heavy", "--export-parquet", tmp_path / "pq"
    )
    assert code == 0, err
    exported = duckdb.sql(
        f"SELECT count(*), sum(octet_length(data)) FROM read_parquet('{(tmp_path / 'pq').as_posix()}/camera_image_raw_bytes/*/*.parquet')"
    ).fetchall()[0]
    assert exported == (5 * -(-320 * 240 * 3 // PIECE_BYTES), 5 * 320 * 240 * 3)


def test_byte_pieces_keep_each_message_with_its_arrival():
    import numpy as np

    from analytics.ingest import PIECE_BYTES, _byte_pieces

    rng = np.random.default_rng(3)
    sizes = [0, 5, PIECE_BYTES, PIECE_BYTES + 1, 3 * PIECE_BYTES + 7]
    frames = [rng.integers(0, 255, n, dtype=np.uint8) for n in sizes]
    arrivals = np.array([40, 42, 41, 44, 43])  # time order differs from the log's order
    table = _byte_pieces(9, arrivals, {"data": frames}).to_pydict()
    assert set(table["run_id"]) == {9} and set(table["field"]) == {"data"}
    for frame, arrival in zip(frames, arrivals):
        mine = sorted(
            (p, d) for a, p, d in zip(table["arrival"], table["piece"], table["data"]) if a == arrival
        )
        assert [p for p, _ in mine] == list(range(max(1, -(-len(frame) // PIECE_BYTES))))
        assert b"".join(d for _, d in mine) == frame.tobytes()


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
