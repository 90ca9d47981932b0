"""Berthing metrics (docs/design.md §7b) from pose, body velocity and the map, so real logs get them too.

- `contacts`: events where the hull outline touches a land polygon (clearance 0), a new event after
  at least sim.contact.CONTACT_MERGE_S clear (the simulator counts its /sim/contact events alike).
- `impact_speed_max_mps`: the largest speed of the hull towards the land at the last sample before
  each contact: the velocity of the hull point nearest the land (from u, v, r) along the direction
  to the nearest land point. 0 when there is no contact.
- `berthing_speed_mps`: that speed when the clearance first drops below BERTH_APPROACH_M, for a run
  that ends at a quay (final clearance below BERTH_END_M); unavailable otherwise.

Threshold reported against: BERTHING_SPEED_LIMIT_MPS = 0.3 m/s. PIANC WG33 (2002), *Guidelines for
the design of fender systems*, Fig. 4.2.1 (after Brolsma et al. 1977), gives design berthing speeds
of about 0.1-0.3 m/s for small vessels in sheltered water with an easy approach; we take the upper
end. A contact below it is a gentle one; reports say which.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.ops import nearest_points

from planner_service.maps import HarbourMap
from sim.contact import CONTACT_MERGE_S
from sim.vessel import VesselParams, hull_in_ned

BERTH_APPROACH_M = 0.5
BERTH_END_M = 1.0
BERTHING_SPEED_LIMIT_MPS = 0.3


def contact_onsets(t: np.ndarray, clearance: np.ndarray) -> list[int]:
    """Indices where a contact event starts (clearance 0 after >= CONTACT_MERGE_S clear)."""
    onsets, last_touch = [], -math.inf
    for k in np.flatnonzero(clearance <= 0.0):
        if t[k] - last_touch >= CONTACT_MERGE_S:
            onsets.append(int(k))
        last_touch = t[k]
    return onsets


def approach_speed(params: VesselParams, harbour: HarbourMap, state: np.ndarray) -> float:
    """Speed [m/s] of the hull point nearest the land towards that land (positive = closing)."""
    n, e, psi, u, v, r = (float(a) for a in state[:6])
    hull = shapely.Polygon(hull_in_ned(params, n, e, psi))
    poly = harbour.nearest_polygon(hull)
    p_hull, p_land = nearest_points(hull, poly.shape)
    d = np.array([p_land.x - p_hull.x, p_land.y - p_hull.y])
    dist = float(np.hypot(*d))
    if dist < 1e-9:  # touching already: use the direction from the hull centre
        d, dist = np.array([p_land.x - n, p_land.y - e]), float(np.hypot(p_land.x - n, p_land.y - e))
    c, s = math.cos(psi), math.sin(psi)
    dn, de = p_hull.x - n, p_hull.y - e
    vn, ve = c * u - s * v - r * de, s * u + c * v + r * dn
    return float((vn * d[0] + ve * d[1]) / max(dist, 1e-9))


def berthing_metrics(
    params: VesselParams, harbour: HarbourMap, t: np.ndarray, states: np.ndarray, clearance: np.ndarray
) -> tuple[dict[str, float | None], dict[str, str], list[dict]]:
    """(metrics, unavailable reasons, contact events) for states (6, K) with u, v, r filled in."""
    events = []
    for k in contact_onsets(t, clearance):
        before = max(k - 1, 0)
        events.append(
            {
                "t_s": float(t[k]),
                "north": float(states[0, k]),
                "east": float(states[1, k]),
                "impact_speed_mps": max(approach_speed(params, harbour, states[:, before]), 0.0),
            }
        )
    metrics: dict[str, float | None] = {
        "contacts": len(events),
        "impact_speed_max_mps": max((ev["impact_speed_mps"] for ev in events), default=0.0),
    }
    unavailable = {}
    if clearance[-1] >= BERTH_END_M:
        metrics["berthing_speed_mps"] = None
        unavailable["berthing_speed_mps"] = (
            f"the run does not end at a quay (final clearance {clearance[-1]:.2f} m)"
        )
    else:
        close = np.flatnonzero(clearance < BERTH_APPROACH_M)
        metrics["berthing_speed_mps"] = max(approach_speed(params, harbour, states[:, close[0]]), 0.0)
    return metrics, unavailable, events


def gentle(speed: float | None) -> str:
    if speed is None:
        return ""
    verdict = "gentle" if speed <= BERTHING_SPEED_LIMIT_MPS else "HARD"
    return f"{verdict} (limit {BERTHING_SPEED_LIMIT_MPS:g} m/s, PIANC WG33 2002)"


# --- a crossing's metrics from a log (docs/design.md §9; the one implementation is sim.berth's) --------------


def _on_fenders(params, geometry, states: np.ndarray, gap: np.ndarray) -> np.ndarray:
    """`gap`, with the states whose hull does not overlap the fender strip itself set to +inf."""
    strip = shapely.Polygon(geometry.fender_polygon())
    out = gap.copy()
    for k in np.flatnonzero(gap <= 0.0):
        hull = shapely.Polygon(hull_in_ned(params, *states[:3, k]))
        if not hull.intersects(strip):
            out[k] = np.inf
    return out


def _beside(geometry, params, states: np.ndarray) -> np.ndarray:
    along, _ = geometry.along_and_off(states[:2].T)
    return (along >= -params.length_m) & (along <= geometry.length_m + params.length_m)


def logged_crossing_metrics(
    params: VesselParams, harbour: HarbourMap, t, states, clearance, power_w=None, hold_force=None
) -> tuple[dict, dict, list]:
    """(metrics, unavailable, [(t_s, "berth"), (t_s, "hold")]) of the crossing metrics for a run
    that ends at one of the map's berths (nothing for a run that does not): the berths found from
    the first and last poses, the contacts against the land and the berths' fenders, the berth
    phase from the hull's distance to the goal berth's fenders (sim.berth.berth_phase_start), the
    hold from the first push on the hold-force topic, else the first touch in the berth phase."""
    from sim.berth import (
        ALONGSIDE_M,
        BERTH_PHASE_M,
        CROSSING_KEYS,
        CrossingTrack,
        berth_phase_start,
        crossing_metrics,
        fender_gap,
    )

    gaps = {b.id: (b.geometry, fender_gap(b.geometry, params, states)) for b in harbour.berths}
    gaps = {k: (g, np.where(_beside(g, params, states), gap, np.inf)) for k, (g, gap) in gaps.items()}
    goal = next((k for k, (_, gap) in gaps.items() if gap[-1] <= BERTH_PHASE_M), None)
    if goal is None:
        return {}, {}, []
    start = next((k for k, (_, gap) in gaps.items() if k != goal and gap[0] <= ALONGSIDE_M), None)
    surfaces = [goal] + ([start] if start else [])
    for k in surfaces:  # the fenders span the quay edge only: a hull past its end does not touch them
        gaps[k] = (gaps[k][0], _on_fenders(params, gaps[k][0], states, gaps[k][1]))
    touching = np.minimum.reduce([clearance] + [gaps[k][1] for k in surfaces])
    touches = []
    for k in contact_onsets(t, touching):
        before = states[:, max(k - 1, 0)]
        berth = next((b for b in surfaces if gaps[b][1][k] <= 0.0), None)
        if berth is None:
            speed = approach_speed(params, harbour, before)
        else:
            c, s = math.cos(before[2]), math.sin(before[2])
            v_ned = np.array([c * before[3] - s * before[4], s * before[3] + c * before[4]])
            speed = -float(v_ned @ gaps[berth][0].normal)
        touches.append((float(t[k]), max(speed, 0.0)))
    t_berth = berth_phase_start(t, gaps[goal][0], params, states)
    t_hold = next((t0 for t0, _ in touches if t0 >= t_berth), None)
    if hold_force is not None:  # the berth controller's push says when the hold began
        pushing = np.flatnonzero(np.hypot(hold_force[0], hold_force[1]) > 0.0)
        t_hold = float(t[pushing[0]]) if len(pushing) else None
        touches_before = [(t0, v) for t0, v in touches if t_hold is not None and t_berth <= t0 <= t_hold]
        if touches_before:  # the berthing impact: the touch the hold began from
            touches = [tv for tv in touches if tv[0] < t_berth] + touches_before[-1:]
    track = CrossingTrack(t, states, touches, t_berth, t_hold, hold_force, power_w)
    metrics = crossing_metrics(track, params, gaps[start][0] if start else None, gaps[goal][0])
    unavailable = {}
    for key in CROSSING_KEYS:
        if metrics[key] is None:
            unavailable[key] = _why_missing(key, start, t_hold, hold_force, power_w)
    phases = [(t_berth, "berth")] + ([(t_hold, "hold")] if t_hold is not None else [])
    return metrics, unavailable, phases


def _why_missing(key: str, start, t_hold, hold_force, power_w) -> str:
    if key == "undock_clearance_gain_m" and start is None:
        return "the run does not start at a berth"
    if t_hold is None and key != "undock_clearance_gain_m":
        return "no contact in the berth phase (no hold)"
    if key == "hold_force_n" and hold_force is None:
        return "needs /dynamic_positioning/hold_force (the berth controller's push)"
    if key in ("hold_missing_force_n", "hold_saturated_s") and (hold_force is None or len(hold_force) < 4):
        return "needs /dynamic_positioning/hold_demand (the push the hold wanted)"
    if key == "hold_energy_kj" and power_w is None:
        return "needs the electrical power (E_elec)"
    return "no such phase in the run"
