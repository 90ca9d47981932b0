"""A crossing: a plan that leaves a berth, crosses and ends moored at another (docs/planner.md
"Crossings"). The planner's stages call these small functions; the OCP and the verification get
the near-quay speed zones, the trajectory file the phases.

- **Speed zones**: within `near_quay_distance_m` (default 5 m) of a crossing berth's quay edge the
  hull keeps its speed at or below `near_quay_speed_mps` (default 0.3 m/s). "Within" is the hull
  side's distance off the edge line (the centre's less half the beam), over the edge's span
  extended by that distance at each end: the box a ferry lying or berthing alongside sweeps.
- **Phases** (docs/design.md §9): `undock` until the hull leaves the start berth's zone, `approach` from
  entering the goal berth's zone, `berth` once the hull is within 2 m of the goal berth's fenders
  near the moored pose (sim.berth.berth_phase_start), `transit` between. A plan without a berth has
  no phases.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner_service.berths import Berth, check_for_vessel
from planner_service.errors import PlanLimitUnmet
from planner_service.zones import in_any_zone, in_zone, speed_zone_row
from sim.berth import berth_phase_start
from sim.errors import InputError

SPEED_TOLERANCE_MPS = 0.01  # the verification's slack on the near-quay limit (the NLP's tolerance)
ZONE_MARGIN_M = 1.0  # the OCP limits the speed this much beyond the zone (its nodes are 2 s apart) ...
OCP_LIMIT_FACTOR = 0.97  # ... to this fraction of the limit
CRAWL_SLACK_M = 1.0  # the guess crawls this much farther still


@dataclass(frozen=True)
class Crossing:
    """The berths a plan leaves (`start`) and reaches (`goal`); either may be None."""

    start: Berth | None = None
    goal: Berth | None = None

    @property
    def berths(self) -> list[Berth]:
        return [b for b in (self.start, self.goal) if b is not None]

    def __bool__(self) -> bool:
        return bool(self.berths)


def check_crossing(params, harbour, crossing: Crossing, options) -> None:
    """Exit 2 for a crossing that cannot be: from = to, a berth whose moored hull overlaps land or
    lies off its edge. Exit 3 (PlanLimitUnmet) when the near-quay speed limit cannot be met within
    the plan's time limit."""
    if crossing.start is not None and crossing.goal is not None and crossing.start.id == crossing.goal.id:
        raise InputError(
            f"from_berth and to_berth are both {crossing.start.id!r}: a crossing needs two berths",
            ("from_berth", "to_berth"),
        )
    for b in crossing.berths:
        check_for_vessel(params, harbour, b)
    need = len(crossing.berths) * options.near_quay_distance_m / options.near_quay_speed_mps
    if options.max_time_s > 0 and need > options.max_time_s:
        raise PlanLimitUnmet(
            f"the near-quay speed limit ({options.near_quay_speed_mps:g} m/s within {options.near_quay_distance_m:g} m "
            f"of a berth's quay) needs at least {need:.0f} s to leave and reach the berths; the time limit is "
            f"{options.max_time_s:g} s"
        )


def speed_zones(params, crossing: Crossing, options, margin_m: float = 0.0) -> np.ndarray:
    """The zone rows (planner_service.ocp.speed_zone_row): the verification's exactly, the OCP's
    `margin_m` deeper and OCP_LIMIT_FACTOR slower (ZONE_MARGIN_M: its nodes are 2 s apart, the
    verification samples 0.1 s, and the speed between nodes may exceed the nodes')."""
    limit = options.near_quay_speed_mps * (OCP_LIMIT_FACTOR if margin_m > 0 else 1.0)
    rows = [
        speed_zone_row(
            g.a,
            g.tangent,
            g.normal,
            g.length_m,
            options.near_quay_distance_m + margin_m,
            limit,
            0.5 * params.beam_m,
        )
        for g in (b.geometry for b in crossing.berths)
    ]
    return np.array(rows).reshape(-1, 10)


def crawl_time(zones: np.ndarray, options, waypoints: np.ndarray) -> float:
    """The time [s] a crossing adds to the plan's duration at its average speed: the path's metres
    inside the (guess's) zones at the near-quay speed instead of the average speed."""
    if not len(zones):
        return 0.0
    seg = np.hypot(*np.diff(waypoints, axis=0).T)
    s = np.linspace(0.0, seg.sum(), max(int(seg.sum() / 0.25), 2))
    cum = np.r_[0.0, np.cumsum(seg)]
    pts = np.c_[np.interp(s, cum, waypoints[:, 0]), np.interp(s, cum, waypoints[:, 1])]
    crawl = float(in_any_zone(zones, pts).mean() * seg.sum())
    return crawl / options.near_quay_speed_mps - crawl / options.average_speed_mps


def guess_zones(params, crossing: Crossing, options) -> np.ndarray:
    """The zones the drift guess crawls through: the OCP's, CRAWL_SLACK_M deeper still."""
    return speed_zones(params, crossing, options, margin_m=ZONE_MARGIN_M + CRAWL_SLACK_M)


def crawl_guess(zones: np.ndarray, options):
    """The drift guess's options for a crossing (planner_service.warm_start.GuessOptions)."""
    from planner_service.warm_start import GuessOptions

    if not len(zones):
        return GuessOptions()
    return GuessOptions(
        crawl_zones=tuple(map(tuple, zones)), crawl_speed_mps=0.9 * options.near_quay_speed_mps
    )


def check_speed_zones(times: np.ndarray, fine: np.ndarray, zones: np.ndarray) -> tuple[float, list]:
    """The largest speed [m/s] in any zone along the re-integrated motion, and (detail, value,
    time) for each zone whose limit it exceeds (the verification's violations)."""
    worst, problems = 0.0, []
    speed = np.hypot(fine[3], fine[4])
    for zone in zones:
        inside = in_zone(zone, fine[:2].T)
        if not inside.any():
            continue
        k = int(np.argmax(np.where(inside, speed, -1.0)))
        worst = max(worst, float(speed[k]))
        if speed[k] > zone[8] + SPEED_TOLERANCE_MPS:
            problems.append(
                (
                    f"{speed[k]:.2f} m/s within {zone[7]:g} m of a berth's quay (limit {zone[8]:g} m/s)",
                    float(speed[k]),
                    float(times[k]),
                )
            )
    return worst, problems


def phases(t: np.ndarray, x: np.ndarray, crossing: Crossing, zones: np.ndarray, params) -> list:
    """[(name, t0_s, t1_s), ...] of a crossing's plan (module docstring), on the plan's times; an
    empty phase is left out."""
    if not crossing:
        return []
    t_end = float(t[-1])
    t_undock, t_approach, t_berth = 0.0, t_end, t_end
    if crossing.start is not None:
        inside = in_zone(zones[0], x[:2].T)
        left = np.flatnonzero(~inside)
        t_undock = float(t[left[0]]) if len(left) else t_end
    if crossing.goal is not None:
        zone = zones[-1]
        inside = in_zone(zone, x[:2].T)
        outside = np.flatnonzero(~inside)
        t_approach = float(t[outside[-1] + 1]) if len(outside) and outside[-1] + 1 < len(t) else float(t[0])
        t_berth = max(berth_phase_start(t, crossing.goal.geometry, params, x), t_undock)
        t_approach = max(min(t_approach, t_berth), t_undock)
    out = []
    for name, t0, t1 in (
        ("undock", 0.0, t_undock),
        ("transit", t_undock, t_approach),
        ("approach", t_approach, t_berth),
        ("berth", t_berth, t_end),
    ):
        if t1 > t0 + 1e-9:
            out.append((name, t0, t1))
    return out
