"""Reachable start/goal pairs drawn with a fixed seed over the water of the whole bundled map.

Transit goals lie in open water (>= 8 m from land); a third of the goals are berths: 1.6-2.2 m off
a straight stretch (>= 12 m) of a polygon edge, heading along it, the hull clear of land. Start and
goal are 50-400 m apart, with random headings, in the same water (the water the planner's obstacle
bands leave open). Used by benchmarks/plan_bench.py.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.geometry import Point, Polygon, box

from planner_service.maps import HarbourMap
from sim.vessel import VesselParams, hull_in_ned


def _open_water(harbour: HarbourMap, band_m: float):
    land = shapely.unary_union([p.shape for p in harbour.polygons])
    n0, e0, n1, e1 = land.bounds
    return box(n0, e0, n1, e1).difference(land.buffer(band_m))


def _berth(rng, harbour: HarbourMap, params: VesselParams, land):
    """A goal beside a straight quay edge, or None when the draw does not fit."""
    poly = harbour.polygons[rng.integers(len(harbour.polygons))]
    v = poly.vertices
    k = rng.integers(len(v) - 1)
    a, b = v[k], v[(k + 1) % len(v)]
    seg = b - a
    length = float(np.hypot(*seg))
    if length < 12.0:
        return None
    t = seg / length
    normal = np.array([-t[1], t[0]])
    mid = a + seg * rng.uniform(0.3, 0.7)
    for side in (1.0, -1.0):
        off = rng.uniform(1.6, 2.2)
        p = mid + side * off * normal
        if harbour.polygon_at(*p) is not None:
            continue
        heading = math.atan2(t[1], t[0]) + (math.pi if rng.random() < 0.5 else 0.0)
        hull = Polygon(hull_in_ned(params, p[0], p[1], heading))
        if land.distance(hull) < 0.3 or land.distance(Point(*p)) < 0.5 * params.beam_m + 0.2:
            continue
        return np.array([p[0], p[1], heading, 0, 0, 0.0])
    return None


def harbour_pairs(harbour: HarbourMap, params: VesselParams, n: int = 40, seed: int = 20201) -> list[dict]:
    rng = np.random.default_rng(seed)
    land = shapely.unary_union([p.shape for p in harbour.polygons])
    water = _open_water(harbour, 8.0)
    passable = _open_water(harbour, 3.0)  # the planner's 3 m obstacle band
    parts = list(getattr(passable, "geoms", [passable]))
    n0, e0, n1, e1 = water.bounds
    pairs = []
    while len(pairs) < n:
        docking = len(pairs) % 3 == 2
        if docking:
            goal = _berth(rng, harbour, params, land)
            if goal is None:
                continue
        else:
            g = np.array([rng.uniform(n0, n1), rng.uniform(e0, e1)])
            if not water.contains(Point(*g)):
                continue
            goal = np.array([g[0], g[1], rng.uniform(-math.pi, math.pi), 0, 0, 0.0])
        d, bearing = rng.uniform(50.0, 400.0), rng.uniform(-math.pi, math.pi)
        s = goal[:2] + d * np.array([math.cos(bearing), math.sin(bearing)])
        if not water.contains(Point(*s)):
            continue
        # the goal may sit inside the band (a berth): judge its water by its nearest passable part
        part_s = next((p for p in parts if p.contains(Point(*s))), None)
        part_g = min(parts, key=lambda p: p.distance(Point(*goal[:2])))
        if part_s is None or part_s is not part_g or part_g.distance(Point(*goal[:2])) > 3.0:
            continue
        start = np.array([s[0], s[1], rng.uniform(-math.pi, math.pi), 0, 0, 0.0])
        pairs.append({"start": start, "goal": goal, "docking": docking, "distance_m": d})
    return pairs
