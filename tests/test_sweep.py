"""`dock sweep` on a real Dask LocalCluster (worker processes on 127.0.0.1), real plans, real
closed-loop runs, a real DuckDB file of results."""

from __future__ import annotations

import json
import os
import shlex
import signal

import pytest

from analytics.ingest import connect, run_sql
from dock.sweep import METRICS, SweepGrid, reproduce_command, run_sweep

pytestmark = pytest.mark.slow  # each test starts a Dask cluster and flies several runs

SMALL = SweepGrid(scenarios=("s1",), wind_mps=(0.0, 4.0), wind_from_deg=(90.0,), seeds=2)


def _rows(out):
    con = connect(out / "sweep.duckdb", read_only=True)
    try:
        cols = [
            r[0]
            for r in run_sql(
                con, "SELECT column_name FROM information_schema.columns WHERE table_name = 'sweep_runs'"
            )
        ]
        return [dict(zip(cols, r)) for r in run_sql(con, "SELECT * FROM sweep_runs ORDER BY key")]
    finally:
        con.close()


@pytest.fixture(scope="module")
def small_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    return out, run_sweep(SMALL, out, workers=2, logs="all")


def test_a_small_sweep_gives_one_row_with_metrics_per_run(small_sweep):
    out, result = small_sweep
    assert (result.total, result.new, result.failed) == (4, 4, 0)
    rows = _rows(out)
    assert len(rows) == 4 and {r["status"] for r in rows} == {"ok"}
    assert {(r["wind_mps"], r["seed"]) for r in rows} == {(0.0, 0), (0.0, 1), (4.0, 0), (4.0, 1)}
    for r in rows:
        assert r["E_elec_kJ"] > 0 and r["IAE"] > 0 and r["contacts"] == 0 and r["clearance_min_m"] > 0
    calm = [r["E_elec_kJ"] for r in rows if r["wind_mps"] == 0.0]
    windy = [r["E_elec_kJ"] for r in rows if r["wind_mps"] == 4.0]
    assert min(windy) > max(calm)  # holding the plan against 4 m/s costs energy
    assert len(list((out / "plans").glob("*.traj.json"))) == 1  # one plan, shared by the four runs
    assert (out / "sweep_runs.parquet").stat().st_size > 0
    report = (out / "report.md").read_text()
    assert "| s1 | ocp | 4 | 90 | 2 | 0.00 |" in report and "dock simulate " in report


def test_running_the_same_sweep_again_does_nothing_new(small_sweep):
    out, _ = small_sweep
    again = run_sweep(SMALL, out, workers=1)
    assert (again.total, again.new) == (4, 0)
    assert len(_rows(out)) == 4


def test_metrics_in_the_task_equal_those_of_the_log_and_the_report_command_reproduces_the_run(
    small_sweep, run_cli, tmp_path
):
    """The task's metrics (computed from the run in memory) are those `analyze` gets from the run's
    log, and the `dock simulate` command of the report flies the same run again."""
    from pathlib import Path

    from analytics.analyze import Window
    from analytics.pipeline import AnalyzeOptions, analyze_log

    options = AnalyzeOptions(window=Window(start=0.0, end_at_arrival=True))  # the sweep's IAE window
    out, _ = small_sweep
    row = next(r for r in _rows(out) if r["wind_mps"] == 4.0 and r["seed"] == 1)
    logged = analyze_log(Path(row["log"]), tmp_path / "a.duckdb", options).analysis.metrics
    again = tmp_path / "again.mcap"
    args = shlex.split(reproduce_command(row))[1:]  # drop "dock"
    args[args.index("-o") + 1] = str(again)
    code, _, err = run_cli(*args)
    assert code == 0, err
    flown = analyze_log(again, tmp_path / "b.duckdb", options).analysis.metrics
    for k in METRICS:
        if row[k] is None:
            assert logged[k] is None and flown[k] is None, k
        else:
            assert logged[k] == pytest.approx(row[k], rel=1e-9, abs=1e-12), k
            assert flown[k] == pytest.approx(row[k], rel=1e-9, abs=1e-12), k


def test_a_failing_task_is_recorded_with_its_error_and_the_others_finish(tmp_path):
    result = run_sweep(SMALL, tmp_path, workers=2, fail_every=2)
    rows = _rows(tmp_path)
    failed = [r for r in rows if r["status"] == "failed"]
    assert len(rows) == 4 and len(failed) == 2 == result.failed
    assert all("forced failure" in r["error"] for r in failed)
    assert all(r["E_elec_kJ"] is not None for r in rows if r["status"] == "ok")


def test_a_worker_killed_mid_sweep_loses_no_task(tmp_path):
    grid = SweepGrid(scenarios=("s1",), wind_mps=(0.0, 3.0, 6.0), wind_from_deg=(45.0,), seeds=2)
    pids, killed = {}, []

    def remember(client):
        pids.update(client.run(os.getpid))

    def kill_one(n, total):
        if n == 1 and not killed:  # one result is in: the others are running or queued
            pid = next(iter(pids.values()))
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    result = run_sweep(grid, tmp_path, workers=2, on_client=remember, progress=kill_one)
    assert killed
    rows = _rows(tmp_path)
    assert result.total == len(rows) == 6
    assert {r["status"] for r in rows} == {"ok"}


@pytest.mark.parametrize(
    "args, message",
    [
        (["--wind", ""], "--wind ''"),
        (["--wind", "0,-4"], "--wind -4"),
        (["--scenarios", "s9"], "unknown scenario 's9'"),
        (["--methods", "ocp,magic"], "unknown method 'magic'"),
        (["--seeds", "0"], "--seeds 0"),
        (["--scheduler", "tcp://127.0.0.1:9"], "--scheduler tcp://127.0.0.1:9: no Dask scheduler answered"),
    ],
)
def test_bad_sweep_input_is_exit_2_with_one_line(run_cli, tmp_path, args, message):
    code, _, err = run_cli("sweep", "--out", tmp_path / "sw", *args)
    assert code == 2, err
    assert message in err and len(err.strip().splitlines()) == 1


def test_a_folder_with_another_sweep_is_refused_unless_resume(run_cli, tmp_path):
    out = tmp_path / "sw"
    assert run_cli("sweep", "--out", out, "--seeds", "1", "--workers", "1", "--json")[0] == 0
    code, _, err = run_cli("sweep", "--out", out, "--seeds", "2", "--workers", "1")
    assert code == 2 and "holds the results of another sweep" in err
    code, stdout, err = run_cli("sweep", "--out", out, "--seeds", "2", "--workers", "1", "--resume", "--json")
    assert code == 0, err
    assert json.loads(stdout)["new"] == 1  # seed 0 was there: only seed 1 is new


def test_a_garbage_plan_in_the_cache_is_planned_again_and_failed_runs_retried_on_request(tmp_path, run_cli):
    """Cached plans are checked (their sha256, written beside them) before reuse; --retry-failed
    runs the failed runs again; a sweep whose runs all failed exits 3."""
    grid = SweepGrid(scenarios=("s1",), seeds=1)
    first = run_sweep(grid, tmp_path, workers=1, fail_every=1)  # its only run fails
    assert first.failed == 1
    (plan,) = sorted((tmp_path / "plans").glob("*.traj.json"))
    plan.write_text("garbage")  # damaged since
    again = run_sweep(grid, tmp_path, workers=1)
    assert again.new == 0 and again.failed == 1  # failed runs stay failed without --retry-failed
    retried = run_sweep(grid, tmp_path, workers=1, retry_failed=True)
    assert retried.new == 1 and retried.failed == 0
    assert plan.read_text() != "garbage"  # planned again, not reused
    code, out, err = run_cli("sweep", "--scenarios", "s1", "--seeds", "1", "--out", str(tmp_path / "all-fail"),
                             "--workers", "1", "--fail-every", "1")  # fmt: skip
    assert code == 3 and "every run failed" in err


def test_a_scheduler_that_never_answers_is_exit_2_within_its_timeout(run_cli, tmp_path):
    import socket

    silent = socket.socket()
    silent.bind(("127.0.0.1", 0))
    silent.listen(1)  # accepts (the kernel completes the handshake) and never answers
    try:
        code, out, err = run_cli(
            "sweep", "--scheduler", f"tcp://127.0.0.1:{silent.getsockname()[1]}", "--out", str(tmp_path / "s")
        )
        # without the wall-clock bound this call hung as long as the peer held the connection
        assert code == 2 and "no Dask scheduler answered" in err and len(err.strip().splitlines()) == 1
    finally:
        silent.close()
