"""Independent verification of a planned trajectory (planner issue item 6).

Nothing here trusts the optimiser: the planned inputs are re-integrated with a fine RK4 (exact |.|,
zero-order hold), every bound is checked on the plan, and the hull outline (the octagon of the
thesis GUI) is swept along the re-integrated motion at fine time samples against the true land
polygons, not the rectangles.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import shapely
from shapely.geometry import LineString

from planner_service.crossing import check_speed_zones
from planner_service.maps import HarbourMap
from sim import frames
from sim.environment import Forecast
from sim.errors import InputError
from sim.fastcall import FastFunction, compile_environment, compiled
from sim.vessel import FX, FY, VesselParams, dynamics, hull_outline, rk4_step, tau_from_forces, wrap_angle

BOUND_TOL = 1e-3  # relative slack on bounds (solver tolerance)
CORRIDOR_M = 30.0  # land farther than this from the track cannot touch the hull
PROBE_EVERY = 10  # the verification's sweep measures point distances at every 10th state (1 s apart)
NEAREST_PROBES = 32  # ... and the hulls at the 32 probes nearest land, for a bound on the minimum
COARSE_PROBES = 10  # probes: every 10th is measured first; the others only where its bound is close
HULL_BLOCK = 20_000  # states whose hull polygons exist at once (an hour of 100 Hz poses is 360 000)
FAR_TRACK_TOL_M = 0.01  # a track with no land near it is measured simplified to this (Douglas-Peucker:
# every point of either line within this of the other), 10x faster on 0.1 s samples of a long trip


@dataclass
class Violation:
    kind: str  # dynamics | bound | jump | goal | collision | speed | vessel | solver
    detail: str
    value: float
    time_s: float


@dataclass
class VerificationReport:
    safe: bool
    min_clearance_m: float
    nearest_polygon_id: str
    max_dynamics_error_m: float
    open_loop_drift_m: float
    bounds_ok: bool
    max_speed_mps: float
    max_yaw_rate_dps: float
    max_thruster_force_n: float
    final_position_error_m: float
    final_heading_error_deg: float
    integrator_dt_s: float
    sample_dt_s: float
    max_allowed_dynamics_error_m: float
    violations: list[Violation] = field(default_factory=list)
    max_near_quay_speed_mps: float = 0.0  # a crossing's largest speed in its near-quay zones
    vessel_distances: list = field(default_factory=list)  # [{id, min_distance_m, t_s}] with traffic
    min_vessel_distance_m: float | None = None
    encounters: list = field(default_factory=list)  # with traffic: each vessel's judged encounter (JudgedEncounter)


_INTEGRATORS: dict = {}


def interval_integrator(params: VesselParams, n_sub: int, forecast: Forecast = Forecast()):
    """CasADi Function (x, u, p) -> (x_end, all n_sub sub-step states): RK4 over one interval in
    n_sub steps, forces held constant; p = [step, wind north, east, current north, east].

    Built from the shared sim dynamics with the exact |.| (and the forecast's exact mean wind load
    and current). One RK4 step is compiled (sim.fastcall; the step, the wind and the current are its
    inputs, so every trip and forecast shares the library) and chained n_sub times; cached per
    vessel, n_sub, the forecast's kind (calm, wind, current) and the compile environment (a new
    cache folder gets its own library).
    """
    windy, current = forecast.wind.speed_mps > 0.0, forecast.current_ned() is not None
    key = (id(params), n_sub, windy, current, *compile_environment())
    cached = _INTEGRATORS.get(key)
    if cached is None or cached[0] is not params:  # the entry holds params: its id is not reused
        nu = 2 * params.n_thrusters
        xs, us, ps = ca.SX.sym("x", 6), ca.SX.sym("u", nu), ca.SX.sym("p", 5)
        wind = forecast.load(xs[2], xs[3], xs[4], wind_ned=(ps[1], ps[2])) if windy else None
        xdot = dynamics(
            params,
            xs,
            tau_from_forces(params, [us[i] for i in range(nu)]),
            tau_env=wind,
            current_ned=(ps[3], ps[4]) if current else None,
        )
        up = ca.vertcat(us, ps)
        f = ca.Function("f", [xs, up], [xdot])
        substep = compiled(ca.Function("verify_rk4", [xs, us, ps], [rk4_step(f, xs, up, ps[0])]))
        chain = substep.mapaccum(n_sub)  # states after each of the n_sub steps
        x0, u0, p0 = ca.MX.sym("x", 6), ca.MX.sym("u", nu), ca.MX.sym("p", 5)
        states = chain(x0, ca.repmat(u0, 1, n_sub), ca.repmat(p0, 1, n_sub))
        _INTEGRATORS[key] = (params, ca.Function("interval", [x0, u0, p0], [states[:, -1], states]))
    return _INTEGRATORS[key][1]


def reintegrate(
    params: VesselParams,
    t: np.ndarray,
    x: np.ndarray,
    u: np.ndarray,
    dt: float,
    from_nodes: bool,
    forecast: Forecast = Forecast(),
):
    """Integrate the planned inputs (held over each interval) with RK4 steps <= dt.

    from_nodes=True restarts every interval at the planned node state x_k (the shooting defect: how
    well the plan obeys the dynamics between nodes); False integrates open loop from x_0 only (the
    drift a vessel without feedback would see). Returns (times, states (6, K)); uniform grids only.
    """
    h = float(t[1] - t[0])
    if not np.allclose(np.diff(t), h, rtol=0, atol=1e-6):
        raise InputError("the time grid t is not uniform (the verification re-integrates fixed steps)")
    n_sub = max(int(np.ceil(h / dt - 1e-9)), 1)
    n = len(t) - 1
    interval = interval_integrator(params, n_sub, forecast)
    p = forecast.step_inputs(h / n_sub)
    if from_nodes:  # every interval at once, written straight into numpy (a DM of 50 000 states
        # converts in ~60 ms)
        sub = FastFunction(interval.map(n))(x[:, :-1], u, np.tile(p, n))[1].reshape(6, -1, order="F")
    else:  # interval after interval (a mapaccum of a long trip's 1000 intervals took 0.3 s to build)
        call, state = FastFunction(interval), x[:, 0]
        sub = np.empty((6, n * n_sub))
        for k in range(n):
            end, part = call(state, u[:, k], p)
            sub[:, k * n_sub : (k + 1) * n_sub] = part.reshape(6, n_sub, order="F")
            state = end.copy()
    states = np.c_[x[:, :1], sub]
    times = t[0] + (h / n_sub) * np.arange(n * n_sub + 1)
    return times, states


def hull_polygons(params: VesselParams, states: np.ndarray):
    """Shapely hull octagons (x = north, y = east) for states (6, K)."""
    return frames.hull_polygons(hull_outline(params), states[0], states[1], states[2])


def _corridor(points: np.ndarray, width: float, tol: float = 1.0):
    """A region holding every point within `width` of the track (K, 2): the track simplified to
    `tol` (Douglas-Peucker keeps every point within `tol` of it) buffered by width + 5 tol (which
    also covers the buffer's polygonal arcs, ~0.5 % of its radius inside the circle). Simplified,
    the line buffers in ms even for an hour of 10 Hz samples, where the raw line does not (and a
    union of discs along it took ~40 ms for a 2.6 km trip)."""
    track = shapely.LineString(np.vstack([points, points[-1:]]))  # a single point: a zero-length line
    return track.simplify(tol, preserve_topology=False).buffer(width + 5.0 * tol)


def _nearest_parts(tree, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance from each point (2, P) to the nearest geometry of a non-empty `tree`, and its index."""
    (which, nearest), dist = tree.query_nearest(
        shapely.points(points[0], points[1]), return_distance=True, all_matches=False
    )
    d, k = np.empty(points.shape[1]), np.empty(points.shape[1], dtype=int)
    d[which], k[which] = dist, nearest
    return d, k


def _probe_distances(tree, points: np.ndarray, radius: float):
    """Distances of the probe points (2, P) to the nearest part in `tree`: (distance or a lower
    bound, exact mask, nearest part's index). Every COARSE_PROBES-th probe is measured first; one
    between two of those is at least their distance minus its way from them (distances are
    1-Lipschitz) and is measured only where that bound, less the hull's radius and one probe step,
    is within the smallest measured distance, i.e. where a hull near it could be the closest one.
    Elsewhere the bound stands in: it only lowers the bounds drawn from it, so no hull that could
    hold the minimum goes unmeasured. A GEOS nearest query costs ~20 us a point; a long trip far
    from land measures a fraction of its probes (pair 23 of the planner benchmark: 1425 of 5156)."""
    n = points.shape[1]
    coarse = np.unique(np.r_[np.arange(0, n, COARSE_PROBES), n - 1])
    d_coarse, part_coarse = _nearest_parts(tree, points[:, coarse])
    before = np.searchsorted(coarse, np.arange(n), side="right") - 1
    after = np.minimum(before + 1, len(coarse) - 1)
    d = np.full(n, -np.inf)
    for side in (before, after):
        away = np.hypot(points[0] - points[0, coarse[side]], points[1] - points[1, coarse[side]])
        d = np.maximum(d, d_coarse[side] - away)
    part = part_coarse[before]
    exact = np.zeros(n, dtype=bool)
    d[coarse], part[coarse], exact[coarse] = d_coarse, part_coarse, True
    step = float(np.hypot(*np.diff(points, axis=1)).max()) if n > 1 else 0.0
    close = np.flatnonzero(~exact & (d - radius - step <= d_coarse.min()))
    if len(close):
        d[close], part[close] = _nearest_parts(tree, points[:, close])
        exact[close] = True
    return d, exact, part


def hull_clearance(
    params: VesselParams, harbour: HarbourMap, states: np.ndarray, exact_near_minimum_only: bool = False
) -> tuple[np.ndarray, list[str]]:
    """Distance [m] from the hull outline at each state (6, K) to the nearest land polygon (0 when
    they touch or overlap), and that polygon's id.

    Land is clipped to a corridor around the track first: the distance of a hull to the clipped part
    equals that to the whole polygon whenever it is below CORRIDOR_M minus the hull's radius; beyond
    the corridor the clearance is reported as the track's distance to the nearest land (measured on
    the track simplified to FAR_TRACK_TOL_M, less that: a lower bound).

    `exact_near_minimum_only` (the verification): the hull's distance lies between the reference
    point's distance d (the point is inside the hull) and d minus the hull's radius R. d is measured
    at every PROBE_EVERY-th state and bounded from below between them (a probe's d minus the way from
    it), and the hull polygons are measured only where that bound minus R is at most the smallest
    probe's d, and only against the parts within that distance of them; elsewhere the value is a
    lower bound (max(bound - R, 0), or that distance). The minimum, and every state that touches,
    are exact; a long trip sweeps a few percent of its hulls.
    """
    track = LineString(states[:2].T) if states.shape[1] > 1 else shapely.Point(states[:2, 0])
    corridor = _corridor(states[:2].T, CORRIDOR_M)
    parts = [
        (poly.id, poly.shape.intersection(corridor)) for poly in harbour.polygons_near(track, CORRIDOR_M)
    ]
    parts = [(pid, part) for pid, part in parts if not part.is_empty]
    best = np.full(states.shape[1], np.inf)
    ids = [""] * states.shape[1]
    todo = np.arange(states.shape[1])
    body = hull_outline(params)
    if exact_near_minimum_only and parts and shapely.Polygon(body).covers(shapely.Point(0.0, 0.0)):
        # the nearest part of every PROBE_EVERY-th point (or a lower bound, _probe_distances); a point
        # between two probes is at least a probe's distance minus its way from it (1-Lipschitz)
        probe = np.unique(np.r_[np.arange(0, states.shape[1], PROBE_EVERY), states.shape[1] - 1])
        tree = shapely.STRtree([part for _, part in parts])
        radius = float(np.hypot(*body.T).max())
        d_probe, exact, part_probe = _probe_distances(tree, states[:2, probe], radius)
        i = np.arange(states.shape[1])
        before = np.searchsorted(probe, i, side="right") - 1
        after = np.minimum(before + 1, len(probe) - 1)
        point = np.full(states.shape[1], -np.inf)
        for side in (before, after):
            away = np.hypot(states[0] - states[0, probe[side]], states[1] - states[1, probe[side]])
            point = np.maximum(point, d_probe[side] - away)
        ids = [parts[k][0] for k in part_probe[before].tolist()]
        lower = np.maximum(point - radius, 0.0)
        geoms = np.array([part for _, part in parts], dtype=object)
        # the smallest hull clearance is at most that of the hulls at the probes nearest land (and a
        # hull, holding its point, is at most the point's distance): only the states whose bound is
        # below that can hold the minimum (pair 23 of the planner benchmark: 1484 hulls measured
        # instead of 7075 with the probes' point distance alone)
        reach = float(d_probe[exact].min())
        measured = np.flatnonzero(exact)
        nearest = measured[np.argsort(d_probe[measured])[:NEAREST_PROBES]]
        nearest_hulls = hull_polygons(params, states[:, probe[nearest]])
        h, k = tree.query(nearest_hulls, predicate="dwithin", distance=reach)
        if len(h):
            reach = min(reach, float(shapely.distance(nearest_hulls[h], geoms[k]).min()))
        todo = np.flatnonzero(lower <= reach)
        # a hull that no part comes within `reach` of is farther than that: measure only the pairs
        # that do (the tree's dwithin), not every part against every hull
        best = lower
        rest = []  # hulls with no part within reach when reach is 0 (in contact): measured in full
        for start in range(0, len(todo), HULL_BLOCK):
            block = todo[start : start + HULL_BLOCK]
            hulls = hull_polygons(params, states[:, block])
            h, k = tree.query(hulls, predicate="dwithin", distance=reach)
            d = shapely.distance(hulls[h], geoms[k])
            best[block] = np.maximum(lower[block], reach)
            for hull, part, dist in sorted(zip(h.tolist(), k.tolist(), d.tolist()), key=lambda x: -x[2]):
                best[block[hull]] = dist  # the closest part last: it stays
                ids[block[hull]] = parts[part][0]
            if reach <= 0.0:
                rest.extend(block[np.setdiff1d(np.arange(len(block)), h)].tolist())
        todo = np.array(rest, dtype=int)
        best[todo] = np.inf
    for start in range(0, len(todo), HULL_BLOCK):  # hull polygons a block at a time: bounded memory
        block = todo[start : start + HULL_BLOCK]
        hulls = hull_polygons(params, states[:, block])
        for pid, part in parts:
            d = shapely.distance(hulls, part)
            closer = d < best[block]
            best[block[closer]] = d[closer]
            for j in block[closer]:
                ids[j] = pid
    if not np.isfinite(best).all():  # no land in the corridor: the track's distance, a lower bound
        far, far_id = harbour.clearance(track.simplify(FAR_TRACK_TOL_M, preserve_topology=False))
        missing = ~np.isfinite(best)
        best[missing] = max(far - FAR_TRACK_TOL_M, CORRIDOR_M)
        for j in np.flatnonzero(missing):
            ids[j] = far_id
    return best, ids


@dataclass(frozen=True)
class Tolerances:
    """How finely a plan is re-checked and what it may deviate: RK4 at `integrator_dt_s` (0.05 s
    changes no report by more than 4e-8 m, docs/planner.md), the hull swept at `sample_dt_s`, each
    interval's re-integration within `max_dynamics_error_m` of the next node (inf: a reference
    method, whose inputs are not planned), the end within `goal_tolerance_m` of the goal."""

    integrator_dt_s: float = 0.1
    sample_dt_s: float = 0.1
    max_dynamics_error_m: float = 0.1
    goal_tolerance_m: float = 0.05


def verify_plan(
    params: VesselParams,
    harbour: HarbourMap,
    t: np.ndarray,
    x: np.ndarray,
    u: np.ndarray,
    goal: np.ndarray,
    tolerances: Tolerances = Tolerances(),
    forecast: Forecast = Forecast(),
    speed_zones: np.ndarray | None = None,
    traffic=None,
) -> VerificationReport:
    """Verify a plan in the weather it was made for (`forecast`; calm water by default); a
    crossing's `speed_zones` (planner_service.crossing) are checked along the re-integrated motion,
    and so is the distance to the vessels of `traffic` = (TrafficPlan, vessels) (planner_service.avoidance)."""
    violations: list[Violation] = []
    integrator_dt, sample_dt = tolerances.integrator_dt_s, tolerances.sample_dt_s
    max_dynamics_error_m, goal_tolerance_m = tolerances.max_dynamics_error_m, tolerances.goal_tolerance_m

    # 1. dynamics: re-integrate each interval finely from its node and compare with the next node
    times, fine = reintegrate(params, t, x, u, integrator_dt, from_nodes=True, forecast=forecast)
    node_idx = np.searchsorted(times, t - 1e-9)
    dev = np.hypot(fine[0, node_idx] - x[0], fine[1, node_idx] - x[1])
    max_dev = float(dev.max())
    if max_dev > max_dynamics_error_m:
        k = int(dev.argmax())
        violations.append(
            Violation("dynamics", "re-integrated position deviates from the plan", max_dev, float(t[k]))
        )
    _, open_loop = reintegrate(params, t, x, u, integrator_dt, from_nodes=False, forecast=forecast)
    drift = float(np.hypot(open_loop[0, node_idx] - x[0], open_loop[1, node_idx] - x[1]).max())

    # 2. bounds on the plan (speeds, yaw rate, thruster force discs) and jumps between states
    bounds_ok = _check_bounds(params, t, x, u, violations)
    _check_jumps(params, t, x, violations)

    # 3. end state: at rest at the goal
    final_pos_err = float(np.hypot(x[0, -1] - goal[0], x[1, -1] - goal[1]))
    final_hdg_err = float(np.degrees(abs(wrap_angle(x[2, -1] - goal[2]))))
    if final_pos_err > goal_tolerance_m or final_hdg_err > 0.5:
        violations.append(Violation("goal", "plan does not end at the goal", final_pos_err, float(t[-1])))

    # 4. hull sweep along the re-integrated motion against the true land polygons
    min_clear, nearest_id = _check_hull_sweep(params, harbour, times, fine, sample_dt, violations)

    # 5. a crossing's near-quay speed limit
    zone_speed = 0.0
    if speed_zones is not None and len(speed_zones):
        zone_speed, problems = check_speed_zones(times, fine, speed_zones)
        violations += [Violation("speed", *p) for p in problems]

    # 6. other vessels: hull to hull, never within the safety radius
    vessels = _check_traffic(params, traffic, times, fine, sample_dt, violations, t)

    fmag = np.hypot(u[FX], u[FY])
    safe = not any(v.kind in UNSAFE_KINDS for v in violations)
    return VerificationReport(
        safe=safe,
        min_clearance_m=float(min_clear),
        nearest_polygon_id=nearest_id,
        max_dynamics_error_m=max_dev,
        open_loop_drift_m=drift,
        bounds_ok=bounds_ok,
        max_speed_mps=float(np.hypot(x[3], x[4]).max()),
        max_yaw_rate_dps=float(np.degrees(np.abs(x[5])).max()),
        max_thruster_force_n=float(fmag.max()) if fmag.size else 0.0,
        final_position_error_m=final_pos_err,
        final_heading_error_deg=final_hdg_err,
        integrator_dt_s=float(integrator_dt),
        sample_dt_s=float(sample_dt),
        max_allowed_dynamics_error_m=max_dynamics_error_m,
        violations=violations,
        max_near_quay_speed_mps=zone_speed,
        **vessels,
    )


UNSAFE_KINDS = ("collision", "dynamics", "bound", "goal", "jump", "speed", "vessel")


def _check_traffic(params, traffic, times, fine, sample_dt: float, violations: list[Violation], node_times) -> dict:
    """The report's vessel fields: each vessel's closest approach at `sample_dt` along the motion."""
    if traffic is None or not traffic[1]:
        return {}
    from planner_service.avoidance import check_vessels

    step = max(int(round(sample_dt / max(float(times[1] - times[0]), 1e-9))), 1) if len(times) > 1 else 1
    check = check_vessels(hull_outline(params), traffic[0], traffic[1], times[::step], fine[:, ::step])
    violations += [Violation("vessel", *p) for p in check.problems]
    rows = [
        {"id": i, "min_distance_m": d, "t_s": check.min_time_s[i]} for i, d in check.min_distance_m.items()
    ]
    # judged at the plan's nodes, on the re-integrated motion: what the OCP keeps (between nodes a
    # degree of drift more is the discretisation, not a rule relaxed)
    nodes = np.searchsorted(times, node_times - 1e-9)
    judged = judged_encounters(traffic[0], traffic[1], times[nodes] - times[0], fine[:, nodes])
    for e in judged:
        for rule, verdict in e["verdicts"].items():
            if verdict != "kept":  # relaxed where the rules and the safety radius could not all be met
                at = e["action_s"] if e["action_s"] is not None else e["tcpa_s"]
                violations.append(Violation("rule", f"rule {rule} relaxed for vessel {e['vessel_id']} ({e['type']}): {verdict}", 0.0, at))
    return {"vessel_distances": rows, "min_vessel_distance_m": min(check.min_distance_m.values()),
            "encounters": judged}  # fmt: skip


def judged_encounters(tp, vessels, times_s: np.ndarray, states: np.ndarray) -> list[dict]:
    """Each vessel's encounter along the motion (states (6, K) at `times_s` from the departure),
    classified and judged from that motion alone (sim.traffic.colregs): the JudgedEncounter fields."""
    from sim.traffic.colregs import judged_encounter

    out = []
    for v in vessels:
        j = judged_encounter(v, times_s, tp.departure_unix, states)
        out.append({k: j[k] for k in JUDGED_FIELDS} | {"passing_side": j["passing_side"] or ""})
    return out


# docking.v1.JudgedEncounter's fields, of sim.traffic.colregs.judged_encounter's
JUDGED_FIELDS = ("vessel_id", "type", "ferry_role", "rule", "cpa_m", "tcpa_s", "passing_side", "crossed_ahead",
                 "max_port_turn_deg", "action_s", "max_drift_deg", "verdicts")  # fmt: skip


def _check_bounds(params: VesselParams, t, x, u, violations: list[Violation]) -> bool:
    """Speeds, yaw rate and thruster force discs within the vessel's limits (BOUND_TOL)."""
    speed = np.abs(x[3:5])
    limits = [
        ("surge speed", speed[0], params.max_surge_mps, t),
        ("sway speed", speed[1], params.max_sway_mps, t),
        ("yaw rate [deg/s]", np.degrees(np.abs(x[5])), params.max_yaw_rate_dps, t),
    ]
    fmag = np.hypot(u[FX], u[FY])
    for i, thr in enumerate(params.thrusters):
        limits.append((f"thruster {thr.name} force [N]", fmag[i], thr.max_thrust_n, t[:-1]))
    ok = True
    for name, values, limit, tt in limits:
        k = int(np.argmax(values))
        if values[k] > limit * (1 + BOUND_TOL) + 1e-9:
            ok = False
            violations.append(Violation("bound", f"{name} exceeds {limit:g}", float(values[k]), float(tt[k])))
    return _check_sectors(params, t, u, fmag, violations) and ok


SECTOR_TOL_DEG = 1.0  # a force this far outside its sector is a violation (the OCP keeps it inside)
SECTOR_MIN_FORCE_N = 1.0  # a smaller force has no direction worth checking


def _check_sectors(params: VesselParams, t, u, fmag, violations: list[Violation]) -> bool:
    """Every thruster with a sector pushes inside it (sim.vessel.Thruster.sector_deg)."""
    ok = True
    for i, thr in enumerate(params.thrusters):
        if thr.sector_deg is None:
            continue
        angle = np.arctan2(u[2 * i + 1], u[2 * i])
        outside = ~thr.in_sector(angle, np.radians(SECTOR_TOL_DEG)) & (fmag[i] > SECTOR_MIN_FORCE_N)
        if outside.any():
            k = int(np.argmax(outside))
            ok = False
            lo, hi = thr.sector_deg
            violations.append(
                Violation(
                    "bound",
                    f"thruster {thr.name} pushes at {np.degrees(angle[k]):.1f} deg, outside its sector "
                    f"[{lo:g}, {hi:g}] deg ({int(outside.sum())} intervals)",
                    float(fmag[i][k]),
                    float(t[k]),
                )
            )
    return ok


def _check_jumps(params: VesselParams, t, x, violations: list[Violation]) -> None:
    """Consistency: no jump between consecutive states larger than the speed limit allows."""
    step = np.hypot(np.diff(x[0]), np.diff(x[1]))
    allowed = np.hypot(params.max_surge_mps, params.max_sway_mps) * np.diff(t) * (1 + BOUND_TOL) + 1e-6
    if np.any(step > allowed):
        k = int(np.argmax(step - allowed))
        violations.append(
            Violation(
                "jump",
                f"states {k} -> {k + 1} are {step[k]:.3g} m apart, more than the speed "
                f"limit allows in {t[k + 1] - t[k]:.3g} s",
                float(step[k]),
                float(t[k]),
            )
        )


def _check_hull_sweep(params, harbour, times, fine, sample_dt, violations: list[Violation]):
    """(minimum hull clearance, nearest polygon id) of the re-integrated motion sampled every
    `sample_dt` against the true land polygons; a collision per polygon the hull touches."""
    stride = max(int(round(sample_dt / (times[1] - times[0]))), 1) if len(times) > 1 else 1
    samples = fine[:, ::stride]
    sample_t = times[::stride]
    clear, ids = hull_clearance(params, harbour, samples, exact_near_minimum_only=True)
    k = int(np.argmin(clear))
    for kind_id in sorted({ids[j] for j in np.flatnonzero(clear <= 0.0)}):
        j = int(np.flatnonzero((clear <= 0.0) & (np.array(ids) == kind_id))[0])
        poly = next(p for p in harbour.polygons if p.id == kind_id)
        violations.append(
            Violation(
                "collision", f"hull intersects polygon {poly.id} ({poly.kind})", 0.0, float(sample_t[j])
            )
        )
    return float(clear[k]), ids[k]
