"""The distance between the ferry's hull and other vessels', their safety domains, and the traffic
metrics (docs/design.md §9) from planned, simulated or logged motion.

A vessel's hull is a length x beam rectangle centred on its position, along its course; the
ferry's is its hull outline (sim.vessel.hull_outline) placed by sim.frames.body_to_ned.
"""

from __future__ import annotations

import math

import numpy as np

from sim.frames import hull_polygons
from sim.traffic.vessels import TrafficVessel

UNCERTAINTY_SIGMAS = 2.0
UNCERTAINTY_CAP_M = 6.0  # the inflation's cap: a long horizon's 2 sigma would close the canal (a stopped
# boat's report 6 min ahead: +40 m), and what lies that far ahead is re-planned long before


def domain_radius(v: TrafficVessel, t_unix: np.ndarray, safety_radius_m: float) -> np.ndarray:
    """(n,) the radius [m] of a vessel's safety domain about its centre at the times: its hull's
    circle, the safety radius and its prediction's uncertainty (2 sigma, capped)."""
    return v.radius_m + safety_radius_m + np.minimum(UNCERTAINTY_SIGMAS * v.sigma(t_unix), UNCERTAINTY_CAP_M)


def traffic_polygons(vessel: TrafficVessel, t_unix: np.ndarray):
    """The vessel's hull rectangles at the times (shapely polygons, (n,))."""
    a, b = vessel.length_m / 2.0, vessel.beam_m / 2.0
    pos = vessel.position(t_unix)
    return hull_polygons(np.array([[a, -b], [a, b], [-a, b], [-a, -b]]), pos[:, 0], pos[:, 1], vessel.course(t_unix))


def hull_distances(hull_body: np.ndarray, poses: np.ndarray, t_unix: np.ndarray, vessels) -> np.ndarray:
    """(n_vessels, n) the distance [m] from the ferry's hull to each vessel's hull (0 when they
    touch or overlap) at the poses (3, n) and times (n,)."""
    import shapely

    own = hull_polygons(hull_body, poses[0], poses[1], poses[2])
    return np.array([shapely.distance(own, traffic_polygons(v, t_unix)) for v in vessels]).reshape(
        len(vessels), -1
    )


def traffic_metrics(distances: np.ndarray, t_s: np.ndarray, safety_radius_m: float) -> dict:
    """docs/design.md §9's traffic metrics from hull distances (n_vessels, n) at times `t_s` (n,):
    `min_vessel_distance_m` (None without vessels), `safety_domain_time_s` (time with any vessel
    closer than the safety radius, by the sample intervals) and `vessel_contacts` (times a hull
    came to touch another vessel's: entries into distance 0, per vessel)."""
    if distances.size == 0:
        return {"min_vessel_distance_m": None, "safety_domain_time_s": 0.0, "vessel_contacts": 0}
    nearest = distances.min(axis=0)
    dt = np.diff(t_s, append=t_s[-1]) if len(t_s) > 1 else np.zeros(1)
    touching = distances <= 0.0
    entries = touching & ~np.concatenate([np.zeros((len(distances), 1), bool), touching[:, :-1]], axis=1)
    return {
        "min_vessel_distance_m": float(nearest.min()),
        "safety_domain_time_s": float(dt[nearest < safety_radius_m].sum()),
        "vessel_contacts": int(entries.sum()),
    }


def observed_vessels(messages) -> list[tuple[TrafficVessel, np.ndarray]]:
    """Vessels seen on a tracked-vessels topic (docs/design.md §9 VesselArray: `id`, `north`, `east`,
    `course`, `length`, `beam`): [(vessel, its samples' times (n,) [s])] from `messages` =
    [(t_s, [vessel dicts])]; each as a track of its positions and courses (size as last seen)."""
    by_id: dict[str, list] = {}
    for t, vessels in messages:
        for v in vessels:
            by_id.setdefault(str(v["id"]), []).append((float(t), v))
    out = []
    for vid, samples in by_id.items():
        samples.sort(key=lambda s: s[0])
        times = np.array([s[0] for s in samples])
        keep = np.r_[True, np.diff(times) > 0]  # one sample per time
        track = np.array([[t, s["north"], s["east"]] for (t, s) in samples])[keep]
        last = samples[-1][1]
        length, beam = max(float(last["length"]), 0.5), max(float(last["beam"]), 0.3)
        course = np.array([float(s["course"]) for _, s in samples])[keep]
        out.append(
            (TrafficVessel(vid, length, min(beam, length), track=track, track_course=course), times[keep])
        )
    return out


def seen_mask(sample_times: np.ndarray, t_s: np.ndarray, max_gap_s: float = 200.0) -> np.ndarray:
    """(n,) bool: the times `t_s` within `max_gap_s` of the nearest sample, inside the samples' span."""
    k = np.clip(np.searchsorted(sample_times, t_s), 1, max(len(sample_times) - 1, 1))
    near = np.minimum(
        np.abs(t_s - sample_times[k - 1]), np.abs(sample_times[np.minimum(k, len(sample_times) - 1)] - t_s)
    )
    return (t_s >= sample_times[0] - 1e-9) & (t_s <= sample_times[-1] + 1e-9) & (near <= max_gap_s)


def tracked_metrics(hull_body, t_s: np.ndarray, poses: np.ndarray, messages, safety_radius_m: float,
                    max_gap_s: float = 200.0) -> dict:  # fmt: skip
    """The traffic metrics (`traffic_metrics`) of a run from a tracked-vessels topic's `messages`
    [(t_s, [VesselState dicts])] on the poses' clock: each vessel counts where it was seen within
    `max_gap_s` (a track that ends, or a stale one, is not extrapolated)."""
    rows = []
    for vessel, times in observed_vessels(messages):
        d = np.full(len(t_s), np.inf)
        seen = seen_mask(times, t_s, max_gap_s)
        if seen.any():
            d[seen] = hull_distances(hull_body, poses[:, seen], t_s[seen], [vessel])[0]
        rows.append(d)
    out = traffic_metrics(np.array(rows).reshape(len(rows), len(t_s)), t_s, safety_radius_m)
    if out["min_vessel_distance_m"] is not None and not math.isfinite(out["min_vessel_distance_m"]):
        out["min_vessel_distance_m"] = None  # vessels on the topic, none while the run had a pose
    return out
