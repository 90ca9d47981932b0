"""The last hostile-input defects (issue 47): each ends as documented, at once, in one line."""

from __future__ import annotations

import json
import os
import shutil
import threading
from pathlib import Path

import pytest

GOLDEN = Path(__file__).parent / "golden"


def test_compare_on_a_duckdb_file_without_the_tools_tables_exits_2(run_cli, tmp_path):
    import duckdb

    db = tmp_path / "empty.duckdb"
    duckdb.connect(str(db)).close()
    code, out, err = run_cli("compare", "--db", db)
    assert code == 2 and "without analyze's table(s) metrics, runs" in err and len(err.strip().splitlines()) == 1
    code, out, err = run_cli("compare", "--db", db, "--json")
    assert code == 2 and out == ""  # nothing on stdout under a failure


@pytest.mark.parametrize("radius", ["1e-9", "0.5", "0"])
def test_map_show_refuses_a_view_smaller_than_a_metre(run_cli, tmp_path, radius):
    code, out, err = run_cli("map", "show", "--around=-460,-330", "--radius", radius, "-o", tmp_path / "m.png")
    assert code == 2 and "--radius" in err and "[1, 100000] m" in err and not (tmp_path / "m.png").exists()


def test_plan_rrd_onto_a_folder_exits_2(run_cli, tmp_path):
    (tmp_path / "views").mkdir()
    code, out, err = run_cli("plan", "--scenario", "s1", "-o", tmp_path / "p.json", "--rrd", tmp_path / "views")
    assert code == 2 and "--rrd" in err and "folder" in err and not (tmp_path / "p.json").exists()


@pytest.mark.parametrize(
    "argv",
    [
        ("analyze", "{fifo}", "--db", "{tmp}/a.duckdb"),
        ("log", "info", "{fifo}"),
        ("replay", "{fifo}"),
        ("compare", "--db", "{fifo}"),
        ("plan", "--scenario", "s1", "--vessel", "{fifo}", "-o", "{tmp}/p.json"),
        ("simulate", "{fifo}", "-o", "{tmp}/s.mcap"),
        ("traffic", "info", "{fifo}"),
    ],
)
def test_a_named_pipe_as_an_input_is_refused_at_once(run_cli, tmp_path, argv):
    """Opening a pipe without a writer waits forever: the tool refuses it before opening it."""
    fifo = tmp_path / "log.mcap"
    os.mkfifo(fifo)
    args = [a.format(fifo=fifo, tmp=tmp_path) for a in argv]
    result = {}
    worker = threading.Thread(target=lambda: result.update(zip(("code", "out", "err"), run_cli(*args))), daemon=True)
    worker.start()
    worker.join(timeout=30)
    if worker.is_alive():  # unblock the open so the thread can end, then fail
        with open(fifo, "wb"):
            pass
        pytest.fail(f"{' '.join(args)} waited on the named pipe")
    assert result["code"] == 2 and "a named pipe, not a regular file" in result["err"], result


def test_folder_walks_visit_each_real_path_once_and_say_what_they_skipped(tmp_path):
    from analytics.reader import expand_logs

    tree = tmp_path / "trials"
    (tree / "day1").mkdir(parents=True)
    shutil.copy(GOLDEN / "s1-ocp.mcap", tree / "a.mcap")
    (tree / "day1" / "loop").symlink_to(tree)  # a symlink loop
    (tree / "day1" / "same.mcap").symlink_to(tree / "a.mcap")  # a second name for one log
    os.mkfifo(tree / "day1" / "pipe.mcap")
    skipped: list = []
    found = expand_logs([tree], recursive=True, skipped=skipped)
    assert [p.name for p in found] == ["a.mcap"]
    why = {p.name: reason for p, reason in skipped}
    assert "already visited" in why["loop"] and "the same file as" in why["same.mcap"]
    assert "named pipe" in why["pipe.mcap"]


def test_analyze_reads_a_tree_with_a_loop_once(run_cli, tmp_path):
    tree = tmp_path / "t"
    tree.mkdir()
    shutil.copy(GOLDEN / "s1-ocp.mcap", tree / "a.mcap")
    (tree / "back").symlink_to(tree)
    code, out, err = run_cli("analyze", tree, "--recursive", "--db", tmp_path / "r.duckdb", "--json")
    assert code == 0, err
    assert json.loads(out)["run"]["file"].endswith("a.mcap") and "already visited" in err


def _vessel_text(**changes) -> str:
    from sim.vessel import load_vessel, vessel_toml

    text = vessel_toml(load_vessel("milliampere-4az"))
    for old, new in changes.items():
        text = text.replace(old.replace("__", " = "), new)
    return text


@pytest.mark.parametrize(
    "text, message",
    [
        (lambda: _vessel_text().replace('name = "stern_port"', 'name = "stern_port"\nspeed_limit = 3'), "speed_limit"),
        (lambda: _vessel_text().replace('name = "bow_starboard"', 'name = "bow_port"'), "names repeat (bow_port)"),
        (lambda: _vessel_text() + "".join(f'\n[[thrusters]]\nname = "t{k}"\nx_m = 0.0\ny_m = 0.0\nmax_thrust_n = 1.0\n'
                                          "max_rpm = 1.0\nmax_rpm_rate = 1.0\nmax_azimuth_rate_dps = 1.0\n"
                                          "rpm_time_constant_s = 1.0\nazimuth_time_constant_s = 1.0\n"
                                          "k_forward = 1.0\nk_reverse = 1.0\nk_power = 0.0\n" for k in range(13)),
         "17 [[thrusters]], more than 16"),
        (lambda: _vessel_text(rpm_gain__="rpm_gain = 0.0 #"), "rpm_gain = 0: must be in (0, 2]"),
        (lambda: _vessel_text() + "\n[deep]\n" + "x = " + "[" * 80 + "]" * 80 + "\n", "nested deeper"),
    ],
)  # fmt: skip
def test_hostile_vessel_files_exit_2_naming_the_key(run_cli, tmp_path, text, message):
    bad = tmp_path / "bad.toml"
    bad.write_text(text())
    code, out, err = run_cli("plan", "--scenario", "s1", "--vessel", bad, "-o", tmp_path / "p.json", "--json")
    assert code == 2 and message in err and out == "" and len(err.strip().splitlines()) == 1, err


@pytest.mark.parametrize(
    "argv",
    [
        ("replay", "{missing}", "--json"),
        ("identify", "{missing}", "-o", "{tmp}/v.toml", "--json"),
        ("traffic", "info", "{missing}", "--json"),
        ("plan", "--scenario", "s9", "-o", "{tmp}/p.json", "--json"),
        ("simulate", "{missing}", "-o", "{tmp}/s.mcap", "--json"),
        ("analyze", "{missing}", "--json"),
        ("compare", "--db", "{missing}", "--json"),
    ],
)
def test_json_commands_print_nothing_on_stdout_when_they_fail(run_cli, tmp_path, argv):
    args = [a.format(missing=tmp_path / "missing.mcap", tmp=tmp_path) for a in argv]
    code, out, err = run_cli(*args)
    assert code == 2 and out == "" and err.strip(), (code, out, err)


def test_a_sweep_database_from_before_a_new_metric_gains_its_column(tmp_path):
    """A sweep folder made before hold_missing_force_n existed resumes (its rows kept)."""
    from analytics.ingest import connect, run_sql
    from dock.sweep import COLUMNS, DB_NAME, SweepGrid, open_results

    old = {k: v for k, v in COLUMNS.items() if k not in ("hold_missing_force_n", "hold_saturated_s")}
    con = connect(tmp_path / DB_NAME)
    run_sql(con, f"CREATE TABLE sweep_runs ({', '.join(f'{k} {v}' for k, v in old.items())})")
    run_sql(con, "INSERT INTO sweep_runs (key, status) VALUES ('k1', 'ok')")
    con.close()
    con = open_results(tmp_path, SweepGrid(), resume=True)
    try:
        names = {r[0] for r in run_sql(con, "SELECT column_name FROM information_schema.columns WHERE table_name = 'sweep_runs'")}
        assert {"hold_missing_force_n", "hold_saturated_s"} <= names
        assert run_sql(con, "SELECT key FROM sweep_runs") == [("k1",)]
    finally:
        con.close()


def test_a_sweep_grid_of_a_million_runs_is_refused_with_the_count(run_cli, tmp_path):
    winds = ",".join(f"{0.01 * k:g}" for k in range(1000))
    dirs = ",".join(f"{0.3 * k:g}" for k in range(1000))
    code, out, err = run_cli("sweep", "--wind", winds, "--wind-from", dirs, "--out", tmp_path / "s")
    assert code == 2 and "999,001 runs, more than 100,000" in err and not (tmp_path / "s").exists()


def test_a_berth_on_a_renamed_polygon_names_the_berth_the_polygon_and_the_map(run_cli, tmp_path):
    from planner_service import DEFAULT_MAP

    doc = json.loads(DEFAULT_MAP.read_text())
    doc["berths"][0]["polygon"] = "renamed-quay"
    bad = tmp_path / "renamed.json"
    bad.write_text(json.dumps(doc))
    code, out, err = run_cli("plan", "--map", bad, "--from-berth", "ravnkloa", "--to-berth", "canal-north", "-o",
                             tmp_path / "p.json")  # fmt: skip
    assert code == 2 and str(bad) in err and "berth ravnkloa" in err and "'renamed-quay'" in err


def test_a_berth_config_is_checked_where_it_is_flown_not_only_by_dock_simulate(s1_traj_file):
    """BerthConfig.validate runs in berth_rig: the study, sweeps and the envelope get the checks too."""
    from dock.pipeline import FlightOptions, fly_trajectory_file
    from sim.berth import BerthConfig
    from sim.errors import InputError
    from sim.loop import SimConfig

    with pytest.raises(InputError, match="contact_speed_mps 5: must be in"):
        fly_trajectory_file(
            s1_traj_file, SimConfig(), flight=FlightOptions(berth_cfg=BerthConfig(contact_speed_mps=5.0))
        )
