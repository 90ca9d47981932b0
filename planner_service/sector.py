"""The planning sector and the A* warm-start search in it (thesis §3.2.4, §3.3), as one unit whose
states have names.

    FIRST      the thesis's sector: the start/goal box plus the margin; the thesis's A*.
    GROWN      the margin multiplied by SECTOR_GROWTH, because the water joins start and goal only
               outside the sector or no grid path was found in it; the compiled coarse-to-fine
               search (a grown sector holds a detour, where A* floods most of the grid in Python).
    WIDENED    a detour found in a grown sector may not be the shortest: any shorter path lies in the
               ellipse with foci start and goal through it, so its box is searched once.
    WHOLE_MAP  the sector reached the map's extent plus the margin: a path there, or "unreachable".

`search_sectors` walks these states and returns the sector, its obstacles and grid, and the grid path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from shapely.geometry import Point, box

from planner_service.astar import astar, grid_path, path_length
from planner_service.maps import HarbourMap
from planner_service.obstacles import (
    IllegalGrid,
    ObstacleSet,
    relax_for_docking,
    sector_box,
    sector_obstacles,
)
from sim.errors import InputError

FIRST, GROWN, WIDENED, WHOLE_MAP = "first sector", "grown", "widened", "whole map"

# --- bounds on the work of one request (documented in docs/planner.md, "Planner limits")
SIMPLIFY_TOLERANCE_M = 0.2  # polygons are simplified (topology-preserving) to this before planning
MAX_SECTOR_EDGES = 20_000  # obstacle rectangles of one sector, after simplification
GRID_MAX_CELLS = 4_000_000  # A* grid cells; the grid coarsens from 1 m towards ...
GRID_MAX_RESOLUTION_M = 2.0  # ... at most this (coarser cells could step over a 2b-wide band)
SECTOR_GROWTH = 2.0  # the sector margin is multiplied by this until A* finds a path
ELLIPSE_SLACK_M = 10.0  # beyond the ellipse, so a path along its rim stays clear of the sector's fence


@dataclass
class SectorRequest:
    """What the search needs: the simplified map, start and goal (SI states), the plan's options
    (PlanOptions) and `endpoint_checks(obstacles)`, run once on the first sector's obstacles."""

    harbour: HarbourMap  # the original map (for messages)
    simple: HarbourMap  # simplified at SIMPLIFY_TOLERANCE_M
    start: np.ndarray
    goal: np.ndarray
    options: object
    endpoint_checks: object
    checkpoint: object = None
    relax_also: tuple = ()  # states besides the goal the docking relaxation serves (a moored start)

    @property
    def pts(self) -> np.ndarray:
        return np.array([self.start[:2], self.goal[:2]])


@dataclass
class SectorFound:
    state: str  # the state the path was found in
    sector: tuple[float, float, float, float]
    obstacles: ObstacleSet
    grid: IllegalGrid
    path_ij: list
    relaxed: list  # rectangles shrunk by the docking relaxation
    visited: list[str] = field(default_factory=list)  # every state, in order


def search_sectors(req: SectorRequest, notes: list[str]) -> SectorFound:
    """Grow the sector from FIRST until its grid holds a path from start to goal (module docstring);
    InputError when start and goal cannot be joined on the whole map."""
    options, pts = req.options, req.pts
    bound = _search_bound(req.harbour, pts, options.sector_margin_m)
    margin, state, explicit, visited = options.sector_margin_m, FIRST, None, []
    while True:
        sector = _clip(explicit or sector_box(pts, margin), bound)
        explicit, whole = None, sector == bound
        visited.append(WHOLE_MAP if whole else state)
        joins = (
            None if whole else (lambda s=sector: _water_joins(req.simple, req.start, req.goal, options, s))
        )
        if state != FIRST and joins and joins() is False:
            margin, state = _grow(margin, notes, "start and goal join only outside the sector")
            continue  # no obstacles built for a sector that cannot hold the path
        obstacles = _obstacles(req, sector)
        if state == FIRST:
            req.endpoint_checks(obstacles)
            if joins and joins() is False:
                margin, state = _grow(margin, notes, "start and goal join only outside the sector")
                continue  # before any A*
        relaxed = (
            relax_for_docking(obstacles, req.goal, options.docking_clearance_m, req.relax_also)
            if options.docking
            else []
        )
        grid, path_ij = _search(req, obstacles, sector, state)
        if path_ij is not None:
            found = SectorFound(state, sector, obstacles, grid, path_ij, relaxed, visited)
            if state == FIRST or whole or WIDENED in visited:
                return found
            length = path_length(np.c_[grid.to_ned(*np.array(path_ij, dtype=float).T)])
            ellipse = _clip(_ellipse_box(pts, length), bound)
            if _inside(ellipse, sector):
                return found
            state, explicit = WIDENED, ellipse
            notes.append("a shorter detour may leave the grown sector: searched the sector holding every one")
            continue
        if whole:
            raise InputError(
                f"goal unreachable from start: no obstacle-free grid path on the {WHOLE_MAP} {req.harbour.name} (north "
                f"{sector[0]:.0f}..{sector[1]:.0f}, east {sector[2]:.0f}..{sector[3]:.0f}, {grid.res:g} m grid)"
            )
        margin, state = _grow(margin, notes, "no path in the sector")


def _grow(margin: float, notes: list[str], why: str) -> tuple[float, str]:
    margin *= SECTOR_GROWTH
    notes.append(f"{why}: margin grown to {margin:g} m")
    return margin, GROWN


def _search_bound(harbour: HarbourMap, pts: np.ndarray, margin: float) -> tuple[float, float, float, float]:
    """The sector never grows beyond the map's extent (and start and goal) plus the initial margin."""
    n0, n1, e0, e1 = harbour.extent
    return (
        min(n0, pts[:, 0].min()) - margin,
        max(n1, pts[:, 0].max()) + margin,
        min(e0, pts[:, 1].min()) - margin,
        max(e1, pts[:, 1].max()) + margin,
    )


def _obstacles(req: SectorRequest, sector) -> ObstacleSet:
    """The sector's obstacle rectangles (thesis §3.2.4), within the edge budget."""
    o = req.options
    obstacles = sector_obstacles(
        req.simple, sector, o.obstacle_half_width_m, o.length_padding_m, everything=o.all_rectangles
    )
    real = len(obstacles.land_indices())
    if real > MAX_SECTOR_EDGES:
        raise InputError(
            f"map {req.harbour.name}: {real:,} polygon edges reach the planning sector after simplification at "
            f"{SIMPLIFY_TOLERANCE_M:g} m, more than the budget of {MAX_SECTOR_EDGES:,}"
        )
    return obstacles


def _search(req: SectorRequest, obstacles: ObstacleSet, sector, state: str):
    """(grid, grid path or None). The first sector gets the finest grid the budget allows and the
    thesis's A*; a grown one a coarser grid (still >= 3 cells across a band) and the compiled search."""
    finest = _grid_resolution(sector)
    resolution = finest if state == FIRST else GRID_MAX_RESOLUTION_M
    grid = IllegalGrid(obstacles, req.simple, resolution=resolution)
    s_ij = grid.nearest_legal(req.start[0], req.start[1])
    g_ij = grid.nearest_legal(req.goal[0], req.goal[1])
    if (s_ij is None or g_ij is None) and resolution > 1.0:  # a berth between coarse cells
        grid = IllegalGrid(obstacles, req.simple, resolution=finest)
        s_ij = grid.nearest_legal(req.start[0], req.start[1])
        g_ij = grid.nearest_legal(req.goal[0], req.goal[1])
    search = astar if state == FIRST else grid_path
    return grid, (search(grid, s_ij, g_ij, checkpoint=req.checkpoint) if s_ij and g_ij else None)


def _piece_of(parts, state, reach: float):
    """Index of the water piece holding (or within `reach` of) a state's position, or None."""
    pt = Point(float(state[0]), float(state[1]))
    dist = [p.distance(pt) for p in parts]
    k = int(np.argmin(dist)) if dist else -1
    return k if k >= 0 and dist[k] <= reach else None


def _water_joins(harbour: HarbourMap, start, goal, options, sector=None) -> bool | None:
    """Whether start and goal lie in one piece of the water the obstacle bands leave, within
    `sector` if given (None: undecided, when one of them is in no piece, such as a narrow slot)."""
    parts = harbour.water_parts(options.obstacle_half_width_m)
    reach = options.obstacle_half_width_m + options.length_padding_m + 1.0  # a berth lies inside the band
    ps, pg = _piece_of(parts, start, reach), _piece_of(parts, goal, reach)
    if ps is None or pg is None or ps != pg or sector is None:
        return None if ps is None or pg is None else ps == pg
    clipped = parts[ps].intersection(box(sector[0], sector[2], sector[1], sector[3]))
    pieces = list(getattr(clipped, "geoms", [clipped]))
    qs, qg = _piece_of(pieces, start, reach), _piece_of(pieces, goal, reach)
    return None if qs is None or qg is None else qs == qg


def _ellipse_box(pts: np.ndarray, length: float) -> tuple[float, float, float, float]:
    """Axis-aligned box around the ellipse of points whose distances to start and goal (pts) sum
    to at most `length` (plus ELLIPSE_SLACK_M): every path from start to goal no longer than `length`."""
    c = pts.mean(axis=0)
    d = pts[1] - pts[0]
    a = 0.5 * max(length, float(np.hypot(*d))) + ELLIPSE_SLACK_M
    b = math.sqrt(max(a * a - 0.25 * float(d @ d), 0.0))
    cos, sin = (d / np.hypot(*d)) if np.hypot(*d) > 0 else (1.0, 0.0)
    hn, he = math.hypot(a * cos, b * sin), math.hypot(a * sin, b * cos)
    return (c[0] - hn, c[0] + hn, c[1] - he, c[1] + he)


def _clip(box_a, box_b) -> tuple[float, float, float, float]:
    """The part of box_a (north0, north1, east0, east1) inside box_b."""
    return (
        max(box_a[0], box_b[0]),
        min(box_a[1], box_b[1]),
        max(box_a[2], box_b[2]),
        min(box_a[3], box_b[3]),
    )


def _inside(box_a, box_b) -> bool:
    return box_a[0] >= box_b[0] and box_a[1] <= box_b[1] and box_a[2] >= box_b[2] and box_a[3] <= box_b[3]


def _grid_resolution(sector) -> float:
    n0, n1, e0, e1 = sector
    area = (n1 - n0 + 1.0) * (e1 - e0 + 1.0)
    res = max(1.0, math.sqrt(area / GRID_MAX_CELLS))
    if res > GRID_MAX_RESOLUTION_M:
        raise InputError(
            f"the planning sector ({n1 - n0:.0f} x {e1 - e0:.0f} m) needs more than the grid budget of "
            f"{GRID_MAX_CELLS:,} cells at {GRID_MAX_RESOLUTION_M:g} m; start and goal are too far apart"
        )
    return math.ceil(res * 4.0) / 4.0
