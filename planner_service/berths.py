"""Berths in dock-map/1 (docs/design.md §9, docs/planner.md "Crossings"): where a ferry lies alongside a quay.

A berth names a quay polygon and one of its edges (vertex indices [i, j], adjacent), the side of the
ferry that lies alongside (port or starboard), the fenders' thickness and the moored pose: the hull
against the fenders at zero compression, i.e. the hull's side `fender_m` off the quay edge. The
pose is the map's statement for its ferry; `check_for_vessel` holds it against the vessel a plan
uses (the hull must not overlap land, nor lie off its quay edge). `approach_deg` is the direction
[deg, NED] a ferry comes in from (informative; the planner finds its own path).

The geometry the closed loop needs (edge line, water normal, fender) is `sim.berth.BerthGeometry`:
sim never reads a map.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely

from sim.berth import BerthGeometry
from sim.errors import InputError

SIDES = ("port", "starboard")
MAX_FENDER_M = 2.0
PARALLEL_TOLERANCE_DEG = 10.0  # the moored heading lies along the quay edge within this
MAX_OFF_EDGE_M = 10.0  # a moored centre farther than this from its edge line is not alongside it
OFF_EDGE_TOLERANCE_M = 0.5  # the vessel's hull may lie this much beyond fender_m off the edge


@dataclass(frozen=True)
class Berth:
    id: str
    name: str
    polygon: str  # the quay polygon's id
    edge: tuple[int, int]  # vertex indices of the quay edge
    side: str  # "port" | "starboard": the ferry's side towards the quay
    fender_m: float
    north: float  # the moored pose (map frame, metres, degrees)
    east: float
    heading_deg: float
    approach_deg: float
    a: tuple[float, float] = (0.0, 0.0)  # the edge's end points [north, east]
    b: tuple[float, float] = (0.0, 0.0)
    normal: tuple[float, float] = (0.0, 0.0)  # unit, from the edge into the water

    @property
    def moored_state(self) -> np.ndarray:
        """The SI state moored here, at rest."""
        return np.array([self.north, self.east, math.radians(self.heading_deg), 0.0, 0.0, 0.0])

    @property
    def geometry(self) -> BerthGeometry:
        return BerthGeometry(
            self.id,
            np.array(self.a),
            np.array(self.b),
            np.array(self.normal),
            self.fender_m,
            self.moored_state,
        )

    def to_json(self) -> dict:
        return {
            "id": self.id,
            "name": self.name,
            "polygon": self.polygon,
            "edge": list(self.edge),
            "side": self.side,
            "fender_m": self.fender_m,
            "moored": {"north": self.north, "east": self.east, "heading_deg": self.heading_deg},
            "approach_deg": self.approach_deg,
        }

    def info(self) -> dict:
        """What `dock map info --json` lists for a berth."""
        return {
            "id": self.id,
            "name": self.name,
            "north": self.north,
            "east": self.east,
            "heading_deg": self.heading_deg,
            "polygon": self.polygon,
            "side": self.side,
            "fender_m": self.fender_m,
            "quay_edge_m": float(math.dist(self.a, self.b)),
        }


def _number(value, where: str, lo: float, hi: float) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{where}: {value!r} is not a number") from None
    if not (math.isfinite(x) and lo <= x <= hi):
        raise InputError(f"{where}: {x:g} must be in [{lo:g}, {hi:g}]")
    return x


def parse_berths(items, polygons: dict, where: str) -> tuple[Berth, ...]:
    """Validate the map's `berths` list against its polygons (by id); errors name the berth."""
    if items is None:
        return ()
    if not isinstance(items, list):
        raise InputError(f"{where}: 'berths' must be a list")
    out, seen = [], set()
    for k, item in enumerate(items):
        if not isinstance(item, dict) or "id" not in item:
            raise InputError(f"{where}: berth #{k}: must be an object with an 'id'")
        bid = str(item["id"])
        if bid in seen:
            raise InputError(f"{where}: berth {bid}: duplicate id")
        seen.add(bid)
        out.append(_parse_berth(item, bid, polygons, f"{where}: berth {bid}"))
    return tuple(out)


def _parse_berth(item: dict, bid: str, polygons: dict, where: str) -> Berth:
    missing = [k for k in ("polygon", "edge", "side", "fender_m", "moored") if k not in item]
    if missing:
        raise InputError(f"{where}: lacks {', '.join(missing)}")
    poly = polygons.get(str(item["polygon"]))
    if poly is None:
        raise InputError(f"{where}: polygon {item['polygon']!r} is not in the map")
    edge = item["edge"]
    n = len(poly.vertices)
    if not (
        isinstance(edge, list) and len(edge) == 2 and all(isinstance(i, int) and 0 <= i < n for i in edge)
    ):
        raise InputError(f"{where}: edge must be two vertex indices of polygon {poly.id} (0..{n - 1})")
    i, j = edge
    if (j - i) % n not in (1, n - 1):
        raise InputError(
            f"{where}: edge [{i}, {j}] is not an edge of polygon {poly.id} (vertices not adjacent)"
        )
    if item["side"] not in SIDES:
        raise InputError(f"{where}: side {item['side']!r} must be port or starboard")
    moored = item["moored"]
    if not isinstance(moored, dict):
        raise InputError(f"{where}: moored must be an object with north, east, heading_deg")
    berth = Berth(
        id=bid,
        name=str(item.get("name", bid)),
        polygon=poly.id,
        edge=(i, j),
        side=item["side"],
        fender_m=_number(item["fender_m"], f"{where}: fender_m", 0.0, MAX_FENDER_M),
        north=_number(moored.get("north"), f"{where}: moored.north", -1e6, 1e6),
        east=_number(moored.get("east"), f"{where}: moored.east", -1e6, 1e6),
        heading_deg=_number(moored.get("heading_deg"), f"{where}: moored.heading_deg", -360, 360),
        approach_deg=_number(item.get("approach_deg", 0.0), f"{where}: approach_deg", -360, 360),
        a=tuple(float(c) for c in poly.vertices[i]),
        b=tuple(float(c) for c in poly.vertices[j]),
        normal=water_normal(poly, poly.vertices[i], poly.vertices[j]),
    )
    _check_alongside(berth, poly, where)
    return berth


def _check_alongside(berth: Berth, poly, where: str) -> None:
    """The moored pose lies in water, beside its edge (within its span), along it, on the stated side."""
    g = berth.geometry
    p = np.array([berth.north, berth.east])
    if poly.shape.contains(shapely.Point(*p)):
        raise InputError(
            f"{where}: the moored pose ({berth.north:.2f}, {berth.east:.2f}) lies on land (polygon {poly.id})"
        )
    along, off = g.along_and_off(p)
    if not (0.0 <= along <= g.length_m) or not (0.0 < off <= MAX_OFF_EDGE_M):
        raise InputError(
            f"{where}: the moored pose lies off its quay edge (along {along:.2f} m of {g.length_m:.2f} m, "
            f"{off:.2f} m off the edge line on the water side; needs 0 < off <= {MAX_OFF_EDGE_M:g} m)"
        )
    heading = math.radians(berth.heading_deg)
    fwd = np.array([math.cos(heading), math.sin(heading)])
    if abs(float(fwd @ g.tangent)) < math.cos(math.radians(PARALLEL_TOLERANCE_DEG)):
        raise InputError(f"{where}: the moored heading {berth.heading_deg:g} deg is not along the quay edge")
    if _quay_to_port(fwd, g.normal) != (berth.side == "port"):
        raise InputError(
            f"{where}: with heading {berth.heading_deg:g} deg the quay is not on the {berth.side} side"
        )


def check_for_vessel(params, harbour, berth: Berth) -> None:
    """Exit 2 when the vessel's (sim.vessel.VesselParams) hull at the moored pose overlaps land or
    lies off its quay edge."""
    from sim.vessel import hull_in_ned  # here: `dock map info` reads berths without the vessel model

    hull = shapely.Polygon(hull_in_ned(params, berth.north, berth.east, math.radians(berth.heading_deg)))
    for p in harbour.polygons_near(hull, 0.0):
        if p.shape.intersection(hull).area > 1e-4:
            raise InputError(
                f"berth {berth.id}: the hull moored there overlaps land (polygon {p.id}); "
                f"check the berth's moored pose against this vessel ({params.length_m:g} x {params.beam_m:g} m)"
            )
    gap = berth.geometry.hull_gap(hull)
    if gap > berth.fender_m + OFF_EDGE_TOLERANCE_M:
        raise InputError(
            f"berth {berth.id}: the hull moored there lies {gap:.2f} m off its quay edge (fenders {berth.fender_m:g} m; "
            f"at most {berth.fender_m + OFF_EDGE_TOLERANCE_M:g} m)"
        )


def find_berth(harbour, berth_id: str, option: str) -> Berth:
    """The map's berth with this id; exit 2 listing the map's berths when there is none."""
    for b in harbour.berths:
        if b.id == berth_id:
            return b
    known = ", ".join(b.id for b in harbour.berths) or "none"
    raise InputError(f"{option} {berth_id!r}: map {harbour.name} has no such berth (its berths: {known})")


def _quay_to_port(forward: np.ndarray, normal: np.ndarray) -> bool:
    """Whether the quay (behind the water normal) lies to port of a hull heading `forward` (NED:
    starboard is (-sin, cos) of the heading, port its opposite)."""
    port = np.array([forward[1], -forward[0]])
    return float(port @ -normal) > 0


def water_normal(poly, a, b) -> tuple[float, float]:
    """The unit normal of edge a->b pointing out of the polygon, into the water."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    t = (b - a) / np.linalg.norm(b - a)
    n = np.array([-t[1], t[0]])
    probe = shapely.Point(*(0.5 * (a + b) + 0.05 * n))
    n = -n if poly.shape.contains(probe) else n
    return float(n[0]), float(n[1])


def moored_pose_on_edge(poly, edge, side: str, fender_m: float, beam_m: float, along_m: float) -> dict:
    """The moored pose beside the polygon's edge [i, j]: the hull's side `fender_m` off it, the centre
    `along_m` from vertex i, heading along the edge with the quay on `side`. How the bundled berths
    were placed (maps/README.md)."""
    a, b = poly.vertices[edge[0]], poly.vertices[edge[1]]
    normal = np.array(water_normal(poly, a, b))
    tangent = (b - a) / np.linalg.norm(b - a)
    centre = a + along_m * tangent + (0.5 * beam_m + fender_m) * normal
    heading = math.atan2(tangent[1], tangent[0])
    if _quay_to_port(tangent, normal) != (side == "port"):
        heading += math.pi
    return {
        "north": round(float(centre[0]), 3),
        "east": round(float(centre[1]), 3),
        "heading_deg": round(math.degrees(math.remainder(heading, 2 * math.pi)), 2),
    }
