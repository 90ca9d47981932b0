"""Contact of the hull with land: a fender-like spring-damper so the hull never passes through a quay.

The hull is the octagon of `sim.vessel.hull_outline`. Where it overlaps a land polygon, each hull
vertex inside the land (and each land vertex inside the hull, for a pier corner against the side)
is pushed out along the normal of the touched edge with

    f = max(0, k * delta + c * delta_dot),    c = 2 * zeta * sqrt(k * m_eff)

(a Kelvin-Voigt contact: delta the penetration, delta_dot its rate; never pulling). The force acts
at that point, so a glancing contact also turns the hull.

Friction (Coulomb with stiction, the spring-anchored model of Cundall & Strack 1979 used in
discrete-element codes): a touching hull vertex is anchored where it first touched; along the
surface it feels f_t = -k_t s - c_t s_dot (s its slide from the anchor) while |f_t| <= mu_s f_n
(stuck: no creep under a steady load below the limit); beyond that it slips with |f_t| = mu_k f_n
and the anchor follows. mu_s = 0.5, mu_k = 0.4: rubber fenders on a steel hull, wet (PIANC WG33
(2002) gives 0.5-0.8 for rubber on steel; the low end, since wet); k_t = k and the same damping.
The anchors are the model's state: `load` is called once per physics step, in order.

Stiffness and damping (FenderModel), with their source: PIANC WG33 (2002), *Guidelines for the
design of fender systems*, sizes a fender to absorb the berthing energy E = 1/2 m v^2 within its
rated deflection. For milliAmpere (m11 = 2390 kg with added mass) at a 0.5 m/s impact, E = 300 J;
a small-craft rubber fender rated for about 5 cm gives k = m v^2 / d^2 ~ 2.4e5 N/m, so 2.5e5 N/m is
used. Rubber fenders return part of the energy: zeta = 0.3 (a coefficient of restitution of 0.37,
in the range of rubber fenders' hysteresis). An undamped spring stops a mass m arriving at v within
v * sqrt(m / k); damping only shortens that, and the thrusters pushing on (at most their total
thrust F) add F / k. `penetration_bound` is that sum with the larger of m11 and m22 (about 5 cm at
0.5 m/s; tested).

Events: a contact event starts when the hull touches land after being clear for at least
`CONTACT_MERGE_S` (the analytics count events in a log with the same rule); its impact speed is the
largest speed of a touching hull point towards the land at the first touching step; its penetration
the largest over the event.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.strtree import STRtree

from sim.frames import body_to_ned, hull_polygons
from sim.vessel import VesselParams, hull_outline

CONTACT_MERGE_S = 1.0  # touches closer in time than this are one event (simulator and analytics)


@dataclass(frozen=True)
class FenderModel:
    """The contact law; see the module docstring for the source of the numbers."""

    stiffness_n_per_m: float = 2.5e5
    damping_ratio: float = 0.3
    effective_mass_kg: float = 2390.0  # m11 of milliAmpere (with added mass)
    friction_static: float = 0.5
    friction_kinetic: float = 0.4

    @property
    def damping_n_s_per_m(self) -> float:
        return 2.0 * self.damping_ratio * math.sqrt(self.stiffness_n_per_m * self.effective_mass_kg)


def penetration_bound(
    params: VesselParams, impact_speed: float, fender: FenderModel = FenderModel()
) -> float:
    """The largest penetration [m] an impact at `impact_speed` can give (module docstring)."""
    m = max(params.M[0, 0], params.M[1, 1])
    return (
        impact_speed * math.sqrt(m / fender.stiffness_n_per_m)
        + float(params.max_thrust.sum()) / fender.stiffness_n_per_m
    )


@dataclass
class ContactEvent:
    t_start: float
    t_end: float
    north: float  # where the hull first touched
    east: float
    impact_speed: float  # m/s, hull point speed normal to the land at the first touch
    penetration: float  # m, the largest over the event


@dataclass
class _Touch:
    point: np.ndarray  # NED contact point
    normal: np.ndarray  # unit NED direction pushing the hull out of the land
    depth: float
    key: tuple | None = None  # (land part, hull vertex) of a hull vertex in the land: friction anchors


@dataclass
class LandContact:
    """The land polygons a hull can touch, with a spatial index, and the contact law.

    `polygons` are (K, 2) arrays of [north, east] vertices (sim never sees a map file: the caller
    passes the polygons). `region` (north_min, north_max, east_min, east_max) clips them to where the
    vessel can be: a quay that is a long polygon costs a distance computation per vertex, and
    clipping keeps the per-step checks cheap (the cut edges lie at the region's border, far from the
    track; see `around_track`).
    """

    params: VesselParams
    polygons: list[np.ndarray]
    fender: FenderModel = field(default_factory=FenderModel)
    region: tuple[float, float, float, float] | None = None

    def __post_init__(self) -> None:
        shapes = [shapely.Polygon(np.asarray(p, dtype=float)) for p in self.polygons]
        if self.region is not None:
            n0, n1, e0, e1 = self.region
            clip = shapely.box(n0, e0, n1, e1)
            parts = [shapely.intersection(s, clip) for s in shapes if s.intersects(clip)]
            shapes = [g for part in parts for g in getattr(part, "geoms", [part]) if g.geom_type == "Polygon"]
        self.shapes = [shapely.Polygon(s.exterior) for s in shapes if not s.is_empty]
        self.tree = STRtree(self.shapes)
        self.boundaries = [s.exterior for s in self.shapes]
        self.vertices = [np.asarray(s.exterior.coords)[:-1] for s in self.shapes]
        self.body = hull_outline(self.params)
        self.radius = float(np.hypot(self.body[:, 0], self.body[:, 1]).max())
        self.anchors: dict[tuple, np.ndarray] = {}  # friction: where each stuck hull vertex touched

    # --- geometry ------------------------------------------------------------------------------

    def hull(self, state) -> np.ndarray:
        return np.c_[body_to_ned(self.body, float(state[0]), float(state[1]), float(state[2]))]

    def clearance(self, state) -> float:
        """Distance [m] from the hull at `state` to the nearest land (0 when touching)."""
        if not self.shapes:
            return math.inf
        hull = shapely.Polygon(self.hull(state))
        idx, dist = self.tree.query_nearest(hull, return_distance=True, all_matches=False)
        return float(dist[0]) if len(dist) else math.inf

    def clearances(self, states: np.ndarray) -> np.ndarray:
        """Hull clearance at each state (6, K) (the simulation summary's min_clearance_m)."""
        if not self.shapes:
            return np.full(states.shape[1], np.inf)
        hulls = hull_polygons(self.body, states[0], states[1], states[2])
        (i_hull, _), dist = self.tree.query_nearest(hulls, return_distance=True, all_matches=False)
        out = np.full(states.shape[1], np.inf)
        np.minimum.at(out, i_hull, dist)
        return out

    def min_clearance(self, states: np.ndarray) -> float:
        """The smallest hull clearance over states (6, K), exactly, computing hull distances only
        where they can be smallest: a hull is never nearer land than its centre's distance less the
        hull radius, nor farther than its centre's distance."""
        if not self.shapes or states.shape[1] == 0:
            return math.inf
        _, centre = self.tree.query_nearest(
            shapely.points(states[:2].T), return_distance=True, all_matches=False
        )
        candidates = np.flatnonzero(centre <= centre.min() + self.radius)
        return float(self.clearances(states[:, candidates]).min())

    def touches(self, state) -> list[_Touch]:
        """Every penetrating point of the hull at `state`, with its push-out normal and depth."""
        corners = self.hull(state)
        hull = shapely.Polygon(corners)
        out = []
        for j in self.tree.query(hull, predicate="intersects"):
            land, ring = self.shapes[j], self.boundaries[j]
            inside = shapely.contains_xy(land, corners[:, 0], corners[:, 1])
            for i in np.flatnonzero(inside):
                p = corners[i]
                q = ring.interpolate(ring.project(shapely.Point(p)))
                normal = np.array([q.x - p[0], q.y - p[1]])
                depth = float(np.hypot(*normal))
                if depth > 1e-12:
                    out.append(_Touch(p, normal / depth, depth, (int(j), int(i))))
            verts = self.vertices[j]
            lo, hi = corners.min(axis=0), corners.max(axis=0)
            near = verts[np.all((verts >= lo) & (verts <= hi), axis=1)]
            if len(near):
                for p in near[shapely.contains_xy(hull, near[:, 0], near[:, 1])]:
                    q, depth = _nearest_on_ring(corners, p)
                    if depth > 1e-12:  # the hull must move so its side passes the land corner
                        out.append(_Touch(q, (p - q) / depth, depth))
        return out

    # --- the contact law -------------------------------------------------------------------------

    def load(self, state) -> tuple[np.ndarray, list[tuple[_Touch, float]]]:
        """Body-frame force [X, Y, N] of the land on the hull, and the touches with their normal
        approach speeds (m/s towards the land)."""
        touches = self.touches(state)
        if not touches:
            self.anchors.clear()
            return np.zeros(3), []
        k, c = self.fender.stiffness_n_per_m, self.fender.damping_n_s_per_m
        n0, e0, psi, u, v, r = (float(a) for a in state[:6])
        cs, sn = math.cos(psi), math.sin(psi)
        vn, ve = cs * u - sn * v, sn * u + cs * v
        fn = fe = mz = 0.0
        speeds, anchors = [], {}
        for t in touches:
            dn, de = t.point[0] - n0, t.point[1] - e0
            pv = np.array([vn - r * de, ve + r * dn])  # velocity of the hull point (omega x rho)
            approach = -float(pv @ t.normal)  # = d(depth)/dt
            f = max(0.0, k * t.depth + c * approach)
            force = f * t.normal
            if t.key is not None and f > 0.0:
                force = force + self._friction(t, pv, f, anchors)
            fn += force[0]
            fe += force[1]
            mz += dn * force[1] - de * force[0]
            speeds.append((t, approach))
        self.anchors = anchors
        return np.array([cs * fn + sn * fe, -sn * fn + cs * fe, mz]), speeds

    def _friction(self, t: _Touch, point_velocity: np.ndarray, f_normal: float, anchors: dict) -> np.ndarray:
        """The tangential force [N, NED] at a touching hull vertex (module docstring), updating its anchor."""
        fm = self.fender
        tangent = np.array([-t.normal[1], t.normal[0]])
        anchor = self.anchors.get(t.key, t.point)
        slide = float((t.point - anchor) @ tangent)
        f_t = -fm.stiffness_n_per_m * slide - fm.damping_n_s_per_m * float(point_velocity @ tangent)
        if abs(f_t) > fm.friction_static * f_normal:  # slips: the anchor follows at the kinetic limit
            f_t = math.copysign(fm.friction_kinetic * f_normal, f_t)
            anchor = t.point + (f_t / fm.stiffness_n_per_m) * tangent
        anchors[t.key] = anchor
        return f_t * tangent

    def reach(self, state, dt: float) -> float:
        """A bound on how far any hull point can move in `dt` from `state` (with 0.5 m/s of
        headroom for acceleration): land farther than this cannot be touched within the period."""
        speed = math.hypot(float(state[3]), float(state[4])) + abs(float(state[5])) * self.radius
        return 2.0 * (speed + 0.5) * dt + 0.02


def around_track(points: np.ndarray, margin_m: float = 100.0) -> tuple[float, float, float, float]:
    """A `LandContact.region` holding every point (K, 2) [north, east] with `margin_m` to spare."""
    lo, hi = points.min(axis=0) - margin_m, points.max(axis=0) + margin_m
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


def _nearest_on_ring(corners: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, float]:
    """Nearest point to p on the closed polygon `corners` (K, 2), and its distance."""
    a, b = corners, np.roll(corners, -1, axis=0)
    ab = b - a
    s = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    q = a + s[:, None] * ab
    d = np.hypot(*(q - p).T)
    k = int(d.argmin())
    return q[k], float(d[k])


class ContactRecorder:
    """Turns per-step touches into events (CONTACT_MERGE_S rule) and keeps the worst values."""

    def __init__(self):
        self.events: list[ContactEvent] = []
        self.last_touch_t = -math.inf
        self.max_penetration = 0.0

    def record(self, t: float, speeds: list) -> None:
        if not speeds:
            return
        depth = max(s[0].depth for s in speeds)
        self.max_penetration = max(self.max_penetration, depth)
        if t - self.last_touch_t >= CONTACT_MERGE_S:
            touch, approach = max(speeds, key=lambda s: s[1])
            self.events.append(
                ContactEvent(
                    t, t, float(touch.point[0]), float(touch.point[1]), max(float(approach), 0.0), depth
                )
            )
        ev = self.events[-1]
        ev.t_end, ev.penetration = t, max(ev.penetration, depth)
        self.last_touch_t = t
