"""Rectangle obstacles (thesis 2.34-2.39, 3.13) and the A* warm start (thesis §2.7)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

import planner_service.astar as search
from planner_service.astar import MOVES, astar, grid_path, least_cost_path, path_cost
from planner_service.obstacles import (
    IllegalGrid,
    ObstacleSet,
    constraint_value,
    distance_to_rects,
    edge_rectangles,
    fence_rectangles,
    pairs_within,
    rect_corners,
    relax_for_docking,
    sector_obstacles,
)


def test_constraint_negative_exactly_inside_rectangle():
    rng = np.random.default_rng(7)
    for _ in range(200):
        rect = np.array(
            [
                rng.uniform(-50, 50),
                rng.uniform(-50, 50),
                rng.uniform(0.5, 20),
                rng.uniform(0.5, 5),
                rng.uniform(-np.pi, np.pi),
            ]
        )
        pts = rect[:2] + rng.uniform(-25, 25, (50, 2))
        # ground truth: coordinates along and across the rectangle's axis
        d = pts - rect[:2]
        along = d[:, 0] * math.cos(rect[4]) + d[:, 1] * math.sin(rect[4])
        across = -d[:, 0] * math.sin(rect[4]) + d[:, 1] * math.cos(rect[4])
        inside = (np.abs(along) < rect[2]) & (np.abs(across) < rect[3])
        c = constraint_value(rect[None, :], pts[:, 0:1], pts[:, 1:2])[:, 0]
        np.testing.assert_array_equal(c < 0, inside)
        # and C = 2 max(|x|/a, |y|/b) - 2 (thesis 2.34 rewritten)
        np.testing.assert_allclose(
            c, 2 * np.maximum(np.abs(along) / rect[2], np.abs(across) / rect[3]) - 2, atol=1e-12
        )


def test_edge_rectangles_follow_the_edges():
    square = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], dtype=float)
    r = edge_rectangles(square, half_width=3.0, padding=3.0)
    assert r.shape == (4, 5)
    np.testing.assert_allclose(r[0, :2], [5, 0])  # midpoint of the first edge
    np.testing.assert_allclose(r[:, 2], 8.0)  # 5 m half-length + 3 m padding
    np.testing.assert_allclose(r[:, 3], 3.0)
    # every vertex and every edge point lies inside some rectangle: the fence is closed
    t = np.linspace(0, 1, 41)[:, None]
    edge_pts = np.vstack([square[k] + t * (square[(k + 1) % 4] - square[k]) for k in range(4)])
    c = constraint_value(r, edge_pts[:, 0:1], edge_pts[:, 1:2])
    assert (c.min(axis=1) < 0).all()


def test_distance_to_rectangles():
    rect = np.array([[0.0, 0.0, 5.0, 1.0, 0.0]])
    assert distance_to_rects(rect, 0.0, 4.0)[0] == pytest.approx(3.0)
    assert distance_to_rects(rect, 8.0, 5.0)[0] == pytest.approx(5.0)
    assert distance_to_rects(rect, 1.0, 0.5)[0] == 0.0


def test_fence_walls_the_sector():
    sector = (0.0, 100.0, -50.0, 50.0)
    f = fence_rectangles(sector, 3.0)
    inside = constraint_value(f, np.array([[50.0]]), np.array([[0.0]]))
    assert (inside >= 0).all()
    for n, e in [(-1.0, 0.0), (101.0, 0.0), (50.0, -51.0), (50.0, 51.0), (-1.0, -51.0)]:
        assert constraint_value(f, np.array([[n]]), np.array([[e]])).min() < 0


def test_sector_takes_only_nearby_edges(harbour):
    sector = (-470.0, -400.0, -360.0, -300.0)
    near = sector_obstacles(harbour, sector)
    everything = sector_obstacles(harbour, sector, everything=True)
    assert 4 < near.n < everything.n / 10
    assert near.polygon_ids.count("fence") == 4
    corners = rect_corners(near.rects[:-4])
    assert (corners[..., 0].max(axis=1) > sector[0] - 6).all() and (
        corners[..., 0].min(axis=1) < sector[1] + 6
    ).all()


def test_docking_relaxation_touches_only_the_goal_rectangles(harbour, scenarios):
    sc = scenarios["s3"]
    obs = sector_obstacles(harbour, (-450.0, -410.0, -370.0, -320.0))
    before = obs.rects.copy()
    assert constraint_value(obs.rects, sc.goal[0], sc.goal[1]).min() < 0  # the berth is in the band
    changed = relax_for_docking(obs, sc.goal, clearance=0.3)
    assert 1 <= len(changed) <= 3
    assert all(obs.polygon_ids[i] == "26" for i in changed)
    assert distance_to_rects(obs.rects, sc.goal[0], sc.goal[1]).min() == pytest.approx(0.3, abs=1e-6)
    untouched = np.setdiff1d(np.arange(obs.n), changed)
    np.testing.assert_array_equal(obs.rects[untouched], before[untouched])


def _random_grid(rng, shape, density):
    obs = ObstacleSet(np.zeros((0, 5)), [], (0.0, shape[0] - 1.0, 0.0, shape[1] - 1.0), [])
    grid = IllegalGrid(obs)
    grid.illegal = rng.random(grid.shape) < density
    grid.illegal[0, :] = grid.illegal[-1, :] = grid.illegal[:, 0] = grid.illegal[:, -1] = True
    return grid


def _is_graph_path(grid, path) -> bool:
    """Every step is one of the 16 moves between legal cells, a knight move not jumping an illegal cell."""
    moves = {(di, dj) for di, dj, _ in MOVES}
    for (i0, j0), (i1, j1) in zip(path, path[1:]):
        di, dj = i1 - i0, j1 - j0
        if (di, dj) not in moves or grid.illegal[i1, j1]:
            return False
        if abs(di) + abs(dj) == 3:
            mi, mj = (di // 2 if abs(di) == 2 else 0), (dj // 2 if abs(dj) == 2 else 0)
            if grid.illegal[i0 + mi, j0 + mj]:
                return False
    return True


def test_grid_path_and_astar_are_cost_optimal_against_dijkstra():
    """The planner's compiled search (grid_path), the thesis's A* and plain Dijkstra (A* without its
    heuristic) find paths of one cost on the same 16-neighbour graph, or agree there is none."""
    rng = np.random.default_rng(11)
    solved = 0
    for _ in range(60):
        grid = _random_grid(rng, (int(rng.integers(8, 25)), int(rng.integers(8, 25))), rng.uniform(0.1, 0.35))
        free = np.argwhere(~grid.illegal)
        if len(free) < 2:
            continue
        s, g = (tuple(int(v) for v in free[k]) for k in rng.choice(len(free), 2, replace=False))
        a = astar(grid, s, g)
        d = astar(grid, s, g, heuristic=False)
        c = grid_path(grid, s, g)
        assert (a is None) == (d is None) == (c is None)
        if a is not None:
            solved += 1
            for path in (a, c):
                assert path[0] == s and path[-1] == g
                assert _is_graph_path(grid, path)
                assert path_cost(path) == pytest.approx(path_cost(d), abs=1e-9)
    assert solved > 30


def test_coarse_to_fine_search_on_the_whole_map_costs_what_the_whole_graph_does(harbour):
    """A sector grown to the whole bundled map is searched on 3x3 blocks first, then in a corridor
    around their route: every path is a legal graph path between the right ends and costs within
    1 % of the least-cost path over the whole fine graph (the benchmark's detour pairs included)."""
    from planner_service.planner import GRID_MAX_RESOLUTION_M, SIMPLIFY_TOLERANCE_M, PlanOptions

    opts = PlanOptions()
    simple, _ = harbour.simplified(SIMPLIFY_TOLERANCE_M)
    n0, n1, e0, e1 = harbour.extent
    m = opts.sector_margin_m
    obstacles = sector_obstacles(
        simple, (n0 - m, n1 + m, e0 - m, e1 + m), opts.obstacle_half_width_m, opts.length_padding_m
    )
    grid = IllegalGrid(obstacles, simple, resolution=GRID_MAX_RESOLUTION_M)
    assert int((~grid.illegal).sum()) > search.COARSE_ABOVE_CELLS
    cells = [(grid.nearest_legal(-396.06, 89.4), grid.nearest_legal(-90.37, -146.513))]  # pair 23
    rng = np.random.default_rng(5)
    free = np.argwhere(~grid.illegal)
    for _ in range(4):
        a, b = free[rng.choice(len(free), 2, replace=False)]
        cells.append(((int(a[0]), int(a[1])), (int(b[0]), int(b[1]))))
    for s, g in cells:
        full = least_cost_path(~grid.illegal, s, g)
        fast = grid_path(grid, s, g)
        assert (full is None) == (fast is None)
        if full is not None:
            assert fast[0] == s and fast[-1] == g and _is_graph_path(grid, fast)
            assert path_cost(fast) <= 1.01 * path_cost(full), (s, g)


def test_coarse_search_falls_back_to_the_fine_graph_for_a_narrow_passage(monkeypatch):
    """A wall with a 2-cell gap: no 3x3 block is free there, so the coarse search finds no route
    and the whole fine graph is searched; unreachable stays unreachable."""
    monkeypatch.setattr(search, "COARSE_ABOVE_CELLS", 100)
    obs = ObstacleSet(np.zeros((0, 5)), [], (0.0, 59.0, 0.0, 59.0), [])
    grid = IllegalGrid(obs)
    grid.illegal[:, 30] = True
    grid.illegal[20:22, 30] = False  # the gap
    path = grid_path(grid, (5, 5), (50, 55))
    assert path is not None and _is_graph_path(grid, path)
    assert path_cost(path) == pytest.approx(path_cost(astar(grid, (5, 5), (50, 55))))
    grid.illegal[20:22, 30] = True
    assert grid_path(grid, (5, 5), (50, 55)) is None


def test_coarse_search_falls_back_when_its_corridor_holds_no_path(monkeypatch):
    """The start is boxed in within its (always free) block: its one way out is a walled tube that
    leaves the corridor around the coarse route, so the corridor search finds nothing and the whole
    fine graph is searched."""
    monkeypatch.setattr(search, "COARSE_ABOVE_CELLS", 100)
    grid = IllegalGrid(ObstacleSet(np.zeros((0, 5)), [], (0.0, 59.0, 0.0, 59.0), []))
    for cell in [(11, 11), (11, 13), (12, 11), (12, 13), (13, 11), (13, 12), (13, 13)]:
        grid.illegal[cell] = True  # a ring around the start, open at (11, 12)
    grid.illegal[3:12, 11] = grid.illegal[3:12, 13] = True  # the tube up to row 2
    start, goal = (12, 12), (14, 30)
    path = grid_path(grid, start, goal)
    assert path is not None and _is_graph_path(grid, path) and min(i for i, _ in path) <= 2
    assert path_cost(path) == pytest.approx(path_cost(astar(grid, start, goal)))


def test_pairs_within_holds_every_point_near_or_inside_each_rectangle():
    """The STRtree prefilter of the lazy constraint check: every (point, rectangle) pair within the
    distance (or inside) is among its candidates, so the check stays exact."""
    rng = np.random.default_rng(9)
    rects = np.c_[
        rng.uniform(0, 200, 80),
        rng.uniform(0, 200, 80),
        rng.uniform(1, 30, 80),
        rng.uniform(1, 5, 80),
        rng.uniform(-np.pi, np.pi, 80),
    ]
    n, e = rng.uniform(-20, 220, 500), rng.uniform(-20, 220, 500)
    d = distance_to_rects(rects, n[:, None], e[:, None])
    for distance in (0.0, 15.0, np.inf):
        k, j = pairs_within(rects, n, e, distance)
        found = set(zip(k.tolist(), j.tolist()))
        wanted = set(zip(*(x.tolist() for x in np.nonzero(d <= distance))))
        assert wanted <= found
        assert len(found) < 500 * 80 or not np.isfinite(distance)
    inside = set(zip(*(x.tolist() for x in np.nonzero(constraint_value(rects, n[:, None], e[:, None]) < 0))))
    k, j = pairs_within(rects, n, e, 0.0)
    assert inside and inside <= set(zip(k.tolist(), j.tolist()))
    # the planner's two uses give exactly what evaluating every pair gives (nodes 1..N-1)
    from planner_service.constraints import LandRectangles

    land = LandRectangles(rects)
    x = np.zeros((6, 502))
    x[0, 1:-1], x[1, 1:-1] = n, e
    assert land.near(x, 15.0) == {(k + 1, j) for k, j in zip(*np.nonzero(d <= 15.0))}
    assert land.violated(x) == {
        (k + 1, j) for k, j in inside if constraint_value(rects[j : j + 1], n[k], e[k])[0] < -1e-6
    }


def _land_cell_by_cell(shapes, ns, es) -> np.ndarray:
    """The reference: every cell tested with shapely."""
    gn, ge = np.meshgrid(ns, es, indexing="ij")
    land = np.zeros(gn.shape, dtype=bool)
    for shape in shapes:
        land |= shapely.contains_xy(shape, gn, ge)
    return land


def test_the_land_raster_marks_exactly_the_cells_inside_land(harbour):
    """IllegalGrid draws land with Pillow and tests the cells along drawn edges with shapely: the
    same grid as testing every cell, on the bundled map (whole map at 2 m, a sector at 1 m) and on a
    polygon with a hole holding an island, without bands to hide an error."""
    from planner_service.planner import SIMPLIFY_TOLERANCE_M, PlanOptions

    opts = PlanOptions()
    simple, _ = harbour.simplified(SIMPLIFY_TOLERANCE_M)
    n0, n1, e0, e1 = harbour.extent
    for sector, res in (((n0 - 30, n1 + 30, e0 - 30, e1 + 30), 2.0), ((-400.0, 100.0, -300.0, 200.0), 1.0)):
        obs = sector_obstacles(simple, sector, opts.obstacle_half_width_m, opts.length_padding_m)
        grid = IllegalGrid(obs, simple, resolution=res)
        ns, es = grid.to_ned(np.arange(grid.shape[0]), np.arange(grid.shape[1]))
        bands = IllegalGrid(obs, None, resolution=res).illegal
        shapes = [p.shape for p in simple.polygons_near(shapely.box(ns[0], es[0], ns[-1], es[-1]), 0.0)]
        assert (grid.illegal == (bands | _land_cell_by_cell(shapes, ns, es))).all()
    ring = shapely.Polygon(
        [(0, 0), (0, 80.3), (70.7, 80.3), (70.7, 0)],
        [[(10.2, 10.2), (10.2, 60.1), (55.5, 60.1), (55.5, 10.2)]],
    )
    island = shapely.Polygon([(20.4, 20.6), (33.3, 45.1), (45.2, 22.9)])
    ns, es = np.arange(-5.0, 90.0, 1.0), np.arange(-5.0, 95.0, 1.0)
    grid = np.zeros((len(ns), len(es)), dtype=bool)
    IllegalGrid._mark_land(grid, [ring, island], ns, es, 1.0)
    assert grid.sum() > 1000 and (grid == _land_cell_by_cell([ring, island], ns, es)).all()


def test_the_searches_use_knight_moves():
    obs = ObstacleSet(np.zeros((0, 5)), [], (0.0, 10.0, 0.0, 10.0), [])
    grid = IllegalGrid(obs)
    assert astar(grid, (2, 2), (4, 3)) == [(2, 2), (4, 3)]  # one knight move of cost sqrt(5)
    assert grid_path(grid, (2, 2), (4, 3)) == [(2, 2), (4, 3)]
    grid.illegal[3, 2] = True  # the cell the knight move jumps over
    assert path_cost(grid_path(grid, (2, 2), (4, 3))) == pytest.approx(path_cost(astar(grid, (2, 2), (4, 3))))
    assert grid_path(grid, (2, 2), (4, 3)) != [(2, 2), (4, 3)]


def _segment_free_reference(grid, p, q, step=0.25) -> bool:
    """One segment the plain way: sample every `step` m, round to cells, any illegal or outside fails."""
    n = max(int(np.ceil(np.hypot(*(q - p)) / step)), 1)
    for t in np.linspace(0.0, 1.0, n + 1):
        i, j = grid.to_index(*(p + t * (q - p)))
        if not grid.legal(i, j):
            return False
    return True


def test_segments_free_agrees_with_sampling_one_segment_at_a_time():
    rng = np.random.default_rng(5)
    grid = _random_grid(rng, (30, 40), 0.03)
    seen = set()
    for _ in range(40):
        p = rng.uniform([-2, -2], [31, 41])
        qs = np.vstack([p + rng.normal(0, 4, size=(10, 2)), rng.uniform([-2, -2], [31, 41], size=(4, 2))])
        batch = grid.segments_free(p, qs)
        assert batch.tolist() == [_segment_free_reference(grid, p, q) for q in qs]
        seen |= set(batch.tolist())
        starts = qs[::-1] + rng.normal(0, 2, size=qs.shape)  # one start per segment (refine_corners)
        assert grid.segments_free(starts, qs).tolist() == [
            _segment_free_reference(grid, a, b) for a, b in zip(starts, qs)
        ]
    assert seen == {True, False}


def test_the_obstacle_function_is_one_definition_for_numpy_and_casadi():
    """planner_service.obstacles.obstacle_function evaluates the same on numpy (the verification, A*)
    and on CasADi symbols (the OCP), exact and smoothed."""
    import casadi as ca
    import numpy as np

    from planner_service.obstacles import constraint_value, obstacle_function

    rng = np.random.default_rng(3)
    rects = np.c_[
        rng.uniform(-20, 20, (30, 2)), rng.uniform(0.5, 10, (30, 2)), rng.uniform(-np.pi, np.pi, 30)
    ]
    pts = rng.uniform(-30, 30, (50, 2))
    p, rc = ca.SX.sym("p", 2), ca.SX.sym("rect", 5)
    for smoothing in (0.0, 1e-3):
        f = ca.Function("C", [p, rc], [obstacle_function(rc, p[0], p[1], smoothing)])
        sym = np.array([[float(f(q, r)) for r in rects] for q in pts])
        num = obstacle_function(rects.T, pts[:, :1], pts[:, 1:], smoothing)
        assert np.allclose(sym, num, rtol=0, atol=1e-12)
    # the smooth form never accepts a point the exact one rejects (conservative)
    exact = constraint_value(rects, pts[:, :1], pts[:, 1:])
    assert np.all(obstacle_function(rects.T, pts[:, :1], pts[:, 1:], 1e-3) <= exact + 1e-12)


def test_rectangles_are_rasterised_as_one_at_a_time_would(monkeypatch):
    """IllegalGrid marks every rectangle's cells in grouped vectorised passes over the spans the
    grid rows cut (groups forced small here); the result equals testing every cell against each
    rectangle on its own, level ones too (their edges lie along grid rows)."""
    import planner_service.obstacles as obstacles_module
    from planner_service.obstacles import constraint_value

    rng = np.random.default_rng(8)
    n = 60
    rects = np.c_[
        rng.uniform(5, 95, n),
        rng.uniform(5, 75, n),
        rng.uniform(0.5, 12, n),
        rng.uniform(0.5, 4, n),
        rng.uniform(-3, 3, n),
    ]
    rects[:10, 4] = [0.0, np.pi / 2, np.pi, -np.pi / 2, 0.0] * 2  # level: edges along rows and columns
    rects[:10, :2] = np.round(rects[:10, :2] * 2) / 2  # on the 0.5 m grid, so edges meet cell centres
    monkeypatch.setattr(obstacles_module, "RASTER_CELLS", 97)
    grid = IllegalGrid(ObstacleSet(rects, ["p"] * n, (0.0, 100.0, 0.0, 80.0), []), resolution=0.5)
    ns = grid.n0 + grid.res * np.arange(grid.shape[0])
    es = grid.e0 + grid.res * np.arange(grid.shape[1])
    expected = np.zeros(grid.shape, dtype=bool)
    gn, ge = np.meshgrid(ns, es, indexing="ij")
    for rect in rects:
        expected |= constraint_value(rect[None, :], gn[..., None], ge[..., None])[..., 0] < 0.0
    expected[0, :] = expected[-1, :] = expected[:, 0] = expected[:, -1] = True
    assert np.array_equal(grid.illegal, expected) and expected[1:-1, 1:-1].any()
