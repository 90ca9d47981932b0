"""Many logs at once: `analyze LOG... [--recursive]`, one run per recording, never merged (issue 16
item 2)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from conftest import shared_path

GOLDEN = Path(__file__).parent / "golden"


@pytest.mark.slow
def test_a_folder_of_logs_gives_one_run_per_log(run_cli, tmp_path):
    trials = tmp_path / "trials"
    trials.mkdir()
    for name in ("s1-ocp", "s1-trf"):
        shutil.copy(GOLDEN / f"{name}.mcap", trials / f"{name}.mcap")
    singles = {}
    for name in ("s1-ocp", "s1-trf"):
        code, out, err = run_cli(
            "analyze", GOLDEN / f"{name}.mcap", "--db", tmp_path / f"{name}.duckdb", "--json"
        )
        assert code == 0, err
        singles[name] = json.loads(out)
    code, out, err = run_cli("analyze", trials, "--db", tmp_path / "all.duckdb", "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert [Path(r["run"]["file"]).name for r in doc["runs"]] == ["s1-ocp.mcap", "s1-trf.mcap"]
    for r in doc["runs"]:
        single = singles[Path(r["run"]["file"]).stem]
        assert r["run"]["message_count"] == single["run"]["message_count"]  # not merged
        assert r["metrics"] == single["metrics"]
    assert doc["failed"] == []


def test_one_failing_log_does_not_stop_the_others(run_cli, tmp_path):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 40)  # a truncated MCAP
    code, out, err = run_cli("analyze", bad, GOLDEN / "s1-ocp.mcap", "--db", tmp_path / "m.duckdb", "--json")
    assert code == 2
    doc = json.loads(out)
    assert len(doc["runs"]) == 1 and [f["log"] for f in doc["failed"]] == [str(bad)]
    assert "1 of 2 logs failed" in err


@pytest.mark.slow
def test_recordings_in_subfolders_and_the_recursive_flag(run_cli, tmp_path):
    day = tmp_path / "day"
    (day / "morning").mkdir(parents=True)  # two logs: a folder of logs, not one recording
    shutil.copytree(shared_path("external", "bags", "ros2", "rosbag2-talker-mcap"), day / "talker")
    for name in ("s1-ocp", "s1-trf"):
        shutil.copy(GOLDEN / f"{name}.mcap", day / "morning" / f"{name}.mcap")
    code, out, err = run_cli("analyze", day, "--db", tmp_path / "a.duckdb", "--json")
    assert code == 0, err
    assert Path(json.loads(out)["run"]["file"]).name == "talker"  # one log: the single-run document
    code, out, err = run_cli("analyze", day, "--recursive", "--db", tmp_path / "b.duckdb", "--json")
    assert code == 0, err
    names = sorted(Path(r["run"]["file"]).name for r in json.loads(out)["runs"])
    assert names == ["s1-ocp.mcap", "s1-trf.mcap", "talker"]


def test_recursive_skips_empty_subfolders_and_a_tree_without_logs_is_exit_2(tmp_path):
    from analytics.reader import expand_logs
    from sim.errors import InputError

    tree = tmp_path / "trials"
    (tree / "day1" / "empty").mkdir(parents=True)
    (tree / "day2" / "deeper").mkdir(parents=True)
    (tree / "notes.txt").write_text("not a log")
    shutil.copy(GOLDEN / "s1-ocp.mcap", tree / "day2" / "deeper" / "a.mcap")
    shutil.copy(GOLDEN / "s1-trf.mcap", tree / "day2" / "deeper" / "b.mcap")  # two logs: not one recording
    assert [p.name for p in expand_logs([tree], recursive=True)] == ["a.mcap", "b.mcap"]
    with pytest.raises(InputError, match="no logs found"):
        expand_logs([tree / "day1"], recursive=True)
    with pytest.raises(InputError, match="no logs found"):
        expand_logs([tree])  # without --recursive the day folders are not looked into


def test_a_plain_folder_of_two_logs_is_never_read_as_one_recording(tmp_path):
    from analytics.reader import LogReader, is_recording

    for name in ("s1-ocp", "s1-trf"):
        shutil.copy(GOLDEN / f"{name}.mcap", tmp_path / f"{name}.mcap")
    assert not is_recording(tmp_path)
    import pytest

    from sim.errors import InputError

    with pytest.raises(InputError, match="holds 2 separate logs"):
        LogReader(tmp_path)
    split = tmp_path / "split"
    split.mkdir()
    for k, name in enumerate(("s1-ocp", "s1-trf")):
        shutil.copy(GOLDEN / f"{name}.mcap", split / f"bag_{k}.mcap")
    # issue 35: a rosbag2 directory is a folder with its metadata.yaml; without it, split-looking
    # files are recordings of their own (never guessed)
    assert not is_recording(split)
    (split / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    assert is_recording(split)


def test_recursive_search_finds_every_log_and_names_every_file_it_skips(tmp_path, run_cli):
    """A folder whose top level holds one log is not one recording: --recursive still finds its
    subfolders' logs; an MCAP and a bag side by side are two runs; other files are named as skipped."""
    from analytics.reader import expand_logs

    bag = Path(__file__).parent / "data" / "external" / "bags" / "ros1" / "rosbagjs-example-lz4.bag"
    shutil.copy(GOLDEN / "s1-ocp.mcap", tmp_path / "a.mcap")
    (tmp_path / "day2").mkdir()
    shutil.copy(GOLDEN / "s1-trf.mcap", tmp_path / "day2" / "b.mcap")
    shutil.copy(bag, tmp_path / "day2" / "c.bag")
    (tmp_path / "notes.txt").write_text("not a log")
    skipped: list = []
    found = expand_logs([tmp_path], recursive=True, skipped=skipped)
    assert [p.name for p in found] == ["a.mcap", "b.mcap", "c.bag"]
    assert [(p.name, "not a log" in why) for p, why in skipped] == [("notes.txt", True)]
    skipped = []
    assert [p.name for p in expand_logs([tmp_path], skipped=skipped)] == ["a.mcap"]
    assert ("day2", False) in [(p.name, "not a log" in why) for p, why in skipped]
    code, out, err = run_cli(
        "analyze", str(tmp_path), "--recursive", "--db", str(tmp_path / "r.duckdb"), "--json"
    )
    assert len(json.loads(out)["runs"]) == 3 and "skipped" in err and "notes.txt" in err
