"""Options the CLI cannot parse: one line naming the option and the command's --help, exit 2
(never Typer's multi-line box), nothing written (issue 35)."""

from __future__ import annotations

import pytest


@pytest.mark.parametrize(
    "args, names",
    [
        (["plan", "--max-time", "abc", "-o", "{tmp}/x.traj.json"], "--max-time"),
        (["plan", "--nope"], "--nope"),
        (["simulate", "{tmp}/x.traj.json", "-o", "{tmp}/x.mcap", "--seed", "1.5"], "--seed"),
        (["replay", "a.mcap", "--horizon", "ten"], "--horizon"),
        (["sweep", "--seeds", "many", "--out", "{tmp}/sw"], "--seeds"),
        (["bogus"], "bogus"),
        (["map", "show", "--radius"], "--radius"),
        (["analyze"], "logs"),
    ],
)
def test_an_unparsable_option_is_one_line_and_exit_2(run_cli, tmp_path, args, names):
    code, out, err = run_cli(*(a.format(tmp=tmp_path) for a in args))
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and names in lines[0] and "--help" in lines[0], err
    assert "╭" not in err and "Traceback" not in err
    assert not list(tmp_path.iterdir())


def test_no_help_text_loses_a_unit_to_rich_markup():
    """Rich reads "[s]" or "[vessel]" as a style tag and drops it ("Length of the fit's windows ."):
    every bracket that starts with a lower-case letter in a help text is escaped (\\[s])."""
    import re

    from planner_service import REPO_ROOT

    lost = []
    for package in ("sim", "planner_service", "analytics", "dock"):
        for path in sorted((REPO_ROOT / package).rglob("*.py")):
            for m in re.finditer(r'help="((?:[^"\\]|\\.)*)"', path.read_text()):
                if re.search(r"(?<!\\\\)\[[a-z#/@][^\[\]]*\]", m.group(1)):
                    lost.append(f"{path.name}: {m.group(1)[:60]}")
    assert not lost, lost
