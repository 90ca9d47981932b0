"""CLI conventions: help with examples, versions, one-line errors, exit codes."""

from __future__ import annotations

import subprocess
import sys

import pytest


def test_help_lists_subcommands_with_examples(run_cli):
    code, out, _ = run_cli("--help")
    assert code == 0
    for sub in ("plan", "map", "demo", "analyze", "version"):
        assert sub in out
    assert out.count("e.g.") >= 5  # one example per subcommand


@pytest.mark.parametrize("sub", [["plan"], ["map", "info"], ["map", "show"], ["map", "import"], ["demo"]])
def test_each_command_help_shows_an_example(run_cli, sub):
    code, out, _ = run_cli(*sub, "--help")
    assert code == 0
    assert "Example" in out and "dock " in out


def test_version_prints_library_versions(run_cli):
    code, out, _ = run_cli("version")
    assert code == 0
    for lib in ("dock ", "casadi ", "rerun-sdk ", "duckdb "):
        assert lib in out


def test_usage_error_exits_2(run_cli):
    code, _, err = run_cli("plan", "--no-such-option")
    assert code == 2


def test_internal_error_exits_1_without_traceback(run_cli, monkeypatch):
    import planner_service.maps as maps  # the CLI imports it inside the command

    def boom(*a, **k):
        raise RuntimeError("boom")

    monkeypatch.setattr(maps, "load_map", boom)
    code, _, err = run_cli("map", "info")
    assert code == 1
    assert "internal error: RuntimeError: boom" in err and "Traceback" not in err
    with pytest.raises(RuntimeError):
        run_cli("map", "info", "--debug")


@pytest.mark.slow
def test_console_scripts_are_installed():
    bindir = __import__("pathlib").Path(sys.executable).parent
    out = subprocess.run([bindir / "dock", "map", "info", "--json"], capture_output=True, text=True)
    assert out.returncode == 0 and '"polygons"' in out.stdout
    out = subprocess.run([bindir / "analyze", "missing.mcap"], capture_output=True, text=True)
    assert (
        out.returncode == 2
        and out.stderr.strip() == "analyze: error: missing.mcap: no such file or directory"
    )


@pytest.mark.slow
def test_demo_plans_simulates_and_analyzes(run_cli, tmp_path):
    code, out, err = run_cli("demo", "--out", tmp_path, "--scenario", "s1")
    assert code == 0, err
    for name in ("s1.traj.json", "s1.plan.png", "s1.mcap", "s1.rrd", "trials.duckdb"):
        assert (tmp_path / name).exists(), name
    assert "end values of the metrics" in out


def test_help_keeps_the_units_in_brackets(run_cli):
    """'[m]', '[s]', '[m/s, deg]' are units, not Rich markup: --help must show them."""

    def plain(out: str) -> str:  # the help's words, without the panel's box drawing
        return " ".join(out.translate({ord(c): " " for c in "│╭╮╰╯─"}).split())

    code, out, _ = run_cli("plan", "--help")
    assert code == 0
    assert "Margin [m] of the obstacle sector" in plain(out) and "OCP time step h [s]" in plain(out)
    code, out, _ = run_cli("simulate", "--help")
    assert "SPEED@FROM_DEG [m/s, deg]" in plain(out)


def test_an_earlier_plan_is_moved_aside_when_the_time_limit_ends_the_request(run_cli, tmp_path, monkeypatch):
    """A stale plan never passes for this request's: out of time during A* (exit 3), the earlier
    file under -o goes to <output>.previous, as on every path that writes no plan."""
    import planner_service.planner as planner
    from planner_service.errors import PlanTimeLimit

    out = tmp_path / "s1.traj.json"
    out.write_text("an earlier request's plan")

    def out_of_time(*args, **kwargs):
        raise PlanTimeLimit("the time limit of 0.1 s ran out during A*")

    monkeypatch.setattr(planner, "prepare", out_of_time)
    code, stdout, err = run_cli("plan", "--scenario", "s1", "-o", str(out), "--max-solve-time", "0.1")
    assert code == 3 and "ran out during A*" in err
    assert (
        not out.exists() and (tmp_path / "s1.traj.json.previous").read_text() == "an earlier request's plan"
    )
