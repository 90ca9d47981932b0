"""Tables out: Parquet exports partitioned by run accumulate in one folder; `dock compare --csv`
(issue 16 item 3)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import duckdb
import pytest

GOLDEN = Path(__file__).parent / "golden"


@pytest.mark.slow
def test_two_runs_export_to_one_folder_without_overwriting(run_cli, tmp_path):
    db, pq = tmp_path / "t.duckdb", tmp_path / "pq"
    counts = {}
    for name in ("s1-ocp", "s1-trf"):
        code, out, err = run_cli(
            "analyze", GOLDEN / f"{name}.mcap", "--db", db, "--json", "--export-parquet", pq
        )
        assert code == 0, err
        doc = json.loads(out)
        counts[doc["run"]["run_uuid"]] = doc["run"]["topic_counts"]["/navigation/pose"]
    con = duckdb.connect()
    rows = con.execute(
        "SELECT run_uuid, count(*) FROM read_parquet(?, hive_partitioning = true) GROUP BY run_uuid",
        [str(pq / "navigation_pose" / "*" / "*.parquet")],
    ).fetchall()
    assert dict(rows) == counts and len(counts) == 2


@pytest.mark.slow
def test_compare_writes_a_csv_with_one_row_per_run(run_cli, tmp_path):
    db = tmp_path / "c.duckdb"
    for name in ("s1-ocp", "s1-trf"):
        assert run_cli("analyze", GOLDEN / f"{name}.mcap", "--db", db)[0] == 0
    out_csv = tmp_path / "runs.csv"
    code, out, err = run_cli("compare", "--db", db, "--csv", out_csv, "--json")
    assert code == 0, err
    runs = json.loads(out)["runs"]
    with open(out_csv, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["run_id"]) for r in rows] == [r["run_id"] for r in runs]
    for row, run in zip(rows, runs):
        assert float(row["IAE_s"]) == run["metrics"]["IAE"] and row["method"] == run["method"]
    code, _, err = run_cli("compare", "--db", db, "--csv", tmp_path / "missing" / "x.csv")
    assert code == 2 and "does not exist" in err


@pytest.mark.slow
def test_export_csv_writes_the_signals_the_metrics_use_per_run(run_cli, tmp_path):
    import numpy as np

    out = tmp_path / "csv"
    for name in ("s1-ocp", "s1-trf"):
        code, stdout, err = run_cli(
            "analyze", GOLDEN / f"{name}.mcap", "--db", tmp_path / "e.duckdb", "--json", "--export-csv", out
        )
        assert code == 0, err
        doc = json.loads(stdout)
        target = out / f"run_{doc['run']['run_uuid']}.csv"
        header = target.read_text().splitlines()[0].split(",")
        data = np.loadtxt(target, delimiter=",", skiprows=1)
        assert (
            header[:5] == ["t_s", "t_unix_s", "north_m", "east_m", "heading_rad"]
            and "P_elec_W" in header
            and "rpm_1" in header
        )
        iae = data[:, header.index("IAE_s")]
        assert iae[-1] == __import__("pytest").approx(
            doc["metrics"]["IAE"], rel=1e-6
        )  # the metric's own signal
    assert len(list(out.glob("run_*.csv"))) == 2
    code, _, err = run_cli(
        "analyze",
        GOLDEN / "s1-ocp.mcap",
        "--db",
        tmp_path / "f.duckdb",
        "--export-csv",
        tmp_path / "no" / "such",
    )
    assert code == 2 and "does not exist" in err


def test_two_databases_export_into_one_parquet_folder_without_losing_a_run(tmp_path):
    """Runs are partitioned by a globally unique id: two analyses into two databases (both runs
    number 1 there) keep both in one Parquet folder, and a re-export replaces only its own run."""
    import duckdb

    from analytics.pipeline import AnalyzeOptions, analyze_log
    from planner_service import REPO_ROOT

    pq = tmp_path / "pq"
    logs = [REPO_ROOT / "tests" / "golden" / f"s1-{m}.mcap" for m in ("ocp", "trf")]
    assert len(logs) == 2
    results = [
        analyze_log(log, tmp_path / f"db{k}.duckdb", AnalyzeOptions(export_parquet=pq))
        for k, log in enumerate(logs)
    ]
    assert [r.analysis.run["run_id"] for r in results] == [1, 1]
    uuids = {r.analysis.run["run_uuid"] for r in results}
    assert len(uuids) == 2
    query = "SELECT run_uuid, count(*) FROM read_parquet(?, hive_partitioning = true) GROUP BY run_uuid"
    pattern = str(pq / "navigation_pose" / "*" / "*.parquet")
    con = duckdb.connect()
    counts = dict(con.execute(query, [pattern]).fetchall())
    assert set(counts) == uuids and all(n > 0 for n in counts.values())
    again = analyze_log(logs[0], tmp_path / "db0.duckdb", AnalyzeOptions(export_parquet=pq))
    assert dict(con.execute(query, [pattern]).fetchall()) == counts  # replaced itself, kept the other
    assert again.analysis.run["run_uuid"] == results[0].analysis.run["run_uuid"]


def test_a_plan_and_the_log_of_its_flight_share_one_clock_in_tum_by_default(s1_traj_file, run_cli, tmp_path):
    """evo's rule (associate stamps within --t_max_diff, default 0.01 s) matches every plan node to a
    log pose without --t_offset: the log's clock starts at the plan's departure_unix."""
    import numpy as np

    log = tmp_path / "s1.mcap"
    assert run_cli("simulate", str(s1_traj_file), "-o", str(log))[0] == 0
    for src, name in ((s1_traj_file, "plan.tum"), (log, "track.tum")):
        code, out, err = run_cli("export", str(src), "--format", "tum", "-o", str(tmp_path / name))
        assert code == 0, err
    plan = np.loadtxt(tmp_path / "plan.tum")[:, 0]
    track = np.loadtxt(tmp_path / "track.tum")[:, 0]
    departure = json.loads(s1_traj_file.read_text())["departure_unix"]
    assert plan[0] == pytest.approx(departure) and track[0] == pytest.approx(departure, abs=1e-6)
    nearest = np.abs(track[None, :] - plan[:, None]).min(axis=1)
    assert (nearest <= 0.01).all(), nearest.max()
    code, out, err = run_cli(
        "export", str(log), "--format", "csv", "--t0", "zero", "-o", str(tmp_path / "z.csv")
    )
    assert code == 0 and (tmp_path / "z.csv").read_text().startswith("t_s,north_m,east_m,heading_deg")
    code, out, err = run_cli("export", str(log), "--format", "csv", "-o", str(tmp_path / "u.csv"))
    assert (tmp_path / "u.csv").read_text().startswith("t_unix_s,")
    code, out, err = run_cli("export", str(log), "--t0", "yesterday", "-o", str(tmp_path / "x.tum"))
    assert code == 2 and "--t0 'yesterday'" in err and not (tmp_path / "x.tum").exists()


UNITS = ("_m", "_s", "_rad", "_deg", "_mps", "_kJ", "_W", "_n", "_kj")  # docs/design.md §9 spells N and kJ lower case
UNITLESS = {"scenario", "method", "run_id", "contacts", "contacts_outside_berth", "vessel_contacts", "rules_broken"}  # labels and counts


def _has_unit(name: str) -> bool:
    import re

    return name in UNITLESS or name.endswith(UNITS) or re.fullmatch(r"rpm_\d+", name) is not None


@pytest.mark.slow
def test_every_exported_column_with_a_physical_quantity_names_its_unit(run_cli, tmp_path):
    db = tmp_path / "u.duckdb"
    code, out, err = run_cli(
        "analyze", GOLDEN / "s1-ocp.mcap", "--db", db, "--json", "--export-csv", tmp_path / "csv"
    )
    assert code == 0, err
    headers = {"analyze --export-csv": next((tmp_path / "csv").glob("run_*.csv")).read_text().splitlines()[0]}
    assert run_cli("compare", "--db", db, "--csv", tmp_path / "runs.csv")[0] == 0
    headers["dock compare --csv"] = (tmp_path / "runs.csv").read_text().splitlines()[0]
    assert run_cli("export", GOLDEN / "s1-ocp.mcap", "--format", "csv", "-o", tmp_path / "t.csv")[0] == 0
    headers["dock export --format csv"] = (tmp_path / "t.csv").read_text().splitlines()[0]
    for what, header in headers.items():
        bad = [n for n in header.split(",") if not _has_unit(n)]
        assert not bad, (what, bad)
    rows = (tmp_path / "runs.csv").read_text().splitlines()
    contacts = rows[0].split(",").index("contacts")
    assert rows[1].split(",")[contacts] == "0"  # a count, written as an integer


def test_parquet_exports_name_the_unit_of_every_field_the_topic_map_knows(tmp_path):
    import pyarrow.parquet as pq

    from analytics.pipeline import AnalyzeOptions, analyze_log

    out = tmp_path / "pq"
    analyze_log(GOLDEN / "s1-ocp.mcap", tmp_path / "p.duckdb", AnalyzeOptions(export_parquet=out))

    def names(topic_dir: str) -> list[str]:
        (f,) = (out / topic_dir).glob("*/data.parquet")
        return pq.read_schema(f).names

    assert "data_deg" in names("actuators_actuator_1_azimuth_angle")  # degrees, as the log has them
    assert {"twist.linear.x_mps", "twist.angular.z_radps"} <= set(names("navigation_twist_body"))
    assert {"north_m", "east_m", "heading_rad"} <= set(names("guidance_reference_pose"))
    assert {"motor_speed_rpm", "motor_current_A", "motor_voltage_V"} <= set(
        names("actuators_actuator_1_thruster_motor_state")
    )


def test_every_numeric_parquet_column_of_a_simulated_log_names_its_unit(tmp_path, run_cli):
    """Issue 45: the reference velocity and acceleration (north, east, heading), the twist's and the
    wrench's unused components carried no unit."""
    import pyarrow.parquet as pq

    log = Path(__file__).parent / "golden" / "s1-ocp.mcap"
    out = tmp_path / "pq"
    code, _, err = run_cli("analyze", log, "--db", tmp_path / "u.duckdb", "--export-parquet", out)
    assert code == 0, err
    unitless = ("header.stamp.", "header.frame_id", "pose.orientation.", "log_time_ns", "arrival", "publish_time_ns",
                "sequence", "data", "run_uuid")  # fmt: skip
    for f in out.glob("*/*/data.parquet"):
        schema = pq.read_schema(f)
        for field in schema:
            if field.name.startswith(unitless) or field.name == "data" or str(field.type) in ("string", "large_string"):
                continue
            assert "_" in field.name.rsplit(".", 1)[-1], (f.parent.parent.name, field.name)
    cols = pq.read_schema(next(out.glob("guidance_reference_velocity/*/data.parquet"))).names
    assert {"north_mps", "east_mps", "heading_radps"} <= set(cols)
