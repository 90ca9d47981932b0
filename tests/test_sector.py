"""The sector-growth unit (planner_service.sector): each named state reached by a constructed case."""

from __future__ import annotations

import numpy as np
import pytest

from planner_service import PIREN_ORIGIN
from planner_service.maps import HarbourMap, make_polygon
from planner_service.planner import PlanOptions
from planner_service.sector import (
    FIRST,
    GROWN,
    SIMPLIFY_TOLERANCE_M,
    WHOLE_MAP,
    WIDENED,
    SectorRequest,
    search_sectors,
)
from sim.errors import InputError


def _rect(pid: str, n0: float, n1: float, e0: float, e1: float):
    return make_polygon(pid, "land", [[n0, e0], [n0, e1], [n1, e1], [n1, e0]], "test")


def _map(*polygons) -> HarbourMap:
    corners = (_rect("sw", -410, -390, -410, -390), _rect("ne", 390, 410, 390, 410))  # the map's extent
    return HarbourMap("test", "piren", PIREN_ORIGIN, (*polygons, *corners))


def _search(harbour: HarbourMap, start, goal, checks=lambda obstacles: None):
    start = np.array([*start, 0.0, 0.0, 0.0, 0.0])
    goal = np.array([*goal, 0.0, 0.0, 0.0, 0.0])
    simple = harbour.simplified(SIMPLIFY_TOLERANCE_M)[0]
    notes: list[str] = []
    request = SectorRequest(harbour, simple, start, goal, PlanOptions(docking=False), checks)
    return search_sectors(request, notes), notes


def test_open_water_is_searched_in_the_first_sector_with_the_endpoint_checks_run_once():
    checked = []
    found, notes = _search(_map(), (0, -80), (0, 80), checks=checked.append)
    assert found.state == FIRST and found.visited == [FIRST]
    assert len(checked) == 1 and notes == []
    assert found.sector == (-30.0, 30.0, -110.0, 110.0)  # the start/goal box plus the 30 m margin


def test_a_wall_longer_than_the_sector_needs_one_growth():
    wall = _rect("wall", -30, 30, -2, 2)  # across the route, to the 30 m sector's edge: within 60 m
    found, notes = _search(_map(wall), (0, -40), (0, 40))
    assert found.visited[0] == FIRST and found.state == GROWN
    assert found.visited.count(GROWN) == 1, found.visited
    assert "margin grown to 60 m" in notes[0]
    north = found.grid.to_ned(*np.array(found.path_ij, dtype=float).T)[0]
    assert np.abs(north).max() > 30.0  # the path goes round the wall's end


def test_a_detour_whose_ellipse_leaves_the_grown_sector_is_searched_once_more_widened(harbour):
    # pair 23 of benchmarks/harbour_pairs.py: the first grown sector that joins start and goal holds
    # a 3.7 km detour; the box of its ellipse holds the 2.6 km one
    found, notes = _search(harbour, (-396.06, 89.4), (-90.37, -146.513))
    assert found.visited[0] == FIRST and GROWN in found.visited
    assert found.state == WIDENED and found.visited[-1] == WIDENED
    assert any("shorter detour" in n for n in notes)


def test_a_goal_walled_in_is_unreachable_once_the_sector_covers_the_whole_map():
    ring = (  # four walls round the goal: water inside, no way in
        _rect("n", 50, 60, -60, 60),
        _rect("s", -60, -50, -60, 60),
        _rect("w", -60, 60, -60, -50),
        _rect("e", -60, 60, 50, 60),
    )
    with pytest.raises(InputError, match="no obstacle-free grid path") as err:
        _search(_map(*ring), (0, -200), (0, 0))
    assert WHOLE_MAP in str(err.value)
