"""The OCP-TP planner: validate, build obstacles, A* warm start, solve the OCP, verify.

`plan()` is the in-process API used by `dock plan` and by the gRPC service. It never returns an
unconverged or unverified result as valid: a result with `ok == False` carries the reason.

Obstacle constraints are added lazily (the cost of the NLP is in nodes x rectangles): each node
starts with the rectangles within `activation_distance_m` of its A* guess position; after a solve
every sector rectangle is checked exactly at every node, and the violated (node, rectangle) pairs,
plus those near the new solution, are added before solving again (at most `max_constraint_rounds`).

Retry policy: if IPOPT does not converge, the problem is solved once more with 25 % more time steps
(the same h, so more time), as long as that stays within the time limit.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from planner_service.astar import path_length, reduce_waypoints, refine_corners
from planner_service.avoidance import TrafficPlan, slot_rows, slot_vessels, wait_for_traffic
from planner_service.constraints import (
    LAND_ACTIVATION_M,
    AzimuthSectors,
    BerthHull,
    CourseAndSpeedKept,
    EncounterRules,
    LandRectangles,
    SpeedZones,
    VesselDiscs,
)
from planner_service.crossing import (
    ZONE_MARGIN_M,
    Crossing,
    check_crossing,
    crawl_guess,
    crawl_time,
    guess_zones,
    phases,
    speed_zones,
)
from planner_service.errors import PlanCancelled, PlanTimeLimit
from planner_service.maps import HarbourMap
from planner_service.methods import METHOD_NAMES, METHODS
from planner_service.obstacles import (
    SECTOR_MARGIN_M,
    ObstacleSet,
    berth_rectangles,
    constraint_value,
    distance_to_rects,
    hull_points_ned,
)
from planner_service.ocp import OcpOptions, OcpProblem, OcpResult, compile_stage_functions, energy, solve_ocp
from planner_service.scenarios import check_in_water
from planner_service.sector import (  # noqa: F401 - GRID_MAX_RESOLUTION_M, sector_box: the planner's API
    GRID_MAX_RESOLUTION_M,
    SIMPLIFY_TOLERANCE_M,
    SectorRequest,
    _water_joins,
    search_sectors,
    sector_box,
)
from planner_service.verify import Tolerances, VerificationReport, Violation, interval_integrator, verify_plan
from planner_service.warm_start import GUESSES, drift_guess, thesis_guess
from sim.environment import Forecast
from sim.errors import InputError
from sim.vessel import FX, FY, NU, VesselParams, energy_rate, hull_outline


def _silent(stage, info) -> None:
    pass


_silent.wants_iterations = False  # no iteration callback (it costs a copy per iteration) when nobody listens


@dataclass(frozen=True)
class PlanOptions:
    """Options of one planning request (the CLI and the gRPC request expose them)."""

    method: str = "ocp"
    time_step_s: float = 2.0  # h
    average_speed_mps: float = 0.5  # sets N from the A* path length (thesis §3.3)
    obstacle_half_width_m: float = 3.0  # b
    length_padding_m: float = 3.0
    sector_margin_m: float = SECTOR_MARGIN_M
    docking: bool = True  # allow the docking relaxation at the goal
    docking_clearance_m: float = 0.3  # the goal's distance to the relaxed rectangles
    activation_distance_m: float = LAND_ACTIVATION_M
    max_constraint_rounds: int = 4
    max_solve_time_s: float = 60.0
    max_time_s: float = 0.0  # 0 = no limit on t_f
    warm_start: str = "astar"  # or "straight" (the naive benchmark configuration)
    guess: str = (
        "drift"  # the initial guess along that path: "drift" (planner_service.warm_start) or "thesis" (3.28)
    )
    all_rectangles: bool = False  # every rectangle of the map (the naive benchmark configuration)
    lazy_constraints: bool = True  # False: every node carries every rectangle (the dense configuration)
    berth_margin_m: float = 0.2  # hull vertices keep this off a docking quay's edge line (at most half the
    # goal hull's own clearance), so the hull stays clear between the nodes too
    near_quay_speed_mps: float = (
        0.3  # a crossing's speed limit near its berths' quays (planner_service.crossing)
    )
    near_quay_distance_m: float = 5.0
    # with traffic: each encounter's rules in the OCP (planner_service.constraints.EncounterRules)
    rules_of_the_road: bool = True

    def validate(self) -> None:
        checks = [
            ("method", self.method in METHODS, f"one of {', '.join(METHODS)}"),
            ("time_step_s", 0.1 <= self.time_step_s <= 10.0, "in [0.1, 10] s"),
            ("average_speed_mps", 0.05 <= self.average_speed_mps <= 1.0, "in [0.05, 1] m/s"),
            ("obstacle_half_width_m", 0.5 <= self.obstacle_half_width_m <= 20.0, "in [0.5, 20] m"),
            ("length_padding_m", 0.0 <= self.length_padding_m <= 20.0, "in [0, 20] m"),
            ("sector_margin_m", 5.0 <= self.sector_margin_m <= 500.0, "in [5, 500] m"),
            ("max_solve_time_s", 0.1 <= self.max_solve_time_s <= 3600.0, "in [0.1, 3600] s"),
            ("max_time_s", 0.0 <= self.max_time_s <= 3600.0, "in [0, 3600] s"),
            ("warm_start", self.warm_start in ("astar", "straight"), "astar or straight"),
            ("guess", self.guess in GUESSES, " or ".join(GUESSES)),
            ("near_quay_speed_mps", 0.02 <= self.near_quay_speed_mps <= 2.0, "in [0.02, 2] m/s"),
            ("near_quay_distance_m", 0.5 <= self.near_quay_distance_m <= 50.0, "in [0.5, 50] m"),
        ]
        for name, ok, expected in checks:
            value = getattr(self, name)
            if not ok or (isinstance(value, float) and not math.isfinite(value)):
                raise InputError(f"option {name}={value!r}: must be {expected}")


@dataclass
class Timing:
    astar_s: float = 0.0
    build_s: float = 0.0
    solve_s: float = 0.0
    verify_s: float = 0.0
    total_s: float = 0.0


@dataclass
class PlanResult:
    ok: bool
    reason: str
    t: np.ndarray
    x: np.ndarray  # (6, N+1)
    u: np.ndarray  # (2 n_thr, N)
    astar_path: np.ndarray  # (k, 2) reduced and refined waypoints
    guess_x: np.ndarray
    ocp: OcpResult | None
    verification: VerificationReport | None
    obstacles: ObstacleSet
    timing: Timing
    attempts: int
    n_obstacle_constraints: int
    energy: float
    notes: list[str] = field(default_factory=list)
    rounds: int = 0  # OCP solves, over every attempt and constraint round
    iterations: int = 0  # IPOPT iterations summed over those solves
    phases: list = field(default_factory=list)  # a crossing's [(name, t0_s, t1_s)] (planner_service.crossing)
    max_near_quay_speed_mps: float | None = None
    traffic: TrafficPlan | None = None  # what the plan keeps clear of (planner_service.avoidance)
    duties: dict = field(default_factory=dict)  # vessel id -> sim.traffic.colregs.Duty, the rules it planned by

    @property
    def n_steps(self) -> int:
        return self.x.shape[1] - 1

    def summary(self) -> dict:
        v = self.verification
        return {
            "status": self.ocp.status if self.ocp else "not solved",
            "converged": bool(self.ocp and self.ocp.converged),
            "safe": bool(v and v.safe),
            "duration_s": float(self.t[-1]),
            "n_steps": self.n_steps,
            "energy": self.energy,
            "min_clearance_m": v.min_clearance_m if v else None,
            "astar_time_s": self.timing.astar_s,
            "solve_time_s": self.timing.solve_s,
            "build_time_s": self.timing.build_s,
            "total_time_s": self.timing.total_s,
            "iterations": self.iterations,
            "rounds": self.rounds,
            "attempts": self.attempts,
            "ok": self.ok,
            "reason": self.reason,
            **(
                {"phases": [{"name": n, "t0_s": a, "t1_s": b} for n, a, b in self.phases]}
                if self.phases
                else {}
            ),
            **(
                {"max_near_quay_speed_mps": self.max_near_quay_speed_mps}
                if self.max_near_quay_speed_mps is not None
                else {}
            ),
            **({"min_vessel_distance_m": v.min_vessel_distance_m if v else None} if self.traffic else {}),
        }


def _check_endpoint(harbour, obstacles: ObstacleSet, state, label: str, allow_docking: bool) -> float:
    """Exit-2 checks for a start or goal: in water, and outside the obstacle band."""
    clearance = check_in_water(harbour, state, label)
    real = obstacles.land_indices()
    c = constraint_value(obstacles.rects[real], state[0], state[1])
    if (c < 0).any() and not allow_docking:
        j = real[int(np.argmin(c))]
        poly, dist = harbour.nearest(float(state[0]), float(state[1]))
        raise InputError(
            f"{label} ({state[0]:.2f}, {state[1]:.2f}) is inside the {obstacles.rects[j, 3]:g} m obstacle band "
            f"of polygon {obstacles.polygon_ids[j]}, {dist:.2f} m from its edge"
            + (" (docking relaxation applies only to the goal)" if "start" in label else " (docking is off)")
        )
    return clearance


# --- bounds on the work of one request (documented in docs/planner.md, "Planner limits"; the sector's
# own in planner_service.sector)
EXTENT_MARGIN_M = 500.0  # start and goal lie within the map's extent plus this
LONG_TRIP_M = 400.0  # a path longer than this with N above ...
LONG_TRIP_STEPS = 400  # ... this gets a longer time step (the cost per iteration is linear in N) ...
LONG_TRIP_MAX_STEP_S = (
    5.0  # ... up to this (at 10 s a 3.7 km detour's hull clipped a corner between nodes) ...
)
# ... with RK4 substeps of at most this. In calm water one 5 s step re-integrates as well as two of
# 2.5 s (the 40 harbour pairs, S1-S3 and 0.6-2 km trips: largest error 0.014 m either way, set by the
# smooth |.|; the model's fastest mode at cruise speed is |lambda| h = 0.46), 6-16 % quicker on the
# long pairs; the mean wind's load stiffens the model, and a 2 km plan in 6 m/s wind and 0.3 m/s
# current re-integrated 0.34 m off with 5 s steps, so a forecast keeps them at 2.5 s
MIN_STEPS = 5  # the fewest time steps of a plan
FENDER_FACE_SLACK_M = 0.02  # a crossing's hull keeps at least the fenders' thickness less this off their quay
RK4_MAX_SUBSTEP_S = 5.0
RK4_FORECAST_SUBSTEP_S = 2.5


def _check_extent(harbour: HarbourMap, state, label: str) -> None:
    n0, n1, e0, e1 = harbour.extent
    n, e = float(state[0]), float(state[1])
    outside = max(n0 - n, n - n1, e0 - e, e - e1, 0.0)
    if outside > EXTENT_MARGIN_M:
        raise InputError(
            f"{label} ({n:.0f}, {e:.0f}) is {outside:.0f} m outside map {harbour.name}'s extent "
            f"(north {n0:.0f}..{n1:.0f}, east {e0:.0f}..{e1:.0f}); the planner accepts at most "
            f"{EXTENT_MARGIN_M:g} m"
        )


def _check_endpoints(params, harbour, simple, start, goal, options, obstacles, start_in_band_ok) -> None:
    """The exit-2 checks of start and goal on the first sector's obstacles: in water, outside the
    bands (the goal may dock), room for the hull at the goal, and one piece of water for both."""
    _check_endpoint(harbour, obstacles, start, "start", allow_docking=start_in_band_ok)
    goal_clear = _check_endpoint(harbour, obstacles, goal, "goal", allow_docking=options.docking)
    min_berth = 0.5 * params.beam_m + 0.1
    if goal_clear < min_berth:
        poly, dist = harbour.nearest(float(goal[0]), float(goal[1]))
        raise InputError(
            f"goal ({goal[0]:.2f}, {goal[1]:.2f}) is {dist:.2f} m from polygon {poly.id}: the hull needs "
            f"at least {min_berth:.2f} m (half the beam plus 0.1 m)"
        )
    if _water_joins(simple, start, goal, options) is False:
        raise InputError(
            f"goal unreachable from start: they lie in separate water on map {harbour.name} (every "
            f"connection is narrower than the {2 * options.obstacle_half_width_m:g} m the obstacle "
            "bands leave)"
        )


def prepare(
    params: VesselParams,
    harbour: HarbourMap,
    start,
    goal,
    options: PlanOptions,
    timing: Timing,
    notes: list[str],
    start_in_band_ok: bool = False,
    checkpoint=None,
    moored_start: bool = False,
):
    """Obstacles of the sector, the exit-2 checks of start and goal, the docking relaxation and the
    reduced, refined A* path: what every planning method starts from. `start_in_band_ok`: a re-plan
    starts where the vessel is, which may be inside an obstacle band near the berth. The sector
    grows until a path is found or it covers the map (planner_service.sector). `moored_start`: a
    crossing leaves a berth, so the relaxation serves the start too."""
    t0 = time.perf_counter()
    _check_extent(harbour, start, "start")
    _check_extent(harbour, goal, "goal")
    simple, removed = harbour.simplified(SIMPLIFY_TOLERANCE_M)
    if removed:
        notes.append(f"map simplified at {SIMPLIFY_TOLERANCE_M:g} m: {removed} edge(s) removed")

    def endpoint_checks(obstacles):
        _check_endpoints(
            params, harbour, simple, start, goal, options, obstacles, start_in_band_ok or moored_start
        )

    request = SectorRequest(
        harbour, simple, start, goal, options, endpoint_checks, checkpoint, (start,) if moored_start else ()
    )
    found = search_sectors(request, notes)
    if found.relaxed:
        ids = sorted({found.obstacles.polygon_ids[i] for i in found.relaxed})
        notes.append(
            f"docking relaxation: {len(found.relaxed)} rectangle(s) of polygon(s) {', '.join(ids)} shrunk"
        )
    ij = np.array(found.path_ij, dtype=float)
    raw = np.vstack([start[:2], np.c_[found.grid.to_ned(ij[:, 0], ij[:, 1])], goal[:2]])
    waypoints = refine_corners(found.grid, reduce_waypoints(found.grid, raw))
    timing.astar_s = time.perf_counter() - t0
    return found.obstacles, waypoints, request.pts


def keep_freed_memory() -> None:
    """With glibc, keep freed memory in the heap for reuse (mmap threshold 32 MiB, its maximum; trim
    threshold 256 MiB): MUMPS allocates and frees its workspace at every factorization, and a long
    trip's (~10 MB) otherwise comes back from the kernel page by page each time (pair 23 of the
    planner benchmark: solve 1.12 -> 0.97 s, 3 factorizations per iteration). Process-wide: called by
    the plan command, the service's workers and the benchmark, not by the library. A no-op where
    there is no glibc."""
    import ctypes

    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(-3, 32 * 1024 * 1024)  # M_MMAP_THRESHOLD
        libc.mallopt(-1, 256 * 1024 * 1024)  # M_TRIM_THRESHOLD
    except (OSError, AttributeError):
        pass


HEAP_PREFAULT_MIB = 224  # below keep_freed_memory's trim threshold, so glibc keeps it all


def prefault_heap(mib: int = HEAP_PREFAULT_MIB) -> None:
    """Grow the heap by `mib` MiB of touched pages and free them (kept: keep_freed_memory first), so
    the first long trip of a process does not fault its working memory in from the kernel page by
    page (pair 23 of the planner benchmark, a 2.6 km detour: ~68 000 page faults, 0.2-0.4 s, on its
    first plan in a process; ~2 000 after this). The service's workers call it before they report
    ready, as does the benchmark; a one-shot `dock plan` would only pay the faults up front."""
    blocks = [np.ones(16 << 17) for _ in range(mib // 16)]  # 16 MiB each: heap, not mmap, allocations
    del blocks


def warm_up(params: VesselParams) -> None:
    """Compile (or load from the cache) what a calm-water plan evaluates: the OCP's stage functions
    and the verification's RK4 step (sim.fastcall). Seconds on a machine's first use, milliseconds
    after."""
    compile_stage_functions(params)
    interval_integrator(params, 1)


@dataclass(frozen=True)
class Conditions:
    """What a plan meets besides the harbour: the mean wind and current the OCP and the
    verification include (calm by default), the berths a crossing leaves and reaches
    (planner_service.crossing: start and goal are then their moored poses), and the other vessels
    kept clear of (planner_service.avoidance; None or no vessels: none). `duties`: the rule each
    vessel's encounter was given earlier (vessel id -> sim.traffic.colregs.Duty: a re-plan keeps
    them; the others are classified along the guess)."""

    forecast: Forecast = field(default_factory=Forecast)
    crossing: Crossing = field(default_factory=Crossing)
    traffic: TrafficPlan | None = None
    duties: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Hooks:
    """How a caller follows a plan: `progress(stage, info)` hears "astar", "iteration" and "solve"
    events; `should_stop()` returning True stops IPOPT at its next iteration (the result is then not
    converged)."""

    progress: object = None
    should_stop: object = None


@dataclass
class _Request:
    """One planning request while it runs: what every stage after the search reads."""

    params: VesselParams
    harbour: HarbourMap
    start: np.ndarray
    goal: np.ndarray
    options: PlanOptions
    forecast: Forecast
    notify: object
    should_stop: object
    deadline: float
    t_all: float
    crossing: Crossing = field(default_factory=Crossing)
    zones: np.ndarray = field(default_factory=lambda: np.zeros((0, 10)))  # near-quay speed zones
    traffic: TrafficPlan | None = None
    vessels: list = field(default_factory=list)  # the traffic's vessels in the OCP's slots
    duties: dict = field(default_factory=dict)  # given duties by vessel id (Conditions.duties)
    rules: EncounterRules | None = None  # the last solve's rules of the road, with the duties it chose
    replanning: bool = False  # warm-started by the loop's previous plan (rule 17(a) binds its course and speed)
    timing: Timing = field(default_factory=Timing)
    notes: list[str] = field(default_factory=list)

    def stopped(self) -> bool:
        return bool(self.should_stop and self.should_stop())

    def checkpoint(self, stage: str) -> None:
        if self.stopped():
            raise PlanCancelled()
        if time.perf_counter() > self.deadline:
            raise PlanTimeLimit(
                f"the time limit of {self.options.max_solve_time_s:g} s ran out during {stage}"
            )


@dataclass
class _Solved:
    result: OcpResult
    guess_x: np.ndarray
    h: float
    n_steps: int
    ocp_opts: OcpOptions
    attempts: int
    rounds: int
    iterations: int
    n_pairs: int


def plan(
    params: VesselParams,
    harbour: HarbourMap,
    start: np.ndarray,
    goal: np.ndarray,
    options: PlanOptions = PlanOptions(),
    conditions: Conditions = Conditions(),
    hooks: Hooks = Hooks(),
    warm_start: tuple[np.ndarray, np.ndarray] | None = None,
) -> PlanResult:
    """Plan an energy-optimal trajectory from `start` to rest at `goal` (SI states) in the
    `conditions` (weather, a crossing's berths, traffic), followed through `hooks`.

    A crossing's speed is limited near its quays and its result has phases. `warm_start` = (states
    (6, N+1), inputs (2m, N)) re-plans in the loop: N and the initial guess come from it (a
    time-shifted previous plan), the start may lie in an obstacle band, and there is no retry.

    Where the rules of the road and the safety radius cannot all be met (a narrow canal), the plan
    that keeps the radius is returned with a note, and its verification names each rule it relaxed.
    """
    t_all = time.perf_counter()
    result = _plan(params, harbour, start, goal, options, conditions, hooks, warm_start)
    vessels = conditions.traffic is not None and conditions.traffic.traffic.vessels
    left = options.max_solve_time_s - (time.perf_counter() - t_all)
    if result.ok or not (vessels and options.rules_of_the_road and options.method == "ocp") or warm_start is not None:
        return result
    if left < 1.0 or (hooks.should_stop and hooks.should_stop()):
        return result
    blind = replace(options, rules_of_the_road=False, max_solve_time_s=left)
    relaxed = _plan(params, harbour, start, goal, blind, conditions, hooks, warm_start)
    if not relaxed.ok:
        return result
    relaxed.notes.insert(0, f"the rules of the road relaxed: with them no plan ({result.reason}); this plan keeps "
                            "the safety radius, and its verification names each rule it does not keep")  # fmt: skip
    return relaxed


def _plan(params, harbour, start, goal, options: PlanOptions, conditions: Conditions, hooks: Hooks, warm_start):
    """`plan` with the rules of the road as `options` say."""
    forecast, crossing, traffic = conditions.forecast, conditions.crossing, conditions.traffic
    t_all = time.perf_counter()
    options.validate()
    forecast.validate()
    start = np.asarray(start if crossing.start is None else crossing.start.moored_state, dtype=float).copy()
    goal = np.asarray(goal if crossing.goal is None else crossing.goal.moored_state, dtype=float).copy()
    goal[NU] = 0.0  # x_N is at rest at the goal
    check_crossing(params, harbour, crossing, options)
    deadline = t_all + options.max_solve_time_s  # bounds the whole request, not just IPOPT
    req = _Request(
        params, harbour, start, goal, options, forecast, hooks.progress or _silent, hooks.should_stop, deadline, t_all,
        crossing, speed_zones(params, crossing, options),
    )  # fmt: skip
    if traffic is not None and traffic.traffic.vessels:
        traffic.validate()
        req.traffic, req.vessels = traffic, slot_vessels(traffic, start[:2], req.notes)
        req.duties = dict(conditions.duties)

    # --- sector, obstacles and the A* warm start
    obstacles, waypoints, pts = prepare(
        params,
        harbour,
        start,
        goal,
        options,
        req.timing,
        req.notes,
        start_in_band_ok=warm_start is not None,
        checkpoint=lambda: req.checkpoint("A*"),
        moored_start=crossing.start is not None,
    )
    req.notify("astar", {"waypoints": waypoints, "time_s": req.timing.astar_s})
    if options.method != "ocp":
        return _reference_method(req, obstacles, waypoints)

    # --- the OCP, with lazily added obstacle constraints and the retry policy
    guide = waypoints if options.warm_start == "astar" else pts
    req.replanning = warm_start is not None
    solved = _solve_with_retry(req, obstacles, guide, path_length(waypoints), warm_start)
    if req.stopped():
        raise PlanCancelled()  # free the worker now: a cancelled plan is never verified or written

    # --- independent verification and the verdict
    return _verified_result(req, obstacles, waypoints, solved)


def _solve_with_retry(req: _Request, obstacles: ObstacleSet, guide, length: float, warm_start) -> _Solved:
    """Solve (planner._solve_lazily); an unconverged solve is retried once with 25 % more steps
    while the time limit and N's cap allow (never for a re-plan with its warm start)."""
    options, forecast = req.options, req.forecast
    slow_zones = guess_zones(req.params, req.crossing, options)
    h, n_steps, n_cap = _horizon(
        options, length, warm_start, req.notes, crawl_time(slow_zones, options, guide)
    )
    attempts, rounds, iterations = 0, 0, 0
    while True:
        attempts += 1
        req.checkpoint("the NLP build")
        substep = RK4_MAX_SUBSTEP_S if forecast.calm else RK4_FORECAST_SUBSTEP_S
        ocp_opts = OcpOptions(
            time_step_s=h,
            rk4_substeps=max(1, math.ceil(h / substep - 1e-9)),
            max_solve_time_s=max(req.deadline - time.perf_counter(), 0.05),
        )
        guess_x, guess_u = _initial_guess(
            req.params, options, guide, req.start, req.goal, n_steps, h, warm_start, slow_zones
        )
        guess_x, guess_u, vessel_rows = _traffic_guess(
            req, guess_x, guess_u, h, n_cap, warm_start is not None
        )
        n_steps = guess_x.shape[1] - 1
        lazy = _solve_lazily(req, obstacles, ocp_opts, (guess_x, guess_u), vessel_rows)
        result, n_pairs, n_rounds, n_iter = lazy.result, lazy.n_pairs, lazy.rounds, lazy.iterations
        rounds, iterations = rounds + n_rounds, iterations + n_iter
        solved = _Solved(result, guess_x, h, n_steps, ocp_opts, attempts, rounds, iterations, n_pairs)
        if result.converged or attempts >= 2 or warm_start is not None or req.stopped():
            return solved
        if time.perf_counter() > req.deadline - 0.1:
            req.notes.append(f"attempt {attempts} ended with {result.status}: no time left for a retry")
            return solved
        bigger = int(math.ceil(1.25 * n_steps))
        if bigger > n_cap:
            return solved
        req.notes.append(f"attempt {attempts} ended with {result.status}: retrying with N = {bigger}")
        n_steps = bigger


def _traffic_guess(req: _Request, guess_x, guess_u, h: float, n_cap: int, replan: bool = False):
    """The guess waiting at the start for the traffic to pass, and the OCP's vessel slot rows
    (planner_service.avoidance); unchanged and no rows without traffic."""
    if req.traffic is None:
        return guess_x, guess_u, None
    own_radius = 0.5 * math.hypot(req.params.length_m, req.params.beam_m)

    def rows_for(n_steps: int) -> np.ndarray:
        return slot_rows(req.traffic, req.vessels, h * np.arange(n_steps + 1), own_radius, req.start[:2])

    from shapely.geometry import Point

    room = req.options.obstacle_half_width_m + 0.5 * req.params.beam_m  # the OCP keeps the hull this far off

    def in_water(points: np.ndarray) -> np.ndarray:  # with room for the hull outside the obstacle band
        return np.array([req.harbour.polygon_at(float(n), float(e)) is None
                         and req.harbour.clearance(Point(float(n), float(e)))[0] >= room for n, e in points])  # fmt: skip

    return wait_for_traffic(guess_x, guess_u, h, rows_for, n_cap, req.notes, in_water, hold=not replan)


def _verified_result(req: _Request, obstacles: ObstacleSet, waypoints, solved: _Solved) -> PlanResult:
    """Re-integrate and check the solution against the true land (planner_service.verify) and
    return it with the verdict."""
    result = solved.result
    t = solved.h * np.arange(solved.n_steps + 1)
    t0 = time.perf_counter()
    report = verify_plan(
        req.params, req.harbour, t, result.x, result.u, req.goal, forecast=req.forecast, speed_zones=req.zones,
        traffic=(req.traffic, list(req.traffic.traffic.vessels)) if req.traffic else None,  # all, slotted or not
    )  # fmt: skip
    req.timing.verify_s = time.perf_counter() - t0
    req.timing.total_s = time.perf_counter() - req.t_all
    ok, reason = _verdict(result, report)
    return PlanResult(
        ok=ok,
        reason=reason,
        t=t,
        x=result.x,
        u=result.u,
        astar_path=waypoints,
        guess_x=solved.guess_x,
        ocp=result,
        verification=report,
        obstacles=obstacles,
        timing=req.timing,
        attempts=solved.attempts,
        rounds=solved.rounds,
        iterations=solved.iterations,
        n_obstacle_constraints=solved.n_pairs,
        energy=energy(result.u, solved.h, solved.ocp_opts.cost_epsilon_n),
        notes=req.notes,
        phases=phases(t, result.x, req.crossing, req.zones, req.params),
        max_near_quay_speed_mps=report.max_near_quay_speed_mps if req.crossing else None,
        traffic=req.traffic,
        duties=req.rules.duties_by_id() if req.rules is not None else {},
    )


def _horizon(
    options: PlanOptions, length: float, warm_start, notes: list[str], crawl_s: float = 0.0
) -> tuple[float, int, int]:
    """Time step h, number of steps N (from the A* path length at the average speed, plus `crawl_s`
    for a crossing's slow metres) and N's cap from the time limit. Long trips get a longer step; a
    warm start brings its own N."""
    h = options.time_step_s
    n_steps = max(int(math.ceil((length / options.average_speed_mps + crawl_s) / h)), MIN_STEPS)
    if (
        length > LONG_TRIP_M and n_steps > LONG_TRIP_STEPS and warm_start is None
    ):  # longer steps, RK4 substeps
        h = min(length / (options.average_speed_mps * LONG_TRIP_STEPS), LONG_TRIP_MAX_STEP_S)
        n_steps = max(int(math.ceil(length / (options.average_speed_mps * h))), MIN_STEPS)
        notes.append(f"long trip ({length:.0f} m): time step {h:.2f} s, N = {n_steps}")
    n_cap = int(math.floor(options.max_time_s / h)) if options.max_time_s > 0 else 10**6
    if n_cap < MIN_STEPS and warm_start is None:
        raise InputError(
            f"option max_time_s={options.max_time_s:g}: fewer than {MIN_STEPS} time steps of {h:g} s fit in it "
            f"(the path is {length:.0f} m; at {options.average_speed_mps:g} m/s it takes {length / options.average_speed_mps:.0f} s)"
        )
    if n_steps > n_cap:
        notes.append(f"N cut from {n_steps} to {n_cap} by the time limit of {options.max_time_s:g} s")
        n_steps = n_cap
    if warm_start is not None:
        n_steps = warm_start[0].shape[1] - 1
    return h, n_steps, n_cap


def _initial_guess(
    params, options: PlanOptions, guide, start, goal, n_steps: int, h: float, warm_start, zones
):
    """(states (6, N+1), inputs (2m, N) or None): the warm start (re-planning), the thesis guess
    (3.28) or the drift-aware guess (planner_service.warm_start)."""
    if warm_start is not None:
        guess_x = np.array(warm_start[0], dtype=float)
        guess_x[:, 0] = start
        return guess_x, np.array(warm_start[1], dtype=float)
    if options.guess == "thesis":
        guess_x = thesis_guess(guide, start[2], goal[2], n_steps)
        guess_x[NU, 0] = start[NU]
        return guess_x, None
    return drift_guess(params, guide, start, goal[2], n_steps, h, crawl_guess(zones, options))


def _verdict(result: OcpResult, report: VerificationReport) -> tuple[bool, str]:
    """Whether the plan may fly and, if not, why. An unconverged iterate is never marked safe,
    whatever its geometry (the report is amended to say so)."""
    if not result.converged:
        report.safe = False
        report.violations.insert(0, Violation("solver", f"not converged ({result.status})", 0.0, 0.0))
        return False, f"solver did not converge ({result.status}); " + "; ".join(
            result.worst or ["no detail"]
        )
    if not report.safe:
        worst = (f"{v.kind} at t={v.time_s:.1f} s: {v.detail} ({v.value:.3g})" for v in report.violations[:5])
        return False, "verification failed: " + "; ".join(worst)
    return True, ""


def _reference_method(req: _Request, obstacles: ObstacleSet, waypoints):
    """TRF or A-PP: a reference trajectory, its inverse-dynamics forces, and the same verification
    (the interval re-integration is reported, not enforced: these methods do not plan inputs)."""
    from planner_service import methods

    params, start, goal, options, forecast = req.params, req.start, req.goal, req.options, req.forecast
    timing, notes, t_all = req.timing, req.notes, req.t_all
    t0 = time.perf_counter()
    if options.method == "trf":
        t, x = methods.trf(params, start, goal, obstacles, options.max_time_s)
        status = "reference filter (3rd order)"
    else:
        t, x = methods.app(params, start, goal, waypoints)
        status = "A* path planner"
    u = methods.inverse_dynamics(params, t, x, forecast)
    timing.solve_s = time.perf_counter() - t0
    if options.max_time_s > 0 and t[-1] > options.max_time_s:
        notes.append(
            f"{METHOD_NAMES[options.method]} needs {t[-1]:.0f} s, more than the {options.max_time_s:g} s limit"
        )
    e = float(np.sum(np.diff(t) * energy_rate(u[FX] ** 2 + u[FY] ** 2).sum(axis=0)))  # (3.12), any grid
    result = OcpResult(
        status=status,
        converged=True,
        iterations=0,
        solve_time_s=timing.solve_s,
        build_time_s=0.0,
        objective=e,
        x=x,
        u=u,
        max_violation=0.0,
    )
    t0 = time.perf_counter()
    report = verify_plan(params, req.harbour, t, x, u, goal, Tolerances(max_dynamics_error_m=float("inf")),
                         forecast=forecast)  # fmt: skip
    timing.verify_s = time.perf_counter() - t0
    timing.total_s = time.perf_counter() - t_all
    ok, reason = report.safe, ""
    if not ok:
        reason = "verification failed: " + "; ".join(
            f"{v.kind} at t={v.time_s:.1f} s: {v.detail} ({v.value:.3g})" for v in report.violations[:5]
        )
    return PlanResult(
        ok=ok,
        reason=reason,
        t=t,
        x=x,
        u=u,
        astar_path=waypoints,
        guess_x=x,
        ocp=result,
        verification=report,
        obstacles=obstacles,
        timing=timing,
        attempts=1,
        n_obstacle_constraints=0,
        energy=e,
        notes=notes,
    )


def progress_wanted(notify) -> bool:
    return getattr(notify, "wants_iterations", True)


KEEP_OFF_M = 0.5  # a crossing's hull keeps this off its berths' fenders ...
ALONGSIDE_WINDOW_S = 30.0  # ... but in this long at the start (undocking) and the end (berthing),
ALONGSIDE_HEADING_DEG = 20.0  # ... with its heading within this of the moored one there


def _alongside_window(n_near: int, n_steps: int, window: int):
    """A filter of (node, berth rectangle) pairs: the first `n_near` rectangles (alongside) only at
    the nodes of the first and last `window` steps, the others (kept off) only between them."""

    def keep(pairs: set) -> set:
        def alongside(k: int) -> bool:
            return k <= window or k >= n_steps - window

        return {(k, j) for k, j in pairs if (j < n_near) == alongside(k)}

    return keep


def _berth_rects(obstacles, start, goal, options, hull_body, fender_m: float) -> np.ndarray:
    """The one-sided rectangles behind a docking quay that every hull vertex keeps out of (none
    without the docking relaxation), `margin` off its edge line: at most half the clearance of the
    hull at either end (a moored start's too); a crossing's keep off the fenders' face."""
    if not obstacles.relaxed:
        return np.zeros((0, 5))
    ends = [goal] + ([start] if obstacles.relaxed_for and len(set(obstacles.relaxed_for)) > 1 else [])
    goal_hull = berth_rectangles(obstacles, goal, options.length_padding_m, 0.0)
    dist = min(
        distance_to_rects(goal_hull, np.array(ns)[:, None], np.array(es)[:, None]).min()
        for ns, es in (hull_points_ned(hull_body, float(x[0]), float(x[1]), float(x[2])) for x in ends)
    )
    margin = min(options.berth_margin_m, 0.5 * dist)
    if fender_m > 0:  # a crossing: the hull keeps off the fenders' face but at its ends
        margin = max(margin, min(fender_m, dist) - FENDER_FACE_SLACK_M)
    return berth_rectangles(obstacles, goal, options.length_padding_m, margin)


@dataclass
class _Constraints:
    """The path constraint types of one solve (planner_service.constraints) and the heading hold
    of a crossing's ends."""

    kinds: list
    heading_hold: tuple[int, int] = (0, 0)


def _constraint_types(
    req: _Request, obstacles: ObstacleSet, n_steps: int, h: float, vessel_rows
) -> _Constraints:
    """Land rectangles, the berth's hull-vertex rectangles (a crossing's fenders: alongside only
    near its ends, kept off between), its near-quay speed zones and the other vessels' discs."""
    options, params, crossing = req.options, req.params, req.crossing
    hull_body = hull_outline(params)
    fender_m = min((b.fender_m for b in crossing.berths), default=0.0)
    berth = _berth_rects(obstacles, req.start, req.goal, options, hull_body, fender_m)
    keep, heading_hold = None, (0, 0)
    if fender_m > 0 and len(berth):  # ... and KEEP_OFF_M off them but in the first and last nodes
        far = berth_rectangles(obstacles, req.goal, options.length_padding_m, fender_m + KEEP_OFF_M)
        window = min(math.ceil(ALONGSIDE_WINDOW_S / h), n_steps // 3)
        keep = _alongside_window(len(berth), n_steps, window)
        berth = np.vstack([berth, far])
        heading_hold = (
            window if crossing.start is not None else 0,
            window if crossing.goal is not None else 0,
        )
    kinds = [
        LandRectangles(obstacles.rects, options.activation_distance_m, dense=not options.lazy_constraints),
        BerthHull(berth, hull_body, keep),
        SpeedZones(speed_zones(params, crossing, options, margin_m=ZONE_MARGIN_M)),
    ]
    if vessel_rows is not None:
        kinds.append(VesselDiscs(vessel_rows))
    if any(t.sector_deg is not None for t in params.thrusters):
        kinds.append(AzimuthSectors(params.thrusters))
    return _Constraints(kinds, heading_hold)


@dataclass
class _Lazy:
    """What the lazy solve returns: the last result, the lazily chosen pairs, solve rounds and IPOPT
    iterations summed over the rounds."""

    result: OcpResult
    n_pairs: int
    rounds: int
    iterations: int


RULE_ACTIONS = {
    "13": "keeps clear (its heading within 30 deg of its course)",
    "14": "passes port to port (its heading within 30 deg of its course)",
    "15": "passes astern of her (its heading within 30 deg of its course)",
    "17": "stands on: keeps course and speed until 60 s before the CPA when making way, turns at most 10 deg "
    "to port, its heading within 30 deg of its course",
    "17b": "acts to avoid her as she does not give way: slows or turns to starboard, never to port",
    "18": "keeps out of her way, passing astern (its heading within 30 deg of its course)",
}


def _encounter_rules(req: _Request, guess_x: np.ndarray, h: float) -> EncounterRules:
    """The rules of the road of the encounters the guess has with the slotted vessels (sim.traffic.colregs)."""
    half_beam = 0.5 * req.params.beam_m
    rules = EncounterRules(
        list(req.vessels), req.traffic.departure_unix, h, req.traffic.safety_radius_m, half_beam, dict(req.duties),
        keeps_course=req.replanning,
    )
    rules.classify(guess_x)
    for d in rules.chosen.values():
        kept = " (kept from the earlier plan)" if d.vessel_id in req.duties else ""
        req.notes.append(f"vessel {d.vessel_id}: {d.type}, the ferry {d.ferry_role} (rule {d.rule}): "
                         f"{RULE_ACTIONS[d.rule]}{kept}")  # fmt: skip
    req.rules = rules
    return rules


def _solve_lazily(req: _Request, obstacles: ObstacleSet, ocp_opts: OcpOptions, guess, vessel_rows) -> _Lazy:
    """Solve, add the (node, j) pairs each constraint type's exact check finds violated (and those
    near the new solution), re-solve; at most options.max_constraint_rounds solves."""
    guess_x, guess_u = guess
    n_steps = guess_x.shape[1] - 1
    cons = _constraint_types(req, obstacles, n_steps, ocp_opts.time_step_s, vessel_rows)
    if vessel_rows is not None and req.options.rules_of_the_road:
        rules = _encounter_rules(req, guess_x, ocp_opts.time_step_s)
        cons.kinds.append(rules)
        if any(d.keep_until_unix > 0 for d in rules.chosen.values()):  # a stand-on ferry making way
            cons.kinds.append(CourseAndSpeedKept(rules))
    pairs = [kind.initial_pairs(guess_x) for kind in cons.kinds]
    result, iterations, rounds = None, 0, 0
    for round_ in range(req.options.max_constraint_rounds):
        if round_ and time.perf_counter() > req.deadline:
            break  # the last round's iterate is returned: its violations make it unconverged below
        ocp_opts = replace(ocp_opts, max_solve_time_s=max(req.deadline - time.perf_counter(), 0.05))
        prob = OcpProblem(
            x0=req.start, xf=req.goal, n_steps=n_steps, guess_x=guess_x, guess_u=guess_u, forecast=req.forecast,
            constraints=[(kind, kind.pair_array(p)) for kind, p in zip(cons.kinds, pairs)],
            heading_hold_nodes=cons.heading_hold, heading_hold_rad=math.radians(ALONGSIDE_HEADING_DEG),
        )  # fmt: skip
        result = _solve_round(req, prob, ocp_opts, round_, sum(len(p) for p in pairs))
        rounds, iterations = rounds + 1, iterations + max(result.iterations, 0)
        missing = [kind.violated(result.x) - p for kind, p in zip(cons.kinds, pairs)]
        if not any(missing) or not result.converged:
            break
        for kind, p, more in zip(cons.kinds, pairs, missing):
            p |= more | kind.near(result.x, kind.activation_m)
        guess_x, guess_u = result.x, result.u
    n_lazy = sum(len(p) for kind, p in zip(cons.kinds, pairs) if kind.lazy)
    return _Lazy(result, n_lazy, rounds, iterations)


def _solve_round(
    req: _Request, prob: OcpProblem, ocp_opts: OcpOptions, round_: int, n_pairs: int
) -> OcpResult:
    """One OCP solve with the request's progress events and cancellation."""

    def hook(it, objective, violation):
        req.notify(
            "iteration", {"round": round_, "iteration": it, "objective": objective, "violation": violation}
        )
        return req.stopped()

    wants_hook = progress_wanted(req.notify) or req.should_stop
    result = solve_ocp(req.params, prob, ocp_opts, iteration_hook=hook if wants_hook else None)
    req.timing.build_s += result.build_time_s
    req.timing.solve_s += result.solve_time_s
    notice = {"round": round_, "status": result.status, "iterations": result.iterations}
    req.notify("solve", {**notice, "objective": result.objective, "pairs": n_pairs})
    return result
