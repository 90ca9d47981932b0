"""Ingestion (analytics/ingest.py) at the library level: real MCAP files written by the project's
writer, ingested into real DuckDB files, read back with SQL."""

from __future__ import annotations

import numpy as np

from analytics.ingest import TimeOrder, TopicFilter, connect, ingest, make_flattener, run_sql, time_anomalies
from helpers import META, synthetic_log
from sim.logwriter import topics, write_mcap


def test_the_flattener_names_nested_fields_and_keeps_arrays_and_lists():
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)  # any ROS 2 message, not only the simulator's
    Pose = store.types["geometry_msgs/msg/PoseStamped"]
    Header, Time = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]
    Point, Quat = store.types["geometry_msgs/msg/Point"], store.types["geometry_msgs/msg/Quaternion"]
    P = store.types["geometry_msgs/msg/Pose"]
    msg = Pose(Header(Time(3, 4), "piren"), P(Point(1.0, 2.0, 0.0), Quat(0.0, 0.0, 0.0, 1.0)))
    names, flatten = make_flattener(msg)
    assert names[:3] == ["header.stamp.sec", "header.stamp.nanosec", "header.frame_id"]
    assert dict(zip(names, flatten(msg)))["pose.position.y"] == 2.0
    Path_ = store.types["nav_msgs/msg/Path"]
    path = Path_(Header(Time(0, 0), "piren"), [msg, msg])
    names, flatten = make_flattener(path)
    assert names == ["header.stamp.sec", "header.stamp.nanosec", "header.frame_id", "poses"]
    assert flatten(path)[3].startswith("[{")  # a list of messages is one JSON text
    empty = store.types["std_msgs/msg/Empty"]()  # rosbags gives it one placeholder field
    names, flatten = make_flattener(empty)
    assert len(flatten(empty)) == len(names) == 1


def test_a_log_is_stored_once_with_every_message(tmp_path):
    log = tmp_path / "run.mcap"
    written = write_mcap(log, synthetic_log(), META)
    db = tmp_path / "t.duckdb"
    con = connect(db)
    try:
        first = ingest(con, log, labels={"scenario": "unit", "method": "test"})
        again = ingest(con, log)
        assert first.new and not again.new and again.run_id == first.run_id
        assert first.message_count == written == sum(first.topic_counts.values())
        assert set(first.topic_counts) >= set(topics(2)) - {"/dock/provenance"}
        ((scenario, method, count),) = run_sql(con, "SELECT scenario, method, message_count FROM runs")
        assert (scenario, method, count) == ("unit", "test", written)
        table = run_sql(con, "SELECT table_name FROM topics WHERE topic = '/navigation/pose'")[0][0]
        north = [r[0] for r in run_sql(con, f'SELECT "pose.position.x" FROM "{table}" ORDER BY log_time_ns')]
        np.testing.assert_allclose(north, synthetic_log().state[0], atol=1e-9)
    finally:
        con.close()


def test_a_topic_filter_keeps_what_it_names(tmp_path):
    log = tmp_path / "run.mcap"
    write_mcap(log, synthetic_log(), META)
    con = connect(tmp_path / "f.duckdb")
    try:
        res = ingest(con, log, topics=TopicFilter(include=("/navigation/*",)))
        stored = {r[0] for r in run_sql(con, "SELECT topic FROM topics WHERE table_name <> ''")}
        assert stored == {"/navigation/pose", "/navigation/twist_body"}
        assert res.skipped_topics["/guidance/reference/pose"] == "not selected by --include-topic"
    finally:
        con.close()


def test_time_anomalies_counts_steps_back_and_repeats():
    assert time_anomalies(np.array([1, 2, 3], dtype=np.int64)) is None
    a = time_anomalies(np.array([0, 10, 5, 10, 20], dtype=np.int64) * 1_000_000_000)
    assert a == {"backwards": 1, "duplicates": 1, "max_step_back_s": 5.0}


def test_time_order_counted_batch_by_batch_equals_the_whole_log():
    """Ingest counts the anomalies one batch at a time; the verdict must not depend on where the
    batches split (a step back or a repeat across a boundary counts the same)."""
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.integers(-3, 6, 500)).astype(np.int64) * 1_000_000
    whole = time_anomalies(t)
    assert whole is not None and whole["backwards"] > 10 and whole["duplicates"] > 10
    for _ in range(20):
        cuts = np.sort(rng.choice(np.arange(1, len(t)), size=int(rng.integers(1, 30)), replace=False))
        order = TimeOrder()
        for part in np.split(t, cuts):
            order.add(part)
        assert order.anomalies() == whole


def test_databases_are_written_in_a_format_duckdb_1_reads_and_a_refusal_names_the_versions(tmp_path, run_cli):
    """New files carry DuckDB 1.0's storage format (version 64, readable by every DuckDB >= 1.0,
    not only 2.x); a file this DuckDB cannot open exits 2 naming both versions."""
    import duckdb

    from analytics.ingest import connect

    db = tmp_path / "new.duckdb"
    connect(db).close()
    head = db.read_bytes()[:20]
    assert head[8:12] == b"DUCK" and int.from_bytes(head[12:20], "little") == 64
    tags = duckdb.connect(str(db)).execute("SELECT tags FROM duckdb_databases() WHERE database_name = 'new'")
    assert tags.fetchall()[0][0]["storage_version"].startswith("v1.0.0")
    damaged = bytearray(db.read_bytes())
    damaged[12:20] = (5000).to_bytes(8, "little")  # a header this DuckDB cannot take
    (tmp_path / "bad.duckdb").write_bytes(bytes(damaged))
    code, out, err = run_cli("compare", "--db", str(tmp_path / "bad.duckdb"))
    assert code == 2 and f"with DuckDB {duckdb.__version__}" in err and "storage version 5000" in err, err
