"""Planner <-> docking.v1 protobuf: options and requests as messages, a plan as a trajectory file.

The algorithm (planner.py) knows nothing of protobuf; `dock plan` in-process and the gRPC service
both go through `plan_trajectory`, so they write the same file.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, replace
from typing import TYPE_CHECKING

from planner_service.crossing import Crossing
from planner_service.maps import HarbourMap
from planner_service.proto import docking_pb2 as pb
from planner_service.trajectory import (
    SCHEMA_VERSION,
    fill_states_inputs,
    forecast_msg,
    new_provenance,
    state_msg,
    vessel_msg,
)
from sim.environment import Forecast
from sim.vessel import VesselParams

if TYPE_CHECKING:  # the planner (CasADi's OCP, A*) loads where a plan is made, not to read or fly one
    from planner_service.planner import Conditions, Hooks, PlanOptions, PlanResult

PROTO_OPTION_FIELDS = (
    "method",
    "time_step_s",
    "average_speed_mps",
    "obstacle_half_width_m",
    "length_padding_m",
    "sector_margin_m",
    "docking",
    "max_solve_time_s",
    "max_time_s",
    "near_quay_speed_mps",
    "near_quay_distance_m",
)


def options_to_msg(options: PlanOptions) -> pb.PlanOptions:
    return pb.PlanOptions(**{k: getattr(options, k) for k in PROTO_OPTION_FIELDS})


def plan_request_msg(
    harbour: HarbourMap,
    start,
    goal,
    options: PlanOptions,
    scenario: str = "",
    forecast: Forecast = Forecast(),
    departure_unix: float = 0.0,
    crossing: Crossing = Crossing(),
    traffic=None,
) -> pb.PlanRequest:
    request = pb.PlanRequest(
        map_id=harbour.name,
        start=state_msg(start if crossing.start is None else crossing.start.moored_state),
        goal=state_msg(goal if crossing.goal is None else crossing.goal.moored_state),
        options=options_to_msg(options),
        scenario=scenario,
        departure_unix=departure_unix,
        from_berth=crossing.start.id if crossing.start else "",
        to_berth=crossing.goal.id if crossing.goal else "",
    )
    if not forecast.calm:
        request.forecast.CopyFrom(forecast_msg(forecast))
    if traffic is not None:
        request.traffic.CopyFrom(traffic_msg(traffic))
    return request


def traffic_msg(tp) -> pb.Traffic:
    """A planner_service.avoidance.TrafficPlan's vessels as the docking.v1.Traffic message."""
    msg = pb.Traffic(sha256=tp.traffic.sha256, source=tp.traffic.source, safety_radius_m=tp.safety_radius_m)
    for v in tp.traffic.vessels:
        m = msg.vessels.add(id=v.id, mmsi=v.mmsi or 0, length_m=v.length_m, beam_m=v.beam_m, sigma0_m=v.sigma0_m,
                            sigma_growth_mps=v.sigma_growth_mps, ais_class=v.ais_class)  # fmt: skip
        for key in ("nav_status", "ship_type"):
            if getattr(v, key) is not None:
                setattr(m, key, getattr(v, key))
        if v.track is not None:
            m.track.extend(pb.TrackPoint(t_unix=a, north=b, east=c) for a, b, c in v.track.tolist())
        else:
            t0, n, e, course, speed = v.state
            m.state.CopyFrom(
                pb.VesselReport(t_unix=t0, north=n, east=e, course_deg=math.degrees(course), speed_mps=speed)
            )
    return msg


def traffic_from_msg(msg: pb.Traffic, departure_unix: float, where: str = "request.traffic"):
    """The TrafficPlan of a docking.v1.Traffic message, checked like a traffic file (exit 2 / an
    INVALID_ARGUMENT naming the vessel); None without vessels."""
    from planner_service.avoidance import TrafficPlan
    from sim.defaults import SAFETY_RADIUS_M
    from sim.traffic.vessels import Traffic, parse_traffic_vessel

    if not msg.vessels:
        return None
    vessels = []
    for i, m in enumerate(msg.vessels):
        raw = {"id": m.id, "length_m": m.length_m, "beam_m": m.beam_m, "sigma0_m": m.sigma0_m,
               "sigma_growth_mps": m.sigma_growth_mps, "ais_class": m.ais_class or "A"}  # fmt: skip
        if m.mmsi:
            raw["mmsi"] = m.mmsi
        raw.update({k: getattr(m, k) for k in ("nav_status", "ship_type") if m.HasField(k)})
        if m.track:
            raw["track"] = [[p.t_unix, p.north, p.east] for p in m.track]
        if m.HasField("state"):
            s = m.state
            raw["state"] = {"t_unix": s.t_unix, "north": s.north, "east": s.east, "course_deg": s.course_deg,
                            "speed_mps": s.speed_mps}  # fmt: skip
        vessels.append(parse_traffic_vessel(raw, f"{where}: vessel {i}"))
    traffic = Traffic(tuple(vessels), sha256=msg.sha256, source=msg.source or "request")
    tp = TrafficPlan(
        traffic,
        departure_unix or traffic.reference_t_unix(),
        msg.safety_radius_m if msg.HasField("safety_radius_m") else SAFETY_RADIUS_M,  # 0 is a radius too
    )
    tp.validate()
    return tp


def to_trajectory(
    result: PlanResult,
    params: VesselParams,
    harbour: HarbourMap,
    request: pb.PlanRequest,
    scenario_sha256: str = "",
) -> pb.Trajectory:
    """The trajectory file message of a plan, with its solver and verification reports."""
    traj = pb.Trajectory(
        schema_version=SCHEMA_VERSION,
        provenance=new_provenance(harbour, request, request.scenario, scenario_sha256),
        vessel=vessel_msg(params),
        vessel_sha256=params.sha256,
        departure_unix=request.departure_unix or float(round(time.time())),  # one clock: plan, log, exports
        frame=pb.Frame(
            name=harbour.frame, origin_lat_deg=harbour.origin[0], origin_lon_deg=harbour.origin[1]
        ),
        method=request.options.method or "ocp",
        start=request.start,
        goal=request.goal,
        energy=result.energy,
    )
    if request.HasField("forecast"):
        traj.forecast.CopyFrom(request.forecast)
    traj.from_berth, traj.to_berth = request.from_berth, request.to_berth
    traj.phases.extend(pb.Phase(name=n, t0_s=a, t1_s=b) for n, a, b in result.phases)
    if request.HasField("traffic"):
        traj.traffic.CopyFrom(request.traffic)
        if result.traffic is not None:  # each vessel's encounter along this plan (sim.traffic.colregs)
            from planner_service.avoidance import plan_encounters

            for e in plan_encounters(result.traffic.traffic.vessels, result.t - result.t[0], traj.departure_unix, result.x):
                traj.traffic.encounters.add(**{k: v for k, v in e.to_json().items() if v is not None})
    fill_states_inputs(traj, result.t, result.x, result.u)
    traj.astar_path.extend(pb.Point2(north=p[0], east=p[1]) for p in result.astar_path)
    o = result.ocp
    traj.solver.CopyFrom(
        pb.SolverReport(
            solver="ipopt (mumps)",
            status=o.status,
            converged=o.converged,
            iterations=result.iterations,
            rounds=result.rounds,
            solve_time_s=result.timing.solve_s,
            build_time_s=result.timing.build_s,
            astar_time_s=result.timing.astar_s,
            total_time_s=result.timing.total_s,
            objective=o.objective,
            attempts=result.attempts,
            n_obstacle_constraints=result.n_obstacle_constraints,
            n_rectangles=result.obstacles.n,
            max_constraint_violation=o.max_violation,
            notes=result.notes,
        )
    )
    v = asdict(result.verification)
    violations = v.pop("violations")
    v["vessel_distances"] = [pb.VesselDistance(**d) for d in v["vessel_distances"]]
    v["encounters"] = [pb.JudgedEncounter(**{k: x for k, x in e.items() if x is not None}) for e in v["encounters"]]
    if v["min_vessel_distance_m"] is None:
        del v["min_vessel_distance_m"]
    traj.verification.CopyFrom(pb.VerificationReport(**v, violations=[pb.Violation(**w) for w in violations]))
    return traj


def options_from_msg(msg: pb.PlanOptions, base: PlanOptions | None = None) -> PlanOptions:
    """Proto options over `base` (the defaults); unset fields keep them."""
    from planner_service.planner import PlanOptions

    return replace(base or PlanOptions(), **{k: getattr(msg, k) for k in PROTO_OPTION_FIELDS if msg.HasField(k)})


def plan_trajectory(
    params: VesselParams,
    harbour: HarbourMap,
    start,
    goal,
    options: PlanOptions,
    conditions: Conditions | None = None,
    hooks: Hooks | None = None,
    scenario: str = "",
    scenario_sha256: str = "",
    departure_unix: float = 0.0,
):
    """Plan (planner.plan in `conditions`, followed by `hooks`) and build the trajectory file
    message: the one path for `dock plan` in-process and the gRPC service, so both write the same
    file. Returns (Trajectory, PlanResult). `departure_unix`: the wall-clock time of t = 0 (0 =
    now; a traffic plan's departure is the same as ours)."""
    from planner_service.planner import Conditions, Hooks, plan

    conditions = conditions or Conditions()
    result = plan(params, harbour, start, goal, options, conditions, hooks or Hooks())
    request = plan_request_msg(
        harbour, start, goal, options, scenario, conditions.forecast, departure_unix, conditions.crossing,
        result.traffic,
    )  # fmt: skip
    request.scenario_sha256 = scenario_sha256
    return to_trajectory(result, params, harbour, request, scenario_sha256), result


def summary_msg(summary: dict) -> pb.PlanSummary:
    """PlanResult.summary() as the typed message (the service's PlanResponse.summary)."""
    fields = {f.name for f in pb.PlanSummary.DESCRIPTOR.fields}
    values = {k: v for k, v in summary.items() if k in fields and v is not None}
    values["phases"] = [pb.Phase(**p) for p in values.get("phases", [])]
    return pb.PlanSummary(**values)


def summary_dict(msg: pb.PlanSummary) -> dict:
    """The typed summary back as `dock plan --json`'s dict (every field, unset optionals None)."""
    out = {}
    for f in pb.PlanSummary.DESCRIPTOR.fields:
        if f.name == "phases":
            if msg.phases:  # as in-process: only a crossing has them
                out["phases"] = [{"name": p.name, "t0_s": p.t0_s, "t1_s": p.t1_s} for p in msg.phases]
            continue
        present = f.has_presence and not msg.HasField(f.name)
        if f.name in ("max_near_quay_speed_mps", "min_vessel_distance_m") and present:
            continue
        out[f.name] = None if present else getattr(msg, f.name)
    return out
