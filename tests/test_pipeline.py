"""The pipelines as libraries, without a CLI: analytics.pipeline (a log in, metrics out) and
dock.pipeline (plan a scenario, fly it, write its log), with real IPOPT solves, real MCAP files and
real DuckDB databases."""

from __future__ import annotations

from pathlib import Path

import pytest

from analytics.pipeline import AnalyzeOptions, analyze_log, harbour_for_frame, record_analysis_views
from helpers import META, synthetic_log
from planner_service import SCENARIOS_DIR
from sim.errors import InputError
from sim.logwriter import write_mcap
from sim.provenance import LIBRARIES, sha256_file


def test_analyze_log_stores_the_run_with_its_metrics(tmp_path):
    log = tmp_path / "a.mcap"
    write_mcap(log, synthetic_log(), META)
    db = tmp_path / "a.duckdb"
    result = analyze_log(log, db, AnalyzeOptions(method="unit"))
    assert result.ingest.new and result.harbour is not None  # frame piren: the bundled map
    m = result.analysis.metrics
    assert m["IAE"] == pytest.approx(60.0 * 1.5 / 3.0, rel=1e-6)  # 1.5 m off for 60 s (closed form)
    assert m["DNO_min_m"] is not None
    doc = result.to_json()
    assert doc["run"]["method"] == "unit" and doc["run"]["db"] == str(db)
    again = analyze_log(log, db)
    assert not again.ingest.new and again.analysis.metrics["IAE"] == m["IAE"]


GOLDEN = Path(__file__).parent / "golden"


@pytest.mark.parametrize(
    "log, exclude",
    [
        ("s1-ocp.mcap", ()),
        ("s1-mpc.mcap", ()),
        ("s1-trf.mcap", ()),
        # no body velocity (berthing speeds from the poses, no C), no reference (no IAE): the
        # missing-signal paths load and release differently
        ("s1-app.mcap", ("/navigation/twist_body", "/guidance/reference/*")),
        ("s1-ocp.mcap", ("/actuators/actuator_2/*", "/guidance/waypoint")),
    ],
)
def test_end_values_only_are_the_same_analysis_as_with_every_series_kept(tmp_path, log, exclude):
    """`analyze` without figures keeps only the end values (each signal loaded when a metric needs
    it, then released): every metric, reason, note, contact and source must be what the full
    analysis gives."""
    from analytics.ingest import TopicFilter

    topics = TopicFilter(exclude=exclude)
    full = analyze_log(GOLDEN / log, tmp_path / "full.duckdb", AnalyzeOptions(topics=topics))
    lean = analyze_log(
        GOLDEN / log, tmp_path / "lean.duckdb", AnalyzeOptions(topics=topics, keep_series=False)
    )
    assert {"north", "IAE", "clearance_m"} <= set(full.analysis.series) or exclude
    assert lean.analysis.series == {}
    a, b = full.to_json(), lean.to_json()
    for doc in (a, b):
        doc["run"].pop("db")
        doc["run"].pop("run_uuid")  # each database gives its run its own id, as it gives its own file
    assert b == a
    if exclude:
        assert b["metrics"]["DNO_min_m"] is not None and set(b["unavailable"]) & {"IAE", "E_mech", "C"}


def test_a_log_in_another_frame_gets_no_map_and_says_why(tmp_path):
    log = tmp_path / "b.mcap"
    write_mcap(log, synthetic_log(), {"dock": {**META["dock"], "frame": "elsewhere"}})
    result = analyze_log(log, tmp_path / "b.duckdb")
    assert result.harbour is None
    assert "frame 'elsewhere'" in result.analysis.unavailable["DNO_min_m"]
    assert harbour_for_frame("elsewhere")[0] is None and harbour_for_frame("piren")[0] is not None


def test_bad_options_are_input_errors_before_anything_is_stored(tmp_path):
    with pytest.raises(InputError, match="nominal_voltage"):
        analyze_log(tmp_path / "none.mcap", tmp_path / "c.duckdb", AnalyzeOptions(nominal_voltage=-1.0))
    assert not (tmp_path / "c.duckdb").exists()


def test_views_of_an_analysis_are_written_without_reading_the_log_again(tmp_path):
    log = tmp_path / "v.mcap"
    write_mcap(log, synthetic_log(), META)
    result = analyze_log(log, tmp_path / "v.duckdb")
    log.unlink()  # the views come from the analysis
    written = record_analysis_views(result, rrd=tmp_path / "v.rrd")
    assert (tmp_path / "v.rrd").stat().st_size > 0 and "map/vessel" in written.entities


@pytest.mark.slow
def test_plan_fly_and_analyze_s1_through_the_libraries(tmp_path):
    """The main job as `dock demo` does it, call by call; the log carries one provenance record."""
    from dock.pipeline import fly_trajectory_file, plan_scenario, write_log
    from planner_service.trajectory import write_trajectory
    from sim.loop import SimConfig

    planned = plan_scenario(SCENARIOS_DIR / "s1.toml")
    assert planned.result.ok, planned.result.reason
    assert planned.trajectory.provenance.scenario_sha256 == sha256_file(SCENARIOS_DIR / "s1.toml")
    assert set(planned.trajectory.provenance.library_versions) == set(LIBRARIES)
    traj = tmp_path / "s1.traj.json"
    write_trajectory(planned.trajectory, traj)
    flight, record = fly_trajectory_file(traj, SimConfig(seed=3, log_hz=2.0))
    write_log(flight, tmp_path / "s1.mcap", record, mode="ocp-tp")
    assert flight.messages > 0 and not flight.problems
    assert record["trajectory_sha256"] == sha256_file(traj) and record["seed"] == "3"
    assert {f"version_{lib}" for lib in LIBRARIES} <= set(record)
    result = analyze_log(tmp_path / "s1.mcap", tmp_path / "s1.duckdb")
    stored = result.ingest.metadata["dock"]
    assert stored["trajectory_sha256"] == record["trajectory_sha256"] and stored["tool"] == "dock simulate"
    assert result.analysis.metrics["contacts"] == 0
    assert result.analysis.metrics["E_elec_kJ"] > 0


def test_an_unsafe_trajectory_file_is_refused_before_flying(tmp_path, s1_traj_file):
    import json

    from dock.pipeline import fly_trajectory_file
    from sim.loop import SimConfig

    doc = json.loads(s1_traj_file.read_text())
    doc["states"][len(doc["states"]) // 2]["east"] = (
        doc["states"][len(doc["states"]) // 2].get("east", 0.0) + 40.0
    )
    bad = tmp_path / "bad.traj.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(InputError, match="refused"):
        fly_trajectory_file(bad, SimConfig())
