"""`dock log info`: what a log holds, without ingesting it, for every format (issue 16 item 1)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from conftest import shared_path

GOLDEN_S1 = Path(__file__).parent / "golden" / "s1-ocp.mcap"


def _info(run_cli, *paths) -> tuple[int, list[dict], str]:
    code, out, err = run_cli("log", "info", *paths, "--json")
    return code, json.loads(out) if out.strip() else [], err


def _no_summary_copy(dst: Path) -> Path:
    from mcap.reader import make_reader
    from mcap.writer import IndexType, Writer

    with open(GOLDEN_S1, "rb") as fh, open(dst, "wb") as out:
        w = Writer(
            out,
            use_statistics=False,
            use_summary_offsets=False,
            index_types=IndexType.NONE,
            repeat_channels=False,
            repeat_schemas=False,
        )
        w.start()
        ids = {}
        for schema, channel, msg in make_reader(fh).iter_messages(log_time_order=True):
            if channel.id not in ids:
                sid = w.register_schema(schema.name, schema.encoding, schema.data)
                ids[channel.id] = w.register_channel(channel.topic, channel.message_encoding, sid)
            w.add_message(ids[channel.id], log_time=msg.log_time, data=msg.data, publish_time=msg.log_time)
        w.finish()
    return dst


@pytest.mark.parametrize(
    "where, fmt, source",
    [
        ("golden", "mcap", "summary"),
        ("ros1", "ros1-bag", "bag index"),
        ("ros2-mcap", "rosbag2-mcap", "summary"),
        ("ros2-sqlite", "rosbag2-sqlite3", "sqlite3 tables"),
        ("no-summary", "mcap", "scan (no summary)"),
    ],
)
@pytest.mark.slow
def test_log_info_matches_what_ingest_counts(run_cli, tmp_path, where, fmt, source):
    path = {
        "golden": lambda: GOLDEN_S1,
        "ros1": lambda: shared_path("external", "bags", "ros1", "rosbagjs-example-lz4.bag"),
        "ros2-mcap": lambda: shared_path("external", "bags", "ros2", "rosbag2-talker-mcap"),
        "ros2-sqlite": lambda: shared_path("external", "bags", "ros2", "rosbags-rs-test_bag_sqlite3"),
        "no-summary": lambda: _no_summary_copy(tmp_path / "nosummary.mcap"),
    }[where]()
    code, docs, err = _info(run_cli, path)
    assert code == 0, err
    (doc,) = docs
    assert doc["format"] == fmt and doc["source"] == source
    code, out, err = run_cli("analyze", path, "--db", tmp_path / "x.duckdb", "--json")
    assert code == 0, err
    ingested = json.loads(out)["run"]
    by_topic: dict[str, int] = {}
    for t in doc["topics"]:
        by_topic[t["topic"]] = by_topic.get(t["topic"], 0) + t["count"]
    assert {k: v for k, v in by_topic.items() if v} == {
        k: v for k, v in ingested["topic_counts"].items() if v
    }
    assert doc["messages"] == ingested["message_count"]
    assert doc["start_ns"] == ingested["start_ns"] and doc["end_ns"] == ingested["end_ns"]
    assert all(t["rate_hz"] is None or t["rate_hz"] >= 0 for t in doc["topics"])


def test_log_info_names_a_bad_file_and_still_shows_the_others(run_cli, tmp_path):
    junk = tmp_path / "notes.mcap"
    junk.write_text("hello")
    code, docs, err = _info(run_cli, junk, GOLDEN_S1)
    assert code == 2
    assert "notes.mcap: not a log" in err and len(err.strip().splitlines()) == 1
    assert [d["path"] for d in docs] == [str(GOLDEN_S1)]
    assert docs[0]["metadata"]["dock"]["scenario"] == "s1"


def test_log_info_prints_a_table(run_cli):
    code, out, err = run_cli("log", "info", GOLDEN_S1)
    assert code == 0, err
    assert "1971 messages, 96.0 s" in out.splitlines()[0]  # the header is one line, whatever the width
    assert "/navigation/pose" in out and "metadata dock: tool=dock study" in out


@pytest.mark.slow
def test_suggest_topics_drafts_a_topic_map_that_analyze_accepts(run_cli, tmp_path):
    bag = shared_path("external", "bags", "ros1", "robot_localization-test1.bag")
    code, out, err = run_cli("analyze", bag, "--suggest-topics")
    assert code == 0, err
    assert 'north = { topic = "/husky_velocity_controller/odom", field = "pose.pose.position.x"' in out
    assert "/fix  sensor_msgs/NavSatFix" in out  # listed: an Odometry pose comes first
    draft = tmp_path / "draft.toml"
    draft.write_text(out)
    code, out, err = run_cli("analyze", bag, "--db", tmp_path / "s.duckdb", "--topic-map", draft, "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert {"north", "east", "heading", "u", "v", "r"} <= set(doc["signals"]["found"])


def test_a_navsatfix_position_is_converted_to_ned_at_the_map_origin(tmp_path):
    import numpy as np
    import pymap3d

    from analytics.ingest import connect, ingest, run_sql
    from analytics.topicmap import SignalSpec, load_series, suggest_topic_map

    draft = suggest_topic_map([("/fix", "sensor_msgs/msg/NavSatFix"), ("/imu/data", "sensor_msgs/msg/Imu")])
    assert 'north = { topic = "/fix", field = "latitude", transform = "geodetic_north"' in draft
    assert 'heading = { topic = "/imu/data", field = "orientation", transform = "quaternion_yaw"' in draft
    bag = shared_path("external", "bags", "ros1", "robot_localization-test1.bag")
    con = connect(tmp_path / "g.duckdb")
    run_id = ingest(con, bag).run_id
    origin = (40.0, -83.0)  # any geodetic origin: the map's
    north, why = load_series(
        con, run_id, SignalSpec("/fix", "latitude", "m", "geodetic_north"), origin=origin
    )
    east, _ = load_series(con, run_id, SignalSpec("/fix", "latitude", "m", "geodetic_east"), origin=origin)
    assert north is not None, why
    lat, lon = run_sql(con, "SELECT latitude, longitude FROM t_fix ORDER BY arrival LIMIT 1")[0]
    con.close()
    n, e, _ = pymap3d.geodetic2ned(lat, lon, 0.0, *origin, 0.0)
    assert np.isclose(north.values[0], n, atol=1e-6) and np.isclose(east.values[0], e, atol=1e-6)


def test_verify_finds_a_damaged_chunk_that_the_summary_hides(run_cli, tmp_path):
    from planner_service import REPO_ROOT

    good = REPO_ROOT / "tests" / "golden" / "s1-ocp.mcap"
    data = bytearray(good.read_bytes())
    data[len(data) // 2] ^= 0xFF  # inside a chunk: the summary at the end is intact
    bad = tmp_path / "flipped.mcap"
    bad.write_bytes(bytes(data))
    assert run_cli("log", "info", str(bad))[0] == 0  # the summary alone looks whole
    code, out, err = run_cli("log", "info", str(bad), "--verify")
    assert code == 2 and "--verify" in err and "CRC" in err and len(err.strip().splitlines()) == 1
    code, out, err = run_cli("log", "info", str(good), "--verify", "--json")
    assert code == 0 and json.loads(out)[0]["verified"] == {"ok": True, "messages_read": 1971, "problem": ""}
