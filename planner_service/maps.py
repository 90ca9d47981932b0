"""Harbour maps: land polygons in a local NED frame (docs/design.md §3, §5).

Two inputs are read, detected by content: the project's map JSON (polygons of [north, east]
vertices) and GeoJSON in lon/lat, converted to NED at a given origin with pymap3d (the tangent
plane, as milliAmpere's `piren` frame is defined). Shapely geometries use x = north, y = east.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import Point, Polygon, box
from shapely.strtree import STRtree
from shapely.validation import explain_validity

from planner_service import PIREN_ORIGIN  # noqa: F401 - the maps' default frame
from planner_service.berths import parse_berths
from sim.errors import InputError, field_error, parse_json, read_text
from sim.provenance import sha256_bytes

MAP_FORMAT = "dock-map/1"
KINDS = ("land", "quay", "pontoon", "vessel")


@dataclass(frozen=True, eq=False)
class LandPolygon:
    id: str
    kind: str
    vertices: np.ndarray  # (k, 2) [north, east], not closed

    def __eq__(self, other) -> bool:
        return (
            isinstance(other, LandPolygon)
            and (self.id, self.kind) == (other.id, other.kind)
            and np.array_equal(self.vertices, other.vertices)
        )

    __hash__ = None

    @cached_property
    def shape(self) -> Polygon:
        return Polygon(self.vertices)


@dataclass(frozen=True)
class HarbourMap:
    name: str
    frame: str
    origin: tuple[float, float]  # lat, lon [deg]
    polygons: tuple[LandPolygon, ...]
    provenance: dict = field(default_factory=dict, compare=False)
    sha256: str = field(default="", compare=False)
    berths: tuple = ()  # planner_service.berths.Berth, docs/design.md §9

    @cached_property
    def _tree(self) -> STRtree:
        return STRtree([p.shape for p in self.polygons])

    def polygon_at(self, north: float, east: float) -> LandPolygon | None:
        """The land polygon containing the point, if any."""
        pt = Point(north, east)
        for idx in self._tree.query(pt, predicate="intersects"):
            return self.polygons[int(idx)]
        return None

    def nearest(self, north: float, east: float) -> tuple[LandPolygon, float]:
        """The nearest land polygon and the distance [m] to its boundary (0 inside)."""
        pt = Point(north, east)
        idx = int(self._tree.nearest(pt))
        return self.polygons[idx], float(self.polygons[idx].shape.distance(pt))

    def polygons_near(self, geometry, distance: float) -> list[LandPolygon]:
        """Polygons within `distance` of a shapely geometry."""
        idx = self._tree.query(geometry, predicate="dwithin", distance=distance)
        return [self.polygons[int(i)] for i in sorted(idx)]

    def nearest_polygon(self, geometry) -> LandPolygon:
        """The land polygon nearest a shapely geometry."""
        return self.polygons[int(self._tree.nearest(geometry))]

    def clearance(self, geometry) -> tuple[float, str]:
        """Distance [m] from a shapely geometry to the nearest land and that polygon's id."""
        idx = int(self._tree.nearest(geometry))
        poly = self.polygons[idx]
        return float(poly.shape.distance(geometry)), poly.id

    @cached_property
    def extent(self) -> tuple[float, float, float, float]:
        """north_min, north_max, east_min, east_max of every vertex [m]."""
        allv = np.concatenate([p.vertices for p in self.polygons])
        return (
            float(allv[:, 0].min()),
            float(allv[:, 0].max()),
            float(allv[:, 1].min()),
            float(allv[:, 1].max()),
        )

    @cached_property
    def _derived(self) -> dict:  # geometry computed from the polygons, by key
        return {}

    def water_parts(self, band_m: float) -> list:
        """The connected pieces of water inside the extent once every polygon is grown by `band_m`
        (the planner's obstacle band): two points in different pieces cannot be joined by a path
        that keeps out of the band. Computed once per band width (~0.05 s for the bundled map)."""
        if band_m not in self._derived:
            n0, n1, e0, e1 = self.extent
            land = shapely.unary_union([p.shape.buffer(band_m, quad_segs=2) for p in self.polygons])
            water = box(n0, e0, n1, e1).difference(land)
            self._derived[band_m] = list(getattr(water, "geoms", [water]))
        return self._derived[band_m]

    def simplified(self, tolerance_m: float) -> tuple[HarbourMap, int]:
        """This map with every polygon simplified (shapely, topology-preserving) to `tolerance_m`,
        and the number of edges that removed. The planner's obstacles come from it (the 3 m band
        absorbs the tolerance); the verification keeps the true polygons. Cached per tolerance."""
        key = ("simplified", tolerance_m)
        if key not in self._derived:
            polys, removed = [], 0
            for p in self.polygons:
                simple = p.shape.simplify(tolerance_m, preserve_topology=True)
                v = np.asarray(simple.exterior.coords)[:-1] if isinstance(simple, Polygon) else p.vertices
                if len(v) < 3 or not Polygon(v).is_valid:
                    v = p.vertices
                removed += len(p.vertices) - len(v)
                polys.append(LandPolygon(p.id, p.kind, v))
            self._derived[key] = (replace(self, polygons=tuple(polys)), removed)
        return self._derived[key]

    def info(self) -> dict:
        allv = np.concatenate([p.vertices for p in self.polygons])
        return {
            "name": self.name,
            "frame": self.frame,
            "origin": {"lat": self.origin[0], "lon": self.origin[1]},
            "polygons": len(self.polygons),
            "vertices": int(len(allv)),
            "extent": {
                "north_min": float(allv[:, 0].min()),
                "north_max": float(allv[:, 0].max()),
                "east_min": float(allv[:, 1].min()),
                "east_max": float(allv[:, 1].max()),
            },
            "land_area_m2": float(sum(p.shape.area for p in self.polygons)),
            "kinds": {k: sum(p.kind == k for p in self.polygons) for k in KINDS},
            "berths": [b.info() for b in self.berths],
            "sha256": self.sha256,
        }


# --- validation --------------------------------------------------------------------------------


def make_polygon(pid: str, kind: str, vertices, where: str) -> LandPolygon:
    """Validate one polygon's vertices and build it; errors name the polygon and the reason."""
    try:
        v = np.asarray(vertices, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{where}: polygon {pid}: vertices must be [north, east] number pairs") from None
    if v.ndim != 2 or v.shape[1] != 2:
        raise InputError(f"{where}: polygon {pid}: vertices must be [north, east] pairs")
    if not np.isfinite(v).all():
        raise InputError(f"{where}: polygon {pid}: vertex coordinates contain NaN or inf")
    if len(v) >= 2 and np.array_equal(v[0], v[-1]):
        v = v[:-1]  # a duplicated closing vertex is accepted
    if len(v) < 3:
        raise InputError(f"{where}: polygon {pid}: has {len(v)} distinct vertices, needs at least 3")
    if kind not in KINDS:
        raise InputError(f"{where}: polygon {pid}: kind {kind!r} is not one of {', '.join(KINDS)}")
    poly = LandPolygon(pid, kind, v)
    if not poly.shape.is_valid:
        raise InputError(f"{where}: polygon {pid}: invalid geometry ({explain_validity(poly.shape)})")
    if poly.shape.area <= 0.0:
        raise InputError(f"{where}: polygon {pid}: has zero area")
    return poly


# --- reading and writing -----------------------------------------------------------------------


def load_map(path: str | Path, origin: tuple[float, float] | None = None) -> HarbourMap:
    """Load a project map JSON or a lon/lat GeoJSON file (by content, not by extension).

    GeoJSON is converted to NED at `origin` (default: the `piren` origin).
    """
    path = Path(path)
    return parse_map_text(read_text(path, "map file"), str(path), origin)


def parse_map_text(text: str, where: str, origin: tuple[float, float] | None = None) -> HarbourMap:
    """A map from JSON text (project map JSON or GeoJSON); `where` names it in errors."""
    doc = parse_json(text, where)
    digest = sha256_bytes(text.encode())
    if isinstance(doc, dict) and doc.get("type") == "FeatureCollection":
        return from_geojson(doc, where, origin or PIREN_ORIGIN, sha256=digest)
    if not isinstance(doc, dict) or "polygons" not in doc:
        raise InputError(f"{where}: neither a map JSON (no 'polygons') nor a GeoJSON FeatureCollection")
    return _from_map_json(doc, where, digest)


def _from_map_json(doc: dict, where: str, digest: str) -> HarbourMap:
    frame = doc.get("frame") or {}
    if not isinstance(frame, dict):
        raise InputError(f"{where}: frame must be an object with name and origin")
    try:
        origin = (float(frame["origin"]["lat"]), float(frame["origin"]["lon"]))
    except (KeyError, TypeError, ValueError):
        raise InputError(f"{where}: frame.origin must hold numeric lat and lon") from None
    if not (
        math.isfinite(origin[0])
        and math.isfinite(origin[1])
        and abs(origin[0]) <= 90
        and abs(origin[1]) <= 180
    ):
        raise InputError(
            f"{where}: frame.origin {origin}: latitude must be in [-90, 90], longitude in [-180, 180]"
        )
    if not isinstance(doc["polygons"], list) or not doc["polygons"]:
        raise InputError(f"{where}: 'polygons' must be a non-empty list")
    polys, seen = [], set()
    for k, p in enumerate(doc["polygons"]):
        if not isinstance(p, dict) or "vertices" not in p:
            raise InputError(f"{where}: polygon #{k}: must be an object with 'vertices'")
        pid = str(p.get("id", f"#{k}"))
        if pid in seen:
            raise InputError(f"{where}: polygon {pid}: duplicate id")
        seen.add(pid)
        polys.append(make_polygon(pid, str(p.get("kind", "land")), p["vertices"], where))
    return HarbourMap(
        name=str(doc.get("name", Path(where).stem)),
        frame=str(frame.get("name", "ned")),
        origin=origin,
        polygons=tuple(polys),
        provenance=_provenance(doc.get("provenance", {}), where),
        sha256=digest,
        berths=parse_berths(doc.get("berths"), {p.id: p for p in polys}, where),
    )


def with_berths(harbour: HarbourMap, items, where: str) -> HarbourMap:
    """The map with these berths (dock-map/1 `berths` objects), validated against its polygons."""
    return replace(harbour, berths=parse_berths(items, {p.id: p for p in harbour.polygons}, where))


def _provenance(value, where: str) -> dict:
    if not isinstance(value, dict):
        raise InputError(f"{where}: provenance must be an object, got {type(value).__name__}")
    return dict(value)


def classify(poly: Polygon) -> str:
    """Heuristic kind for imported polygons: big areas are land, small rectangles are pontoons."""
    if poly.area >= 20_000.0:
        return "land"
    if len(poly.exterior.coords) - 1 == 4:
        return "pontoon"
    return "quay"


def from_geojson(
    doc: dict,
    where: str,
    origin: tuple[float, float] = PIREN_ORIGIN,
    crop: tuple[float, float, float, float] | None = None,
    name: str | None = None,
    frame: str = "piren",
    sha256: str = "",
) -> HarbourMap:
    """Convert GeoJSON polygons (lon/lat) to NED at `origin`, optionally cropped.

    `crop` = (north_min, north_max, east_min, east_max); polygons are clipped to it, so a large land
    mass becomes the part of it inside the working area.
    """
    from pymap3d import geodetic2ned  # here: reading a map JSON does not need it (start-up)

    lat0, lon0 = origin
    polys = []
    features = doc.get("features", [])
    if not isinstance(features, list):
        raise InputError(f"{where}: 'features' must be a list, got {type(features).__name__}")
    for k, feat in enumerate(features):
        if not isinstance(feat, dict):
            raise InputError(f"{where}: feature #{k}: must be an object, got {type(feat).__name__}")
        geom = feat.get("geometry") or {}
        props = feat.get("properties") or {}
        if not isinstance(geom, dict) or not isinstance(props, dict):
            raise InputError(f"{where}: feature #{k}: geometry and properties must be objects")
        base = str(props.get("id", props.get("index", k)))
        if geom.get("type") not in ("Polygon", "MultiPolygon"):
            continue
        coords = geom.get("coordinates")
        try:
            rings = [coords[0]] if geom["type"] == "Polygon" else [c[0] for c in coords]
        except (TypeError, IndexError, KeyError):
            raise InputError(
                f"{where}: feature {base}: {geom['type']} needs non-empty 'coordinates'"
            ) from None
        for j, ring in enumerate(rings):
            pid = base if len(rings) == 1 else f"{base}.{j}"
            try:
                ll = np.asarray(ring, dtype=float)
            except (TypeError, ValueError):
                ll = np.zeros((0, 0))
            if ll.ndim != 2 or ll.shape[1] < 2 or not np.isfinite(ll).all():
                raise InputError(f"{where}: feature {pid}: coordinates must be finite lon/lat pairs")
            if len(ll) < 4:
                raise InputError(
                    f"{where}: feature {pid}: a ring needs at least 4 positions (closed), has {len(ll)}"
                )
            if (np.abs(ll[:, 1]) > 90.0).any() or (np.abs(ll[:, 0]) > 180.0).any():
                raise InputError(
                    f"{where}: feature {pid}: latitude must be in [-90, 90] and longitude in "
                    "[-180, 180] degrees"
                )
            n, e, _ = geodetic2ned(ll[:, 1], ll[:, 0], 0.0, lat0, lon0, 0.0)
            shape = Polygon(np.c_[n, e])
            if not shape.is_valid:
                raise InputError(f"{where}: feature {pid}: invalid geometry ({explain_validity(shape)})")
            parts = [shape]
            if crop is not None:
                clipped = shapely.clip_by_rect(shape, crop[0], crop[2], crop[1], crop[3])
                parts = [g for g in getattr(clipped, "geoms", [clipped]) if g.geom_type == "Polygon"]
                parts = [g for g in parts if not g.is_empty and g.area > 0.0]
            for i, part in enumerate(parts):
                if crop is not None:
                    part = shapely.set_precision(part, 0.001)  # mm grid keeps clipped rings valid
                for sub in getattr(part, "geoms", [part]):
                    if sub.is_empty or sub.area <= 0.0:
                        continue
                    sid = pid if len(parts) == 1 else f"{pid}-{i}"
                    coords = np.round(np.asarray(sub.exterior.coords)[:-1], 3)
                    polys.append(make_polygon(sid, classify(sub), coords, where))
    if not polys:
        raise InputError(f"{where}: no polygons (inside the crop)")
    return HarbourMap(
        name=name or Path(where).stem,
        frame=frame,
        origin=(lat0, lon0),
        polygons=tuple(polys),
        provenance={
            "source": where,
            "source_credit": doc.get("source", ""),
            "crop_n_n_e_e_m": list(crop) if crop else None,
        },
        sha256=sha256,
    )


def map_to_json(m: HarbourMap) -> dict:
    return {
        "format": MAP_FORMAT,
        "name": m.name,
        "frame": {"name": m.frame, "origin": {"lat": m.origin[0], "lon": m.origin[1]}},
        "provenance": m.provenance,
        "polygons": [
            {"id": p.id, "kind": p.kind, "vertices": [[float(a), float(b)] for a, b in p.vertices]}
            for p in m.polygons
        ],
        **({"berths": [b.to_json() for b in m.berths]} if m.berths else {}),
    }


def save_map(m: HarbourMap, path: str | Path) -> None:
    """Write the project map JSON atomically (no half-written file on failure)."""
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(map_to_json(m), separators=(",", ":")) + "\n")
    tmp.replace(path)


def parse_origin(text: str) -> tuple[float, float]:
    try:
        lat, lon = (float(x) for x in text.split(","))
    except ValueError:
        raise field_error("origin", f"{text!r}: expected LAT,LON in degrees") from None
    if not (math.isfinite(lat) and math.isfinite(lon) and -90 <= lat <= 90 and -180 <= lon <= 180):
        raise field_error("origin", f"{text!r}: latitude must be in [-90, 90], longitude in [-180, 180]")
    return lat, lon
