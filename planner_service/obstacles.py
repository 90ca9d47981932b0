"""Rectangle obstacles from map polygons (thesis §2.6.1, §3.1.3, §3.2).

Every polygon edge becomes a rotatable rectangle (north_c, east_c, a, b, alpha): centre at the edge
midpoint, alpha the edge direction (clockwise from north, like a heading), a = half the edge length
plus the length padding, b = the half-width. In the rectangle's own frame (x along the edge, y
across it) the thesis function (3.13) is

    C = |x/a + y/b| + |x/a - y/b| - 2 = 2 max(|x|/a, |y|/b) - 2,

negative exactly inside the rectangle. Only rectangles of edges inside a sector around start and
goal are used, fenced by four rectangles (§3.2.4); the illegal integer grid points of the sector are
precomputed once so that A* checks a point in O(1).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import box

from planner_service import SECTOR_MARGIN_M  # noqa: F401 - the planner's default
from planner_service.maps import HarbourMap
from sim.frames import body_to_ned, to_ned

# Columns of a rectangle array (n, 5).
NC, EC, A, B, ALPHA = range(5)


def edge_rectangles(vertices: np.ndarray, half_width: float, padding: float) -> np.ndarray:
    """One rectangle per edge of a closed polygon ring (k, 2) -> (k, 5)."""
    p0 = vertices
    p1 = np.roll(vertices, -1, axis=0)
    d = p1 - p0
    length = np.hypot(d[:, 0], d[:, 1])
    keep = length > 1e-9
    mid = 0.5 * (p0 + p1)
    alpha = np.arctan2(d[:, 1], d[:, 0])
    rects = np.c_[mid[:, 0], mid[:, 1], 0.5 * length + padding, np.full(len(d), half_width), alpha]
    return rects[keep]


def to_rect_frame(rects: np.ndarray, north, east):
    """Coordinates (x along, y across) of points in each rectangle's frame.

    `north`, `east` broadcast against the rectangles: pass (m, 1) points against (n,) rects for an
    (m, n) result.
    """
    dn = north - rects[:, NC]
    de = east - rects[:, EC]
    c, s = np.cos(rects[:, ALPHA]), np.sin(rects[:, ALPHA])
    return c * dn + s * de, -s * dn + c * de


def obstacle_function(rect, north, east, smoothing: float = 0.0):
    """The thesis obstacle function (3.13) of one rectangle's columns `rect` [nc, ec, a, b, alpha]
    at a point; the one definition, evaluated on numpy arrays (broadcasting) and on CasADi symbols.

    `smoothing` d > 0 replaces |z| by sqrt(z^2 + d^2) - d, which is <= |z|: the smooth C is never
    larger than the exact one, so a point it accepts is outside the rectangle (conservative).
    """
    nc, ec, a, b, alpha = (rect[k] for k in range(5))
    if isinstance(north, np.ndarray) or isinstance(nc, np.ndarray) or isinstance(north, float):
        cos, sin = np.cos, np.sin
    else:  # CasADi
        import casadi as ca

        cos, sin = ca.cos, ca.sin
    dn, de = north - nc, east - ec
    c, s = cos(alpha), sin(alpha)
    xr, yr = (c * dn + s * de) / a, (-s * dn + c * de) / b
    if smoothing > 0.0:
        d2 = smoothing**2
        return ((xr + yr) ** 2 + d2) ** 0.5 + ((xr - yr) ** 2 + d2) ** 0.5 - 2.0 - 2.0 * smoothing
    return abs(xr + yr) + abs(xr - yr) - 2.0


def constraint_value(rects: np.ndarray, north, east) -> np.ndarray:
    """The thesis obstacle function (3.13): < 0 exactly inside a rectangle (numpy, broadcasting
    points (m, 1) against rectangles (n,) to (m, n))."""
    return obstacle_function(rects.T, north, east)


def hull_points_ned(hull_body: np.ndarray, north, east, heading):
    """Hull vertices (body frame (P, 2)) at a pose, as lists of north and east values (numpy or
    CasADi): what the berth constraints check."""
    if isinstance(heading, (float, np.ndarray)):
        ns, es = body_to_ned(hull_body, north, east, heading)
        return list(np.moveaxis(ns, -1, 0)), list(np.moveaxis(es, -1, 0))
    return body_to_ned(hull_body, north, east, heading)


def berth_rectangles(
    obstacles: ObstacleSet, goal: np.ndarray, padding: float, margin: float, depth: float = 1.5
) -> np.ndarray:
    """One-sided rectangles behind the quay edges the docking relaxation narrowed, for the hull.

    A relaxed rectangle lets the vessel's centre come close to its quay edge, so the hull itself must
    be kept out of the land there: each such edge gets a rectangle `depth` deep on the land side
    (the side away from the goal) whose water-side face is `margin` off the edge line, spanning the
    edge's true length. The planner constrains every hull vertex to stay outside them.
    """
    out = []
    served = obstacles.relaxed_for or [goal[:2]] * len(obstacles.relaxed)
    for i, point in zip(obstacles.relaxed, served):
        r = obstacles.rects[i].copy()
        x, y = to_rect_frame(r[None, :], float(point[0]), float(point[1]))
        side = 1.0 if float(y[0]) >= 0.0 else -1.0  # the goal's (water) side of the edge line
        shift = side * (margin - depth)  # centre across the edge, in the rectangle's frame
        c, s = np.cos(r[ALPHA]), np.sin(r[ALPHA])
        r[NC] += -s * shift
        r[EC] += c * shift
        r[A] = max(r[A] - padding, 0.05)
        r[B] = depth
        out.append(r)
    return np.array(out).reshape(-1, 5)


def distance_to_rects(rects: np.ndarray, north, east) -> np.ndarray:
    """Euclidean distance [m] from points to rectangles (0 inside), broadcasting as above."""
    x, y = to_rect_frame(rects, north, east)
    dx = np.maximum(np.abs(x) - rects[:, A], 0.0)
    dy = np.maximum(np.abs(y) - rects[:, B], 0.0)
    return np.hypot(dx, dy)


def pairs_within(rects: np.ndarray, north: np.ndarray, east: np.ndarray, distance: float):
    """(point indices k, rectangle indices j) of every point within `distance` of a rectangle's
    axis-aligned bounding box: all the points within `distance` of each rectangle or inside it, and
    a few more, found with an STRtree instead of evaluating every point against every rectangle
    (a detour's 1000 nodes against a grown sector's 3500 rectangles)."""
    north, east = np.asarray(north, dtype=float).ravel(), np.asarray(east, dtype=float).ravel()
    if not len(rects) or not len(north):
        return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    if not np.isfinite(distance):
        k, j = np.indices((len(north), len(rects)))
        return k.ravel(), j.ravel()
    corners = rect_corners(rects)
    lo, hi = corners.min(axis=1) - distance, corners.max(axis=1) + distance
    tree = shapely.STRtree(shapely.points(north, east))
    j, k = tree.query(shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1]))
    return k, j


def rect_corners(rects: np.ndarray) -> np.ndarray:
    """(n, 4, 2) corner points [north, east] of each rectangle."""
    sx = np.array([1, -1, -1, 1])
    sy = np.array([1, 1, -1, -1])
    x = sx[None, :] * rects[:, A, None]
    y = sy[None, :] * rects[:, B, None]
    n, e = to_ned(x, y, rects[:, ALPHA, None])
    return np.stack([rects[:, NC, None] + n, rects[:, EC, None] + e], axis=-1)


FENCE_ID = "fence"  # the polygon id of the four rectangles walling the sector in


@dataclass
class ObstacleSet:
    """The rectangles of one planning problem and where they came from."""

    rects: np.ndarray  # (n, 5)
    polygon_ids: list[str]  # per rectangle; FENCE_ID for the four sector walls
    sector: tuple[float, float, float, float]  # north_min, north_max, east_min, east_max
    relaxed: list[int]  # indices of rectangles relaxed for docking
    relaxed_for: list = field(
        default_factory=list
    )  # per relaxed rectangle: the berth [north, east] it serves

    @property
    def n(self) -> int:
        return len(self.rects)

    def land_indices(self) -> np.ndarray:
        """Indices of the rectangles that stand for the map's land (the fence left out)."""
        return np.array([i for i, pid in enumerate(self.polygon_ids) if pid != FENCE_ID], dtype=int)

    def is_fence(self, i: int) -> bool:
        return self.polygon_ids[i] == FENCE_ID


def sector_box(points: np.ndarray, margin: float) -> tuple[float, float, float, float]:
    """Axis-aligned sector covering the points plus a margin [m]."""
    return (
        float(points[:, 0].min() - margin),
        float(points[:, 0].max() + margin),
        float(points[:, 1].min() - margin),
        float(points[:, 1].max() + margin),
    )


def fence_rectangles(sector, half_width: float) -> np.ndarray:
    """Four rectangles walling the sector in, their inner faces on the sector's edges."""
    n0, n1, e0, e1 = sector
    nm, em = 0.5 * (n0 + n1), 0.5 * (e0 + e1)
    ln, le = 0.5 * (n1 - n0) + 2 * half_width, 0.5 * (e1 - e0) + 2 * half_width
    return np.array(
        [
            [n0 - half_width, em, le, half_width, np.pi / 2],  # south wall, along east
            [n1 + half_width, em, le, half_width, np.pi / 2],  # north wall
            [nm, e0 - half_width, ln, half_width, 0.0],  # west wall, along north
            [nm, e1 + half_width, ln, half_width, 0.0],  # east wall
        ]
    )


def sector_obstacles(
    harbour: HarbourMap, sector, half_width: float = 3.0, padding: float = 3.0, everything: bool = False
) -> ObstacleSet:
    """Rectangles of every polygon edge that reaches into the sector, plus the fence.

    `everything=True` takes every edge of the whole map (the naive configuration of the benchmark).
    """
    n0, n1, e0, e1 = sector
    reach = half_width + padding
    area = box(n0 - reach, e0 - reach, n1 + reach, e1 + reach)
    rects, ids = [], []
    polys = harbour.polygons if everything else harbour.polygons_near(area, 0.0)
    for poly in polys:
        r = edge_rectangles(poly.vertices, half_width, padding)
        if not everything:
            mid_in = (r[:, NC] >= n0 - reach - r[:, A]) & (r[:, NC] <= n1 + reach + r[:, A])
            mid_in &= (r[:, EC] >= e0 - reach - r[:, A]) & (r[:, EC] <= e1 + reach + r[:, A])
            r = r[mid_in]
            if len(r):
                segs = rect_corners(r)
                hit = shapely.intersects(shapely.polygons(segs), area)
                r = r[hit]
        rects.append(r)
        ids += [poly.id] * len(r)
    rects.append(fence_rectangles(sector, half_width))
    ids += [FENCE_ID] * 4
    return ObstacleSet(np.vstack(rects), ids, tuple(sector), [])


def land_rectangles_around(
    harbour: HarbourMap, points: np.ndarray, margin: float = SECTOR_MARGIN_M
) -> np.ndarray:
    """The land's obstacle rectangles (thesis §3.2 defaults) in the sector around `points` ((K, 2)
    [north, east]), fence excluded: what the DNO metric and the map views measure against."""
    obs = sector_obstacles(harbour, sector_box(np.asarray(points, dtype=float), margin))
    return obs.rects[obs.land_indices()]


def relax_for_docking(obstacles: ObstacleSet, goal: np.ndarray, clearance: float, also=()) -> list[int]:
    """Shrink just the rectangles that hold the goal (and the states in `also`: a crossing's start
    moored at a berth), so that a berth at a quay can be reached or left.

    A berth is closer to its quay than the obstacle half-width, so the goal lies inside the band of
    the quay's edge rectangles. Only rectangles that contain the goal or come within `clearance`
    [m] of it are touched (they are within b + padding of the goal by construction); the rest of the
    map keeps its full width. A rectangle the goal faces gets its half-width b cut; one whose end
    padding holds the goal gets its length a cut, each so the goal keeps `clearance` to it. The hull
    itself is then checked by the verification against the true polygons. Returns the indices changed.
    """
    r = obstacles.rects
    changed, served = [], []
    for point in [goal, *also]:
        gn, ge = float(point[0]), float(point[1])
        x, y = to_rect_frame(r, gn, ge)
        near = distance_to_rects(r, gn, ge) < clearance
        for i in np.flatnonzero(near):
            if obstacles.is_fence(i) or int(i) in changed:
                continue
            if abs(y[i]) - clearance > 0.05:
                r[i, B] = abs(y[i]) - clearance  # the goal faces this edge: narrow the band
            elif abs(x[i]) - clearance > 0.05:
                r[i, A] = abs(x[i]) - clearance  # the goal is beyond the edge's end: cut the padding
            else:
                r[i, B] = 0.05  # the goal sits on the edge line itself: keep a sliver
            changed.append(int(i))
            served.append((gn, ge))
    obstacles.relaxed, obstacles.relaxed_for = changed, served
    return changed


RASTER_CELLS = 500_000  # bounding-box cells tested at once when rectangles are rasterised


SPARSE_SAMPLES = 8  # segments_free tests every 8th sample of a segment first
LAND_EDGE_CELLS = 3  # cells along a drawn land edge that are tested exactly (the fill errs by up to ~1.5)


class IllegalGrid:
    """Integer NED grid over the sector; True where a point is inside a rectangle or land.

    Stored as a boolean array, so a lookup is O(1) (the thesis used a set of illegal points).
    """

    def __init__(self, obstacles: ObstacleSet, harbour: HarbourMap | None = None, resolution: float = 1.0):
        n0, n1, e0, e1 = obstacles.sector
        self.res = resolution
        self.n0 = np.floor(n0)
        self.e0 = np.floor(e0)
        self.shape = (
            int(np.ceil((n1 - self.n0) / resolution)) + 1,
            int(np.ceil((e1 - self.e0) / resolution)) + 1,
        )
        grid = np.zeros(self.shape, dtype=bool)
        ns = self.n0 + resolution * np.arange(self.shape[0])
        es = self.e0 + resolution * np.arange(self.shape[1])
        self._mark_rectangles(grid, obstacles.rects, ns, es)
        if harbour is not None:  # land interiors, so no path starts or ends inside a polygon
            area = box(ns[0], es[0], ns[-1], es[-1])
            self._mark_land(
                grid, [poly.shape for poly in harbour.polygons_near(area, 0.0)], ns, es, resolution
            )
        grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = True
        self.illegal = grid

    @staticmethod
    def _mark_land(grid: np.ndarray, shapes: list, ns: np.ndarray, es: np.ndarray, res: float) -> None:
        """Mark the cells inside land: the polygons drawn with Pillow's polygon fill (scanlines in
        C), then every cell within LAND_EDGE_CELLS of an edge that no band holds already tested
        exactly with shapely (the fill is off by a cell or so along edges). The edge cells are
        Pillow's lines LAND_EDGE_CELLS wide either side of every ring and the squares of as many
        cells around its vertices (where straight lines leave a gap). The same cells as testing
        every cell with shapely (tested), 0.3 s -> 0.02 s on the whole bundled map; the lines cost
        a fraction of dilating and eroding the fill (0.09 s there)."""
        if not shapes:
            return
        from PIL import Image, ImageDraw

        def pixels(ring) -> list[tuple[float, float]]:  # (x, y) = (column, row) = (east, north) cells
            xy = np.asarray(ring.coords)
            return list(zip(((xy[:, 1] - es[0]) / res).tolist(), ((xy[:, 0] - ns[0]) / res).tolist()))

        size = (grid.shape[1], grid.shape[0])
        land, edges = Image.new("1", size, 0), Image.new("1", size, 0)
        draw_edges, vertices = ImageDraw.Draw(edges), []
        for shape in shapes:
            for poly in getattr(shape, "geoms", [shape]):
                for ring in (poly.exterior, *poly.interiors):
                    draw_edges.line(pixels(ring), fill=1, width=2 * LAND_EDGE_CELLS + 1)
                    vertices.append(np.asarray(ring.coords))
                if poly.interiors:  # its own image: a hole must not erase another polygon's land
                    own = Image.new("1", size, 0)
                    draw = ImageDraw.Draw(own)
                    draw.polygon(pixels(poly.exterior), fill=1)
                    for hole in poly.interiors:
                        draw.polygon(pixels(hole), fill=0)
                    land.paste(1, mask=own)
                else:
                    ImageDraw.Draw(land).polygon(pixels(poly.exterior), fill=1)
        drawn, edge = np.array(land, dtype=bool), np.array(edges, dtype=bool)
        xy = np.concatenate(vertices) if vertices else np.zeros((0, 2))
        k = np.arange(-LAND_EDGE_CELLS, LAND_EDGE_CELLS + 1)
        vi = np.rint((xy[:, 0] - ns[0]) / res).astype(np.int64)[:, None, None] + k[None, :, None]
        vj = np.rint((xy[:, 1] - es[0]) / res).astype(np.int64)[:, None, None] + k[None, None, :]
        vi, vj = np.broadcast_arrays(vi, vj)
        on = (vi >= 0) & (vi < grid.shape[0]) & (vj >= 0) & (vj < grid.shape[1])
        edge[vi[on], vj[on]] = True
        grid |= drawn & ~edge
        i, j = np.nonzero(edge & ~grid)
        n, e = ns[i], es[j]
        for shape in shapes:  # each polygon tests the edge cells in its bounding box
            bn0, be0, bn1, be1 = shape.bounds
            box_ = np.flatnonzero((n >= bn0) & (n <= bn1) & (e >= be0) & (e <= be1))
            if len(box_):
                hit = box_[shapely.contains_xy(shape, n[box_], e[box_])]
                grid[i[hit], j[hit]] = True

    @staticmethod
    def _mark_rectangles(grid: np.ndarray, rects: np.ndarray, ns: np.ndarray, es: np.ndarray) -> None:
        """Mark the cells inside any rectangle: on each grid row a rectangle crosses, the cells of
        the span where the row's line cuts it (and one more each side) are tested with the obstacle
        function, for every rectangle at once (in groups of about RASTER_CELLS, so memory stays
        bounded). A tilted band's span holds a fraction of its bounding box's cells."""
        if not len(rects):
            return
        corners = rect_corners(rects)
        i0 = np.searchsorted(ns, corners[:, :, 0].min(axis=1))
        i1 = np.searchsorted(ns, corners[:, :, 0].max(axis=1), side="right")
        rows = np.maximum(i1 - i0, 0)
        # one entry per (rectangle, grid row it crosses): the row's span of east over the 4 edges
        rect = np.repeat(np.arange(len(rects)), rows)
        row = i0[rect] + np.arange(len(rect)) - np.repeat(np.cumsum(rows) - rows, rows)
        n = ns[row][:, None]
        a, b = corners[rect], np.roll(corners[rect], -1, axis=1)  # edges a -> b
        dn = b[:, :, 0] - a[:, :, 0]
        crosses = (np.minimum(a[:, :, 0], b[:, :, 0]) <= n) & (n <= np.maximum(a[:, :, 0], b[:, :, 0]))
        # a level edge cuts at its first end; its second end is the next edge's first
        t = np.clip((n - a[:, :, 0]) / np.where(dn == 0.0, 1.0, dn), 0.0, 1.0)
        e_cut = a[:, :, 1] + t * (b[:, :, 1] - a[:, :, 1])
        e_lo = np.where(crosses, e_cut, np.inf).min(axis=1)
        e_hi = np.where(crosses, e_cut, -np.inf).max(axis=1)
        res = es[1] - es[0] if len(es) > 1 else 1.0
        j0 = np.searchsorted(es, e_lo - res)
        j1 = np.searchsorted(es, e_hi + res, side="right")
        cells = np.maximum(j1 - j0, 0)
        before = np.cumsum(cells) - cells  # cells of the spans ahead of each one
        start = 0
        while start < len(rect):
            end = max(int(np.searchsorted(before, before[start] + RASTER_CELLS, side="left")), start + 1)
            k = np.arange(start, end)
            start = end
            k = k[cells[k] > 0]
            if not len(k):
                continue
            owner = np.repeat(k, cells[k])  # one entry per cell of each span
            jj = j0[owner] + np.arange(len(owner)) - np.repeat(np.cumsum(cells[k]) - cells[k], cells[k])
            ii = row[owner]
            inside = obstacle_function(rects[rect[owner]].T, ns[ii], es[jj]) < 0.0
            grid[ii[inside], jj[inside]] = True

    def to_index(self, north: float, east: float) -> tuple[int, int]:
        return int(round((north - self.n0) / self.res)), int(round((east - self.e0) / self.res))

    def to_ned(self, i, j):
        return self.n0 + self.res * np.asarray(i), self.e0 + self.res * np.asarray(j)

    def legal(self, i: int, j: int) -> bool:
        return 0 <= i < self.shape[0] and 0 <= j < self.shape[1] and not self.illegal[i, j]

    def nearest_legal(self, north: float, east: float, max_dist: float = 3.0):
        """The legal grid point nearest to (north, east) within max_dist [m], or None."""
        i, j = self.to_index(north, east)
        best, best_d = None, np.inf
        k = int(np.ceil(max_dist / self.res)) + 1
        for di in range(-k, k + 1):
            for dj in range(-k, k + 1):
                if self.legal(i + di, j + dj):
                    n, e = self.to_ned(i + di, j + dj)
                    d = float(np.hypot(n - north, e - east))
                    if d < best_d and d <= max_dist:
                        best, best_d = (i + di, j + dj), d
        return best

    def segment_free(self, p: np.ndarray, q: np.ndarray, step: float = 0.25) -> bool:
        """True when every point of segment p-q (sampled every `step` m) rounds to a legal cell."""
        return bool(self.segments_free(p, np.asarray(q, dtype=float)[None, :], step)[0])

    def segments_free(self, p: np.ndarray, qs: np.ndarray, step: float = 0.25) -> np.ndarray:
        """segment_free(p, q) for each row q of qs (K, 2), in one vectorised pass; p is one start
        (2,) or one per segment (K, 2).

        Every SPARSE_SAMPLES-th sample is tested first: a segment with an illegal one among them is
        blocked for sure, and only the others get all their samples tested (the same answer; the
        waypoint reduction's far candidates are mostly blocked, and cheaply so)."""
        qs = np.asarray(qs, dtype=float)
        p = np.broadcast_to(np.asarray(p, dtype=float), qs.shape)
        d = qs - p
        n = np.maximum(np.ceil(np.hypot(d[:, 0], d[:, 1]) / step).astype(int), 1)  # samples per segment
        free = self._samples_free(p, d, n, np.arange(0, n.max() + 1, SPARSE_SAMPLES))
        if free.any():
            free[free] = self._samples_free(p[free], d[free], n[free], np.arange(n[free].max() + 1))
        return free

    def _samples_free(self, p: np.ndarray, d: np.ndarray, n: np.ndarray, ks: np.ndarray) -> np.ndarray:
        """Whether samples ks (of 0..n_k, the end for k > n_k) of segments p_k + s d_k round to legal cells."""
        s = np.minimum(ks[None, :] / n[:, None], 1.0)  # (K, M): k/n_k, then the end
        i = np.rint((p[:, :1] + s * d[:, :1] - self.n0) / self.res).astype(int)
        j = np.rint((p[:, 1:] + s * d[:, 1:] - self.e0) / self.res).astype(int)
        # a sample off the grid lands on its border, which is illegal (__init__): blocked either way
        i, j = np.clip(i, 0, self.shape[0] - 1), np.clip(j, 0, self.shape[1] - 1)
        return ~self.illegal[i, j].any(axis=1)
