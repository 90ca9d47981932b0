"""The planner in sim's closed loop: the docking MPC (`run_mpc`, thesis §3.3) and OCP re-planning.

Re-planning (thesis Ch. 6, further work) runs the OCP-TP again as the vessel moves.

Every `period_s` the OCP is solved again from the measured state to the same goal, on the same map
and for the same forecast, warm-started from the current plan shifted in time (its states and inputs
at the new time grid). The new trajectory starts at the measured state, so the reference moves by at
most the tracking error at that moment. A re-plan that fails, is refused or takes longer than its
period keeps the current plan; it is counted and logged (/guidance/replan), and the run goes on.

These drivers live in the top-level app: it uses planner_service (the planner) and sim (the loop),
which never import each other that way round (docs/design.md §2).
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from dock.pipeline import FlightOptions
from planner_service.avoidance import MAX_WAIT_S
from planner_service.maps import HarbourMap
from planner_service.mpc import DockingMpc, MpcOptions, convex_region, inside
from planner_service.planner import Conditions, PlanOptions, plan
from sim.contact import LandContact
from sim.errors import InputError
from sim.loop import ClosedLoop, ReplanRecord, SimConfig, SimLog
from sim.vessel import VesselParams

MIN_REMAINING_STEPS = 3  # closer to the end than this many plan steps, the current plan is kept
MIN_PERIOD_S = 1.0  # re-planning may run faster than the plan's step, but not faster than 1 Hz


def shifted_plan(
    t: np.ndarray, x: np.ndarray, u: np.ndarray, times: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The plan (t (N+1,), x (6, N+1), u (2m, N)) at new times: states interpolated (held at rest
    after the end), inputs held as planned (zero-order hold)."""
    xs = np.stack([np.interp(times, t, x[i]) for i in range(6)])
    k = np.clip(np.searchsorted(t, times[:-1], side="right") - 1, 0, u.shape[1] - 1)
    return xs, u[:, k]


def fly_with_replanning(
    params: VesselParams,
    harbour: HarbourMap,
    t: np.ndarray,
    x: np.ndarray,
    u: np.ndarray,
    options: PlanOptions,
    cfg: SimConfig,
    flight: FlightOptions,
    land: LandContact | None = None,
    traffic=None,
) -> SimLog:
    """Fly a plan in closed loop and re-plan it every `flight.replan_every` seconds in the
    config's forecast (see the module docstring); with `traffic` (sim.traffic.world.TrafficWorld)
    each re-plan keeps clear of the vessels the AIS receiver knows then, and may take longer than
    the plan it replaces (waiting for a vessel)."""
    period_s, progress, forecast = flight.replan_every, flight.progress, cfg.forecast
    t = np.asarray(t, dtype=float) - float(t[0])
    h = float(t[1] - t[0])
    if not period_s > 0 or period_s < min(h, MIN_PERIOD_S) - 1e-9:
        raise InputError(
            f"--replan-every {period_s:g}: must be at least {min(h, MIN_PERIOD_S):g} s (the plan's step, at most 1 s)"
        )
    loop = ClosedLoop(params, t, x, cfg, flight.observer, land)
    goal = x[:, -1].copy()
    options = replace(options, max_solve_time_s=period_s)
    current = (t, x, u)
    t_end = t_goal = float(t[-1])  # t_goal: the intended arrival; each re-plan's N is rounded to it
    t_limit = t_end + (MAX_WAIT_S if traffic is not None else 0.0)  # waiting for traffic: this long at most
    t_next = period_s
    iterate = None  # a re-plan that ran out of time: the next one starts from where it got to
    duties, encounter_log = {}, []  # the rule each encounter was given, kept across re-plans (and why not)
    while t_end - t_next >= MIN_REMAINING_STEPS * h - 1e-9:
        loop.run_until(
            t_next,
            progress and (lambda f, tn=t_next, te=t_end: progress(f * tn / (te + cfg.extra_time_s))),
        )
        n_steps = max(int(round((t_goal - t_next) / h)), MIN_REMAINING_STEPS)
        times = t_next + h * np.arange(n_steps + 1)
        guess = shifted_plan(*(iterate or current), times)
        started = time.perf_counter()
        received = _received(traffic, t_next)
        duties = _review_duties(duties, received, t_next, loop.state, encounter_log)
        try:
            limit = max(t_limit - t_next, (n_steps + 1) * h)
            result = plan(
                params,
                harbour,
                loop.state,
                goal,
                replace(options, max_time_s=limit),
                warm_start=guess,
                conditions=Conditions(forecast=forecast, traffic=received, duties=duties),
            )
            status = "ok" if result.ok else f"failed: {result.reason}"
        except InputError as exc:
            result, status = None, f"refused: {exc}"
        solve_s = time.perf_counter() - started
        if status == "ok" and solve_s > period_s:
            status = f"late: {solve_s:.2f} s > {period_s:g} s"
        iterate = None
        if status == "ok":
            t_goal += (len(result.t) - 1 - n_steps) * h  # a re-plan around traffic may wait: later
            times = t_next + result.t
            current, t_end = (times, result.x, result.u), float(times[-1])
            loop.set_trajectory(times, result.x)
            encounter_log += [{"t_s": t_next, **d.to_json(), "change": "chosen"}
                              for vid, d in result.duties.items() if vid not in duties]  # fmt: skip
            duties = dict(result.duties)
        elif result is not None and traffic is not None and result.ocp is not None:
            iterate = (t_next + result.t, result.x, result.u)  # unsafe to fly, a better guess
        loop.replans.append(ReplanRecord(t_next, solve_s, status))
        t_next += period_s
    loop.run_until(t_end + cfg.extra_time_s, progress)
    log = loop.log()
    log.encounters = encounter_log
    return log


def _review_duties(duties: dict, received, t_s: float, state, encounter_log: list) -> dict:
    """The duties a re-plan at the run's time `t_s` keeps (sim.traffic.colregs.review_duty: a vessel
    that altered course or speed is classified again, a give-way vessel that has not acted turns the
    ferry's stand-on duty into rule 17(b)); each change appended to `encounter_log`."""
    if received is None:
        return {}
    from sim.traffic.colregs import review_duty

    by_id = {v.id: v for v in received.traffic.vessels}
    kept = {}
    for vid, duty in duties.items():
        if vid not in by_id:
            continue  # no longer received: its duty lapses with it
        new, why = review_duty(duty, by_id[vid], received.departure_unix, np.asarray(state, dtype=float))
        if why:
            encounter_log.append({"t_s": t_s, **duty.to_json(), **({"rule": new.rule} if new else {}), "change": why})
        if new is not None:
            kept[vid] = new
    return kept


def _received(world, t_s: float):
    """The TrafficPlan of what the AIS receiver knows at the run's time `t_s` (None without traffic)."""
    if world is None:
        return None
    from planner_service.avoidance import TrafficPlan

    return TrafficPlan(world.received(t_s), world.departure_unix + t_s, world.safety_radius_m)


def run_mpc(
    params: VesselParams,
    harbour: HarbourMap,
    start: np.ndarray,
    goal: np.ndarray,
    max_time_s: float,
    cfg: SimConfig = SimConfig(),
    opts: MpcOptions = MpcOptions(),
    progress=None,
    land=None,
) -> tuple[SimLog, dict]:
    """Dock with the MPC in sim's closed loop; returns the log and a report of the re-plans.
    `land` (sim.contact.LandContact) adds the contact checks."""
    grow = 0.5 * params.length_m + opts.land_margin_m
    planes = convex_region(harbour, start, opts.region_radius_m, grow)
    if not inside(planes, goal):
        raise InputError(
            f"MPC cannot guarantee reaching the goal ({goal[0]:.1f}, {goal[1]:.1f}): it lies outside the convex "
            f"feasible region around the start (thesis Fig. 5.1); use --method ocp or app"
        )
    mpc = DockingMpc(params, goal, opts)
    t_plan, x_plan, _, status = mpc.solve(start, planes)
    loop = ClosedLoop(params, t_plan, x_plan, cfg, land=land)
    statuses = [status]
    t_end = max_time_s + cfg.extra_time_s
    while loop.t + 1e-9 < t_end:
        loop.run_until(min(loop.t + opts.replan_s, t_end))
        if progress:
            progress(min(loop.t / t_end, 1.0))
        if loop.t + 1e-9 >= t_end:
            break
        state = loop.state
        try:
            planes = convex_region(harbour, state, opts.region_radius_m, grow)
        except InputError:
            pass  # close to land: keep the last region
        t_plan, x_plan, _, status = mpc.solve(state, planes)
        statuses.append(status)
        x_plan[:, 0] = state
        loop.set_trajectory(loop.t + t_plan, x_plan)
    log = loop.log()
    log.goal = np.asarray(goal[:3], dtype=float)
    return log, {"replans": len(statuses), "statuses": sorted(set(statuses))}
