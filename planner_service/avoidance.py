"""Planning around other vessels (thesis Ch. 6, first item of further work).

Each vessel's predicted hull plus a safety radius, inflated by its prediction's uncertainty, is a
disc the ferry's centre keeps out of at every node: |p_k - c_j(t_k)| >= r_j(t_k), with

    r_j(t) = R_own + R_j + safety_radius + min(UNCERTAINTY_SIGMAS * sigma_j(t), UNCERTAINTY_CAP_M)  (sim.traffic.clearance)

(R = the hulls' circumscribed circles, so the hulls themselves keep at least the safety radius
apart at the nodes). The discs live in VESSEL_SLOTS fixed slots of (north, east, radius) rows per
node: with fewer vessels the rest are parked far away, so the NLP has the same structure for 1
or 10 vessels and between re-plans; with more, the nearest at the departure are kept and the
rest named in a note. No vessels: no slots, exactly the plan without traffic.

A ferry that starts inside a domain (a re-plan after a vessel came too close) may leave it at
ESCAPE_SPEED_MPS after braking (`escape_allowance`). The warm start is traffic-aware: a
guess that crosses a domain is slowed down along its path, or held at the start (WAIT_STEP_S more at
a time), until it reaches the crossing after the vessel has passed, so the solver starts behind
the vessel, not through it; where waiting does not clear it (a vessel that stays in the path),
the guess goes round the domain on the side with water. The verification measures the hull-to-hull
distance to every vessel along the re-integrated motion and marks the plan unsafe within the
safety radius.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from sim.defaults import SAFETY_RADIUS_M
from sim.errors import InputError, field_error
from sim.traffic.clearance import domain_radius, hull_distances
from sim.traffic.colregs import encounters, judged_encounter, status_of
from sim.traffic.vessels import Traffic, TrafficVessel

VESSEL_SLOTS = 10
ESCAPE_SPEED_MPS = 0.5  # a start inside a domain: after ESCAPE_DELAY_S (braking) the radius grows at this
ESCAPE_DELAY_S = 6.0
ESCAPE_SLACK_M = 2.0  # ... from the start's distance less this (the ferry's momentum carries it closer)
PARKED_M = 1.0e4  # an unused slot's disc sits this far north of the start, with radius 0
WAIT_STEP_S = 5.0  # the warm start is slowed down by this much at a time ...
MAX_WAIT_S = 180.0  # ... up to this much
VESSEL_ROW = 3  # north, east, radius


@dataclass(frozen=True)
class TrafficPlan:
    """The traffic a plan keeps clear of, and which wall-clock moment its t = 0 is."""

    traffic: Traffic
    departure_unix: float
    safety_radius_m: float = SAFETY_RADIUS_M

    def validate(self) -> None:
        if not (math.isfinite(self.safety_radius_m) and 0.0 <= self.safety_radius_m <= 200.0):
            raise field_error("safety_radius_m", f"{self.safety_radius_m:g}: must be in [0, 200] m")
        if not (math.isfinite(self.departure_unix) and self.departure_unix > 0):
            raise InputError(f"departure time {self.departure_unix!r}: must be a unix time > 0")

    def later(self, dt_s: float) -> TrafficPlan:
        """The same traffic for a plan that starts `dt_s` later (a re-plan in the loop)."""
        return replace(self, departure_unix=self.departure_unix + dt_s)

    def record(self) -> dict:
        return {**self.traffic.record(), "safety_radius_m": self.safety_radius_m}


FAR_VESSEL_M = 20_000.0  # a vessel this far from the start at the departure is outside the map's area


def slot_vessels(tp: TrafficPlan, start_xy: np.ndarray, notes: list[str]) -> list[TrafficVessel]:
    """The vessels in the slots: all of them, or the VESSEL_SLOTS nearest the start at the
    departure (the rest named in `notes`); those more than FAR_VESSEL_M away are ignored, counted
    in `notes`."""
    vessels = list(tp.traffic.vessels)
    far = [v for v in vessels if float(np.hypot(*(v.position(tp.departure_unix)[0] - start_xy))) > FAR_VESSEL_M]
    if far:
        notes.append(f"ignored {len(far)} vessel(s) more than {FAR_VESSEL_M / 1000:g} km from the start "
                     f"(outside the map's area): {', '.join(v.id for v in far[:5])}{', ...' if len(far) > 5 else ''}")  # fmt: skip
        vessels = [v for v in vessels if v not in far]
    if len(vessels) <= VESSEL_SLOTS:
        return vessels
    dist = [float(np.hypot(*(v.position(tp.departure_unix)[0] - start_xy))) for v in vessels]
    order = np.argsort(dist, kind="stable")
    dropped = [vessels[i].id for i in order[VESSEL_SLOTS:]]
    notes.append(
        f"{len(vessels)} vessels, {VESSEL_SLOTS} slots: kept the nearest, not planned around {', '.join(dropped)}"
    )
    return [vessels[i] for i in sorted(order[:VESSEL_SLOTS])]


def slot_rows(tp: TrafficPlan, vessels, times_s: np.ndarray, own_radius_m: float, start_xy) -> np.ndarray:
    """(N+1, VESSEL_SLOTS, 3) [north, east, radius] of every slot at the nodes' times (see the
    module docstring); unused slots parked."""
    times_s = np.asarray(times_s, dtype=float)
    rows = np.zeros((len(times_s), VESSEL_SLOTS, VESSEL_ROW))
    rows[:, :, 0] = float(start_xy[0]) + PARKED_M
    rows[:, :, 1] = float(start_xy[1])
    t_unix = tp.departure_unix + times_s
    for j, v in enumerate(vessels):
        centre = v.position(t_unix)
        radius = own_radius_m + domain_radius(v, t_unix, tp.safety_radius_m)
        d0 = float(np.hypot(*(centre[0] - np.asarray(start_xy[:2], dtype=float))))
        radius = np.minimum(radius, escape_allowance(d0, times_s - times_s[0]))
        rows[:, j, :2], rows[:, j, 2] = centre, radius
    return rows


def escape_allowance(d0, t_s: np.ndarray) -> np.ndarray:
    """The distance a plan that starts `d0` from a vessel (inside its domain) must keep at times
    `t_s` from its start: a little closer while it brakes, then opening at ESCAPE_SPEED_MPS."""
    return np.maximum(d0 - ESCAPE_SLACK_M, 0.0) + ESCAPE_SPEED_MPS * np.maximum(t_s - ESCAPE_DELAY_S, 0.0)


def conflicts(rows: np.ndarray, x: np.ndarray) -> np.ndarray:
    """(N+1,) bool: the nodes of states x (6, N+1) inside any slot's disc."""
    d = np.hypot(x[0][:, None] - rows[:, :, 0], x[1][:, None] - rows[:, :, 1])
    return (d < rows[:, :, 2]).any(axis=1)


def wait_for_traffic(guess_x, guess_u, h: float, rows_for, max_steps: int, notes: list[str], in_water=None,
                     hold: bool = True):  # fmt: skip
    """The guess (states, inputs or None) slowed down until it crosses no domain, and the rows for
    it: `rows_for(n_steps)` gives the slot rows of a horizon. Up to MAX_WAIT_S more (and
    `max_steps` in all; held at the start only with `hold`: a re-plan under way slows); where slowing does not clear it (a vessel that stays in the path), the
    guess goes round the domains (`detour`, on the side `in_water(points)` finds water). Of
    several, the one with the fewest nodes in a domain, then the least wait."""
    best = None
    n0 = guess_x.shape[1] - 1
    for wait in range(0, int(MAX_WAIT_S / WAIT_STEP_S) + 1):
        w = int(math.ceil(wait * WAIT_STEP_S / h - 1e-9))
        if w and n0 + w > max_steps:
            break
        rows = rows_for(n0 + w)
        for gx, gu in (
            _slowed(guess_x, guess_u, n0 + w),
            *((_delayed(guess_x, guess_u, w),) if hold else ()),
        ):
            bad = int(conflicts(rows, gx)[1:].sum())
            if best is None or bad < best[0]:
                best = (bad, gx, gu, rows, w)
        if best[0] == 0:
            break
    if best[0]:  # slowing down does not clear the path: round the vessel from the unslowed guess
        rows = rows_for(n0)
        around = detour(guess_x, rows, in_water)
        bad = int(conflicts(rows, around)[1:].sum())
        wet = in_water is None or bool(np.all(in_water(around[:2].T)))  # never a guess pushed ashore
        if bad < best[0] and wet:
            best = (bad, around, guess_u, rows, 0)
            notes.append("traffic: the warm start goes round a vessel's domain")
    _, gx, gu, rows, w = best
    if w:
        notes.append(f"traffic: the warm start takes {w * h:.0f} s longer to pass behind a vessel")
    return gx, gu, rows


def _delayed(x: np.ndarray, u, w: int):
    """The guess held at the start for `w` steps (brought to rest), then as it was."""
    if w == 0:
        return x, u
    hold = np.repeat(x[:, :1], w, axis=1)
    hold[3:, 1:] = 0.0  # node 0 is the start itself
    out = np.hstack([hold, x])
    out[3:, w] = 0.0
    return out, None if u is None else np.hstack([np.zeros((u.shape[0], w)), u])


DETOUR_MARGIN_M = 1.0
DETOUR_SMOOTHING = 6  # nodes either side over which a push out of a domain is blended in


def detour(x: np.ndarray, rows: np.ndarray, in_water=None) -> np.ndarray:
    """The guess with its nodes inside a slot's disc pushed across the path to the disc's rim (plus
    DETOUR_MARGIN_M), all to one side (the one whose pushed points `in_water` finds more of in
    water, else the side the nodes already lie on), the push blended into the neighbouring nodes."""
    pos = x[:2].T
    tangent = np.gradient(pos, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-9)
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    best = None
    for side in (1.0, -1.0):
        push = np.zeros(len(pos))
        for j in range(rows.shape[1]):
            rel = pos - rows[:, j, :2]
            along = np.einsum("ij,ij->i", rel, tangent)
            off = side * np.einsum("ij,ij->i", rel, normal)
            reach = rows[:, j, 2] + DETOUR_MARGIN_M
            inside = np.hypot(along, off) < reach
            need = np.sqrt(np.maximum(reach**2 - along**2, 0.0)) - off
            push = np.maximum(push, np.where(inside, need, 0.0))
        width = 2 * DETOUR_SMOOTHING + 1  # widened (a running max), then smoothed (a running mean)
        push = np.max(np.lib.stride_tricks.sliding_window_view(np.pad(push, DETOUR_SMOOTHING), width), axis=1)
        push = np.convolve(np.pad(push, DETOUR_SMOOTHING, mode="edge"), np.ones(width) / width, mode="valid")
        push[0] = push[-1] = 0.0  # start and goal stay
        out = x.copy()
        out[:2] += (side * push[:, None] * normal).T
        wet = int(np.sum(in_water(out[:2].T))) if in_water is not None else 0
        score = (wet, -float(np.abs(push).sum()))
        if best is None or score > best[0]:
            best = (score, out)
    return best[1]


def _slowed(x: np.ndarray, u, n_steps: int):
    """The guess along the same path in `n_steps` instead of its own: velocities and (for drag
    about quadratic in speed) forces scaled; the start state kept exactly."""
    n0 = x.shape[1] - 1
    if n_steps == n0:
        return x, u
    ratio = n0 / n_steps
    s = np.linspace(0.0, n0, n_steps + 1)
    out = np.stack([np.interp(s, np.arange(n0 + 1), xi) for xi in x])
    out[3:, 1:] *= ratio
    out[:, 0] = x[:, 0]
    if u is None:
        return out, None
    su = np.clip(np.floor(s[:-1]).astype(int), 0, u.shape[1] - 1)
    return out, u[:, su] * ratio**2


def _hull_distances_where_close(hull_body, tp: TrafficPlan, vessels, times, states) -> np.ndarray:
    """Hull distances (n_vessels, n) exact where they matter: the hulls' outer circles bound them
    below and their inner ones (half the beams) above, so a sample whose lower bound exceeds both the
    safety radius and the smallest upper bound keeps the bound (most samples of a long plan)."""
    t_unix = tp.departure_unix + times
    own_r = float(np.hypot(hull_body[:, 0], hull_body[:, 1]).max())
    own_in = float(np.abs(hull_body[:, 1]).max())
    out = np.empty((len(vessels), len(times)))
    for i, v in enumerate(vessels):
        centre = np.hypot(*(states[:2] - v.position(t_unix).T))
        bound = centre - own_r - v.radius_m
        upper = (centre - own_in - 0.5 * v.beam_m).min()
        exact = (bound <= upper) | (bound < tp.safety_radius_m + 1.0)
        exact[0] = True  # the start's distance sets the escape allowance
        out[i] = np.maximum(bound, 0.0)
        if exact.any():
            out[i, exact] = hull_distances(hull_body, states[:3, exact], t_unix[exact], [v])[0]
    return out


@dataclass
class VesselCheck:
    min_distance_m: dict  # vessel id -> the smallest hull-to-hull distance [m] over the plan
    min_time_s: dict  # vessel id -> when
    problems: list  # (detail, value, time_s) of the vessels closer than the safety radius


def check_vessels(hull_body, tp: TrafficPlan, vessels, times: np.ndarray, states: np.ndarray) -> VesselCheck:
    """Hull-to-hull distances along the re-integrated motion (times (n,), states (6, n)); within the
    safety radius is a problem unless the plan started there and leaves it (`escape_allowance`)."""
    if not vessels:
        return VesselCheck({}, {}, [])
    d = _hull_distances_where_close(hull_body, tp, vessels, times, states)
    allowed = np.minimum(tp.safety_radius_m, escape_allowance(d[:, :1], times - times[0]))
    mins, when, problems = {}, {}, []
    for v, dv, lim in zip(vessels, d, allowed):
        k = int(dv.argmin())
        mins[v.id], when[v.id] = float(dv[k]), float(times[k])
        inside = dv < lim - 1e-6
        if inside.any():
            i = int(np.argmax(inside))
            problems.append(
                (
                    f"within the {tp.safety_radius_m:g} m safety radius of vessel {v.id}",
                    float(dv[inside].min()),
                    float(times[i]),
                )
            )
    return VesselCheck(mins, when, problems)


def traffic_info(traffic: Traffic, departure_unix: float = 0.0, plan=None, hull_body=None, extent=None) -> dict:
    """`dock traffic info`'s summary: the vessels, the time span, what reading dropped, how far
    each vessel is outside the map's `extent` (n0, n1, e0, e1) and with a plan
    (planner_service.trajectory.LoadedTrajectory, departing at its departure_unix unless
    `departure_unix` is given) each vessel's closest approach to it, hull to hull, at 0.5 s."""
    t0, t1 = traffic.span_unix()
    at = (
        departure_unix
        or (plan.message.departure_unix if plan is not None else 0.0)
        or traffic.reference_t_unix()
    )
    rows = []
    for v in traffic.vessels:
        pos, vel = v.position(at)[0], v.velocity(at)[0]
        rows.append({
            "id": v.id, "mmsi": v.mmsi, "length_m": v.length_m, "beam_m": v.beam_m,
            "kind": "track" if v.track is not None else "constant_velocity", "ais_class": v.ais_class,
            "north_m": float(pos[0]), "east_m": float(pos[1]), "speed_mps": float(np.hypot(*vel)),
            "course_deg": float(np.degrees(v.course(at)[0])) % 360.0, "sigma_m": float(v.sigma(at)[0]),
            "outside_map_m": _outside(pos, extent),
            "nav_status": status_of(v.nav_status, v.ship_type)[0],
        })  # fmt: skip
    info = {
        "source": traffic.source,
        "sha256": traffic.sha256,
        "vessels": rows,
        "t_first_unix": t0,
        "t_last_unix": t1,
        "at_unix": at,
        "sentences": traffic.sentences,
        "skipped_sentences": traffic.skipped,
        "skipped_reasons": traffic.skipped_reasons,
        "notes": list(traffic.notes),
        "time_sources": dict(traffic.time_sources),
        "far_outside_map": sum(1 for r in rows if r["outside_map_m"] > FAR_VESSEL_M),
    }
    if plan is not None:
        times = np.arange(plan.t[0], plan.t[-1] + 1e-9, 0.5)
        poses = np.stack([np.interp(times, plan.t, plan.x[i]) for i in range(3)])
        d = hull_distances(hull_body, poses, at + times - plan.t[0], traffic.vessels)
        for row, dv in zip(rows, d):
            k = int(dv.argmin())
            row["closest_approach_m"], row["closest_approach_t_s"] = float(dv[k]), float(times[k] - plan.t[0])
        states = np.stack([np.interp(times, plan.t, plan.x[i]) for i in range(6)])
        for row, v in zip(rows, traffic.vessels):
            row["encounter"] = judged_encounter(v, times - plan.t[0], at, states)
    return info


def plan_encounters(vessels, times_s: np.ndarray, departure_unix: float, states: np.ndarray):
    """Each vessel's COLREGs encounter with the ferry along a plan (sim.traffic.colregs): at the plan's
    states (6, K) at `times_s` from its departure."""
    return encounters(vessels, times_s, departure_unix, states)


def _outside(pos: np.ndarray, extent) -> float:
    """How far [m] a position lies outside the map's extent (n0, n1, e0, e1); 0 inside or without one."""
    if extent is None:
        return 0.0
    n0, n1, e0, e1 = extent
    dn = max(n0 - pos[0], 0.0, pos[0] - n1)
    de = max(e0 - pos[1], 0.0, pos[1] - e1)
    return float(np.hypot(dn, de))
