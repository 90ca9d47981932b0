"""Deeply nested JSON or TOML in any user file: exit 2 naming the file and the nesting limit, never
a RecursionError (issue 35). One table over every reader of user JSON/TOML."""

from __future__ import annotations

import pytest

from sim.errors import MAX_NESTING

DEEP_JSON = "[" * 50_000 + "]" * 50_000
DEEP_TOML = "x = " + "[" * 5_000 + "]" * 5_000 + "\n"
JUST_TOO_DEEP_JSON = '{"polygons": ' + "[" * (MAX_NESTING + 1) + "]" * (MAX_NESTING + 1) + "}"


@pytest.mark.parametrize(
    "name, text, args",
    [
        ("map.json", DEEP_JSON, ["map", "info", "{f}"]),
        ("map2.json", JUST_TOO_DEEP_JSON, ["map", "info", "{f}"]),
        ("harbour.geojson", DEEP_JSON, ["map", "import", "{f}", "-o", "{tmp}/out.json"]),
        ("scenario.toml", DEEP_TOML, ["plan", "--scenario", "{f}", "-o", "{tmp}/out.traj.json"]),
        (
            "vessel.toml",
            DEEP_TOML,
            ["plan", "--scenario", "s1", "--vessel", "{f}", "-o", "{tmp}/out.traj.json"],
        ),
        ("topics.toml", DEEP_TOML, ["analyze", "{golden}", "--topic-map", "{f}", "--db", "{tmp}/out.duckdb"]),
        ("plan.traj.json", DEEP_JSON, ["simulate", "{f}", "-o", "{tmp}/out.mcap"]),
    ],
)
def test_deeply_nested_input_exits_2_naming_the_file_and_the_limit(run_cli, tmp_path, name, text, args):
    from planner_service import REPO_ROOT

    f = tmp_path / name
    f.write_text(text)
    golden = REPO_ROOT / "tests" / "golden" / "s1-ocp.mcap"
    code, out, err = run_cli(*(a.format(f=f, tmp=tmp_path, golden=golden) for a in args))
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and name in err, err
    assert f"limit of {MAX_NESTING} levels" in err, err
    assert not list(tmp_path.glob("out*"))


def test_a_service_request_with_a_deeply_nested_map_is_invalid_argument():
    from planner_service.maps import parse_map_text
    from sim.errors import InputError

    with pytest.raises(InputError, match="map_json: nested deeper"):
        parse_map_text(DEEP_JSON, "map_json")
