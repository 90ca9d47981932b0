"""The bundled scenarios: they load, and their starts and goals are in water."""

from __future__ import annotations

import numpy as np
import pytest

from planner_service import SCENARIOS_DIR
from planner_service.scenarios import load_checked, load_scenario
from sim.errors import InputError


@pytest.mark.parametrize("name", ["s1", "s2", "s3"])
def test_scenario_loads_in_water(name, params):
    sc, harbour, clearance = load_checked(SCENARIOS_DIR / f"{name}.toml")
    print(f"{name}: start clearance {clearance['start_m']:.2f} m, goal clearance {clearance['goal_m']:.2f} m")
    half_length = params.length_m / 2
    assert clearance["start_m"] >= half_length
    if sc.docking:
        assert 0.5 * params.beam_m < clearance["goal_m"] < 3.0  # alongside its quay
    else:
        assert clearance["goal_m"] >= half_length
    assert sc.goal[3:].tolist() == [0, 0, 0]


def test_scenarios_are_thesis_analogues(scenarios):
    s1, s2, s3 = scenarios["s1"], scenarios["s2"], scenarios["s3"]
    d1 = s1.goal[:2] - s1.start[:2]
    assert d1[0] == pytest.approx(32, abs=2) and d1[1] == pytest.approx(5, abs=2)
    assert np.degrees(
        abs(np.remainder(s1.goal[2] - s1.start[2] + np.pi, 2 * np.pi) - np.pi)
    ) == pytest.approx(94, abs=2)
    d2 = s2.goal[:2] - s2.start[:2]
    assert d2[0] == pytest.approx(67, abs=3) and d2[1] == pytest.approx(-27, abs=3)
    assert s3.start[3] == 1.0 and np.hypot(*(s3.goal[:2] - s3.start[:2])) == pytest.approx(120, abs=5)
    assert [s.max_time_s for s in (s1, s2, s3)] == [66, 226, 306]


def test_s2_has_an_obstacle_between_start_and_goal(scenarios, harbour):
    from shapely.geometry import LineString

    s2 = scenarios["s2"]
    line = LineString([s2.start[:2], s2.goal[:2]])
    assert any(p.shape.intersects(line) for p in harbour.polygons)


def test_start_inside_land_names_the_polygon(tmp_path):
    text = (SCENARIOS_DIR / "s1.toml").read_text().replace("north = -452.0", "north = -452.0\n#", 1)
    text = text.replace("east = -334.0", "east = -368.0", 1)
    path = tmp_path / "bad.toml"
    path.write_text(
        text.replace('"../maps/trondheim.json"', f'"{SCENARIOS_DIR.parent / "maps" / "trondheim.json"}"')
    )
    with pytest.raises(InputError, match=r"start .* inside land polygon 26"):
        load_checked(path)


@pytest.mark.parametrize(
    "edit, message",
    [
        (("max_time_s = 66.0", "max_time_s = -1"), "max_time_s"),
        (("heading_deg = 48.5", 'heading_deg = "x"'), "heading_deg"),
        (("heading_deg = 48.5", "heading_deg = nan"), "heading_deg: must be finite"),
        (("u = 0.0", "speed = 0.0"), "unknown field"),
    ],
)
def test_malformed_scenarios(tmp_path, edit, message):
    path = tmp_path / "bad.toml"
    path.write_text((SCENARIOS_DIR / "s1.toml").read_text().replace(*edit, 1))
    with pytest.raises(InputError, match=message):
        load_scenario(path)


def test_a_bundled_scenario_is_found_by_name_from_any_folder(tmp_path, monkeypatch):
    """An installed tool plans `--scenario s2` from an empty folder; a file of that name in the
    folder comes first; an unknown name says which names are bundled; a path is never rewritten."""
    monkeypatch.chdir(tmp_path)
    for name in ("s2", "s2.toml"):
        assert load_scenario(name).path.resolve() == (SCENARIOS_DIR / "s2.toml").resolve()
    (tmp_path / "s2.toml").write_text(
        (SCENARIOS_DIR / "s1.toml").read_text().replace("../maps/", f"{SCENARIOS_DIR.parent}/maps/")
    )
    assert load_scenario("s2.toml").path.resolve() == (tmp_path / "s2.toml").resolve()
    for bad in ("nosuch", "sub/s1", "../s1"):
        with pytest.raises(
            InputError,
            match=r"scenario file not found \(or name a bundled one: s1, s2, s3, s3-crossing-boat, s3-overtaking-boat, s3-stopping-boat\)",
        ):
            load_scenario(bad)
