"""Analytics on hand-built logs whose metrics are known in closed form, in every container format,
and on the real logs in tests/data (copied from the project's external material, with licences)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from analytics.ingest import connect, run_sql
from conftest import shared_path
from helpers import HZ, META, WRITERS, T, synthetic_log
from sim.logwriter import topics, write_mcap


def analyze_json(run_cli, log_path, db, *extra):
    code, out, err = run_cli("analyze", log_path, "--db", db, "--json", *extra)
    assert code == 0, err
    return json.loads(out)


@pytest.mark.parametrize("fmt", list(WRITERS))
def test_closed_form_metrics(run_cli, tmp_path, fmt):
    log = synthetic_log()
    path = WRITERS[fmt](tmp_path / "golden", log, META)
    doc = analyze_json(run_cli, path, tmp_path / "g.duckdb", "--nominal-voltage", "24")
    m = doc["metrics"]
    assert m["E_elec_kJ"] == pytest.approx(24.0 * 10.0 * T / 1000.0, rel=1e-9)  # V I T
    assert m["IAE"] == pytest.approx(0.5 * T, rel=1e-9)  # 1.5 m / 3 m for T seconds
    assert m["IAEW"] == pytest.approx(m["IAE"] * m["E_elec_kJ"], rel=1e-9)
    assert m["C"] == pytest.approx(0.02 / 1.1 * T, rel=1e-6)  # |u_dot| / 1.1 for T seconds
    assert m["E_mech"] == pytest.approx(2 * 0.3**3 * T, rel=1e-9)
    assert m["AWT"] == pytest.approx(0.0, abs=1e-9)
    assert m["DNO_min_m"] > 0 and m["clearance_min_m"] > 0
    assert doc["run"]["scenario"] == "golden" and doc["run"]["method"] == "closed-form"
    assert all(f["replaced"] == 0 for f in doc["filter"].values())


@pytest.mark.slow
def test_the_three_formats_give_identical_metrics(run_cli, tmp_path):
    log = synthetic_log(rpm_rate=5.0)
    log.voltage[0, 100:110] = np.nan
    log.current[1, 50] = 500.0
    results = []
    for fmt, writer in WRITERS.items():
        path = writer(tmp_path / f"same-{fmt}", log, META)
        results.append(analyze_json(run_cli, path, tmp_path / "same.duckdb")["metrics"])
    assert results[0] == results[1] == results[2]
    assert results[0]["AWT"] == pytest.approx(2 * 5.0 / 650.0 * T, rel=1e-6)  # d(rpm)/dt = 5 rpm/s


def test_wild_points_and_nans_are_filtered_and_counted(run_cli, tmp_path):
    log = synthetic_log()
    log.voltage[0, [10, 20, 30]] = [0.0, 48.0, np.nan]  # 3 bad voltages
    log.current[0, [40, 41]] = [np.nan, 300.0]  # 2 bad currents
    log.current[1, 60] = -250.0  # 1 bad current on thruster 2
    path = write_mcap(tmp_path / "wild.mcap", log, META) and tmp_path / "wild.mcap"
    doc = analyze_json(run_cli, path, tmp_path / "w.duckdb")
    f = doc["filter"]
    assert (
        f["voltage_1"]["replaced"],
        f["current_1"]["replaced"],
        f["voltage_2"]["replaced"],
        f["current_2"]["replaced"],
    ) == (3, 2, 0, 1)
    # the replaced samples sit between constant neighbours: E_elec is exactly that of the clean run
    assert doc["metrics"]["E_elec_kJ"] == pytest.approx(24.0 * 10.0 * T / 1000.0, rel=1e-9)


def test_a_nan_voltage_channel_needs_a_nominal_voltage(run_cli, tmp_path):
    log = synthetic_log()
    log.voltage[1, :] = np.nan  # like a real motor_voltage that is NaN for a whole run
    path = write_mcap(tmp_path / "nan.mcap", log, META) and tmp_path / "nan.mcap"
    doc = analyze_json(run_cli, path, tmp_path / "n.duckdb")
    assert doc["metrics"]["E_elec_kJ"] is None and doc["metrics"]["IAEW"] is None
    assert (
        "voltage_2" in doc["unavailable"]["E_elec_kJ"]
        and "--nominal-voltage" in doc["unavailable"]["E_elec_kJ"]
    )
    assert doc["metrics"]["IAE"] == pytest.approx(0.5 * T)  # the others are still computed
    doc = analyze_json(run_cli, path, tmp_path / "n.duckdb", "--nominal-voltage", "24")
    assert doc["metrics"]["E_elec_kJ"] == pytest.approx(24.0 * 10.0 * T / 1000.0)
    assert any("assumed" in n for n in doc["notes"])


def test_missing_signals_are_listed_and_their_metrics_unavailable(run_cli, tmp_path, monkeypatch):
    import sim.logwriter as lw

    keep = {tp: mt for tp, mt in lw.topics(2).items() if "motor_state" not in tp}
    monkeypatch.setattr(lw, "topics", lambda n, **_: keep)
    original = lw.encoded_messages
    monkeypatch.setattr(
        lw, "encoded_messages", lambda *a, **k: [m for m in original(*a, **k) if "motor_state" not in m[1]]
    )
    path = tmp_path / "partial.mcap"
    lw.write_mcap(path, synthetic_log(), META)
    doc = analyze_json(run_cli, path, tmp_path / "p.duckdb")
    for metric in ("E_elec_kJ", "E_mech", "AWT", "IAEW"):
        assert doc["metrics"][metric] is None and doc["unavailable"][metric]
    assert doc["metrics"]["IAE"] == pytest.approx(0.5 * T)
    assert "voltage_1" in doc["signals"]["missing"] and "speed_2" in doc["signals"]["missing"]


def test_same_file_twice_is_ingested_once(run_cli, tmp_path):
    path = write_mcap(tmp_path / "once.mcap", synthetic_log(), META) and tmp_path / "once.mcap"
    db = tmp_path / "once.duckdb"
    first = analyze_json(run_cli, path, db)
    second = analyze_json(run_cli, path, db)
    assert first["run"]["new"] and not second["run"]["new"]
    assert first["run"]["run_id"] == second["run"]["run_id"]
    con = connect(db, read_only=True)
    assert run_sql(con, "SELECT count(*) FROM runs")[0][0] == 1
    assert run_sql(con, "SELECT count(*) FROM t_navigation_pose")[0][0] == int(T * HZ) + 1
    con.close()


def test_a_failed_ingest_leaves_the_database_unchanged(tmp_path, monkeypatch):
    import analytics.ingest as ing

    path = write_mcap(tmp_path / "fail.mcap", synthetic_log(), META) and tmp_path / "fail.mcap"
    db = tmp_path / "fail.duckdb"
    calls = {"n": 0}
    original = ing._append

    def flaky(con, table, data):
        calls["n"] += 1
        if calls["n"] == 4:
            raise RuntimeError("disk full")
        original(con, table, data)

    monkeypatch.setattr(ing, "_append", flaky)
    con = ing.connect(db)
    with pytest.raises(RuntimeError):
        ing.ingest(con, path)
    assert run_sql(con, "SELECT count(*) FROM runs")[0][0] == 0
    assert run_sql(con, "SELECT count(*) FROM topics")[0][0] == 0
    assert (
        run_sql(con, "SELECT count(*) FROM information_schema.tables WHERE starts_with(table_name, 't_')")[0][
            0
        ]
        == 0
    )
    con.close()


@pytest.mark.slow
def test_parquet_export_and_compare(run_cli, tmp_path):
    db = tmp_path / "c.duckdb"
    a = write_mcap(tmp_path / "a.mcap", synthetic_log(offset_m=1.5), META) and tmp_path / "a.mcap"
    b = write_mcap(tmp_path / "b.mcap", synthetic_log(offset_m=0.3), META) and tmp_path / "b.mcap"
    doc_a = analyze_json(run_cli, a, db, "--method", "wide", "--export-parquet", tmp_path / "pq")
    analyze_json(run_cli, b, db, "--method", "tight")
    files = sorted((tmp_path / "pq").glob("*/run_uuid=*/data.parquet"))
    assert len(files) == len(topics(2))
    con = connect(tmp_path / "x.duckdb")
    n = run_sql(
        con,
        "SELECT count(*) FROM read_parquet(?)",
        [
            (
                tmp_path / "pq" / "navigation_pose" / f"run_uuid={doc_a['run']['run_uuid']}" / "data.parquet"
            ).as_posix()
        ],
    )
    assert n[0][0] == int(T * HZ) + 1
    con.close()
    code, out, err = run_cli("compare", "--db", db, "--json")
    assert code == 0, err
    runs = {r["method"]: r["metrics"] for r in json.loads(out)["runs"]}
    assert runs["tight"]["IAE"] < runs["wide"]["IAE"]
    code, out, err = run_cli("compare", "--db", db, "--scenario", "golden")
    assert code == 0 and "tight" in out and "*" in out


# --- real logs written by other software -----------------------------------------------------------

EXTERNAL = [
    (("ros2", "rosbag2-talker-mcap"), {"/topic": 10, "/rosout": 10, "/parameter_events": 0}),
    (("ros2", "rosbag2-talker-mcap", "talker.mcap"), {"/topic": 10, "/rosout": 10, "/parameter_events": 0}),
    (
        ("ros1", "robot_localization-test1.bag"),
        {"/fix": 989, "/husky_velocity_controller/odom": 3952, "/imu/data": 11865},
    ),
    (("ros1", "rosbagjs-example-lz4.bag"), None),
    (("ros2", "rosbags-rs-test_bag_sqlite3"), None),
]


@pytest.mark.parametrize("parts, counts", EXTERNAL, ids=lambda x: "/".join(x) if isinstance(x, tuple) else "")
@pytest.mark.slow
def test_external_logs_ingest_with_their_message_counts(run_cli, tmp_path, parts, counts):
    path = shared_path("external", "bags", *parts)
    doc = analyze_json(run_cli, path, tmp_path / "ext.duckdb")
    got = doc["run"]["topic_counts"]
    if counts is not None:
        assert got == counts
    elif parts[-1] == "rosbagjs-example-lz4.bag":
        assert len(got) == 9 and sum(got.values()) == 8647
    else:
        assert len(got) == 94 and all(n == 2 for n in got.values())
    assert doc["metrics"]["IAE"] is None and doc["unavailable"]["IAE"]  # not a vessel log: said so


def test_directory_with_a_misleading_metadata_yaml(run_cli, tmp_path):
    """The talker case: metadata.yaml QoS differs from the storage's; the storage is what counts."""
    src = shared_path("external", "bags", "ros2", "rosbag2-talker-mcap")
    dst = tmp_path / "talker"
    shutil.copytree(src, dst)
    (dst / "talker.mcap").rename(dst / "storage.bin")  # and the extension means nothing either
    doc = analyze_json(run_cli, dst, tmp_path / "t.duckdb")
    assert sum(doc["run"]["topic_counts"].values()) == 20
