"""Trajectory files checked before they fly: read, re-verified against their map trusting nothing
in them, and matched to the vessel that flies them; and a plan held against a second vessel
(`dock plan --check-vessel`). Used by `dock simulate`, sweeps, the study and `dock plan`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sim.errors import InputError
from sim.loop import SimConfig, SimLog
from sim.vessel import VesselParams, bundled_vessel_with, load_vessel


def land_contact(params: VesselParams, harbour, track=None, berths=()):
    """The contact checks against a map's land, clipped to 100 m around `track` ((K, 2) [north,
    east]: the plan, or start and goal) when given; `berths` (sim.berth.BerthGeometry) add their
    fenders (a strip fender_m thick along the quay edge, with the land's contact law and friction)."""
    from sim.contact import LandContact, around_track

    region = around_track(np.asarray(track, dtype=float)) if track is not None else None
    fenders = [g.fender_polygon() for g in berths if g is not None and g.fender_m > 0]
    return LandContact(params, [p.vertices for p in harbour.polygons] + fenders, region=region)


@dataclass
class CheckedPlan:
    """A trajectory file read and re-verified against its map: all that flying it needs (a sweep
    checks a plan once and flies it many times)."""

    path: Path
    trajectory: object  # planner_service.trajectory.LoadedTrajectory
    harbour: object  # the land of the contact checks
    forecast: object  # the weather it was planned for (the feed-forward's)
    problems: list[str]  # why it should not fly (non-empty only with allow_unsafe)
    params: VesselParams | None = None  # the vessel it flies with (the controller's, and the plant's)
    warnings: list[str] = field(default_factory=list)  # e.g. planned for another vessel file


def check_trajectory_file(
    trajectory: Path,
    map_file: Path | None = None,
    force_map: bool = False,
    allow_unsafe: bool = False,
    vessel: VesselParams | None = None,
    strict_vessel: bool = False,
) -> CheckedPlan:
    """Read and re-verify a trajectory file, trusting nothing in it, against `vessel` (default: the
    bundled milliAmpere); a plan that fails is refused (InputError) unless `allow_unsafe`, as is one
    planned for other thrusters. A plan made with another vessel file gets a warning naming both
    hashes (`strict_vessel`: refused)."""
    from planner_service.trajectory import read_trajectory

    traj = read_trajectory(trajectory)
    msg = traj.message
    # without --vessel: the bundled vessel the plan was made for, else the default
    params = vessel or bundled_vessel_with(msg.vessel_sha256 or msg.vessel.config_sha256) or load_vessel()
    if traj.u.shape[0] != 2 * params.n_thrusters:
        raise InputError(
            f"{trajectory}: its inputs are for {traj.u.shape[0] // 2} thrusters, vessel {params.name} has "
            f"{params.n_thrusters} ({', '.join(t.name for t in params.thrusters)})"
        )
    harbour = resolve_map(msg, map_file, force_map, trajectory)
    forecast = plan_forecast(msg)
    problems = reverify(params, harbour, traj, forecast)
    if problems and not allow_unsafe:
        kinds = ", ".join(dict.fromkeys(p.split(" ")[0] for p in problems))
        raise InputError(
            f"{trajectory}: refused ({len(problems)} problem(s): {kinds}): {problems[0]}; pass "
            "allow_unsafe to fly it anyway",
            ("allow_unsafe",),
        )
    planned = [t.name for t in msg.vessel.thrusters]
    if planned not in ([], [t.name for t in params.thrusters]):
        raise InputError(
            f"{trajectory}: planned for thrusters {planned}, the vessel has "
            f"{[t.name for t in params.thrusters]}"
        )
    warnings = vessel_mismatch(
        trajectory, msg.vessel_sha256 or msg.vessel.config_sha256, params, strict_vessel
    )
    return CheckedPlan(Path(trajectory), traj, harbour, forecast, problems, params, warnings)


def vessel_mismatch(what, planned_sha256: str, params: VesselParams, strict: bool) -> list[str]:
    """[a warning] when `what` was made with another vessel file than `params` (InputError when
    `strict`); [] when they agree or the plan does not say."""
    if not planned_sha256 or planned_sha256 == params.sha256:
        return []
    text = (
        f"{what} was planned for vessel file sha256 {planned_sha256[:12]}, flown with {params.source or params.name} "
        f"(sha256 {params.sha256[:12]})"
    )
    if strict:
        raise InputError(f"{text}: refused (--strict-vessel)")
    return [text]


def reverify(params, harbour, traj, forecast) -> list[str]:
    """Why a trajectory file must not be flown, trusting nothing in it: the solver's own status, an
    independent re-run of the verification (hull against the map between nodes, jumps, bounds, end
    state, dynamics for OCP plans, the distance to the traffic it was planned against) and the
    file's safe flag. Empty when it may fly."""
    from planner_service.messages import traffic_from_msg
    from planner_service.trajectory import state_array
    from planner_service.verify import UNSAFE_KINDS, Tolerances, verify_plan

    msg = traj.message
    problems = []
    if not msg.solver.converged:
        problems.append(
            f"the solver did not converge ({msg.solver.status or 'no status'}): an unconverged iterate"
        )
    ocp = (msg.method or "ocp") == "ocp"
    goal = state_array(msg.goal) if msg.HasField("goal") else traj.x[:, -1]
    planned = (
        traffic_from_msg(msg.traffic, msg.departure_unix, "the plan's traffic")
        if msg.HasField("traffic")
        else None
    )
    report = verify_plan(
        params,
        harbour,
        traj.t - traj.t[0],
        traj.x,
        traj.u,
        goal,
        Tolerances(max_dynamics_error_m=0.1 if ocp else float("inf")),
        forecast=forecast,
        traffic=(planned, list(planned.traffic.vessels)) if planned else None,  # every vessel, slotted or not
    )
    problems += [f"{v.kind} at t={v.time_s:.1f} s: {v.detail} ({v.value:.3g})" for v in report.violations
                 if v.kind in UNSAFE_KINDS]  # a relaxed rule of the road is reported in the plan, not refused
    if not msg.verification.safe:
        problems.append("flag: the plan's verification marked it unsafe")
    return problems


def resolve_map(msg, map_file: Path | None, force: bool, where: Path):
    """The land a plan is flown against: --map (checked against the plan's map hash unless --force-map),
    else the bundled map with the plan's hash, else the bundled map when the frame is `piren`."""
    from planner_service import MAPS_DIR
    from planner_service.maps import load_map

    want = msg.provenance.map_sha256
    if map_file is not None:
        harbour = load_map(map_file)
        if want and harbour.sha256 != want and not force:
            raise InputError(
                f"map_file {map_file}: its SHA-256 {harbour.sha256[:12]}... differs from the map {where} was "
                f"planned on ({want[:12]}...); pass force_map to use it anyway",
                ("map_file", "force_map"),
            )
        return harbour
    bundled = sorted(MAPS_DIR.glob("*.json"))
    for path in bundled:
        harbour = load_map(path)
        if want and harbour.sha256 == want:
            return harbour
    if msg.frame.name == "piren" and bundled:
        return load_map(MAPS_DIR / "trondheim.json")
    raise InputError(
        f"{where}: its map ({msg.provenance.map_name or 'unnamed'}) is not bundled and its frame is "
        f"{msg.frame.name!r}: give --map for the contact checks"
    )


def plan_forecast(msg):
    """The weather a trajectory file was planned for (calm when it names none)."""
    from planner_service.trajectory import forecast_from_msg
    from sim.environment import Forecast

    return forecast_from_msg(msg.forecast) if msg.HasField("forecast") else Forecast()


def check_on_vessel(trajectory: Path, other_file: Path, cfg: SimConfig | None = None) -> dict:
    """How much a plan relies on its vessel model: the plan re-verified on `other_file`'s vessel
    (its inputs integrated there: hull clearance, dynamics error) and flown closed loop with the
    project's DP and allocation (which believe the plan's vessel) on that vessel as the plant,
    beside the same flight on the plan's own vessel: hull clearance, final error, peak thrust demand."""
    from planner_service.trajectory import state_array
    from planner_service.verify import verify_plan
    from sim.loop import simulate

    other = load_vessel(other_file)
    plan = check_trajectory_file(trajectory, allow_unsafe=True)
    own = plan.params
    if other.n_thrusters != own.n_thrusters:
        raise InputError(
            f"check_vessel {other_file}: {other.n_thrusters} thrusters, the plan's vessel {own.n_thrusters}",
            ("check_vessel",),
        )
    traj, msg = plan.trajectory, plan.trajectory.message
    cfg = dataclasses.replace(cfg or SimConfig(), forecast=plan.forecast)
    goal = state_array(msg.goal) if msg.HasField("goal") else traj.x[:, -1]
    land = land_contact(own, plan.harbour, traj.x[:2].T)
    out = {"vessel_file": str(other_file), "vessel_sha256": other.sha256, "plan_vessel_sha256": own.sha256}
    for key, plant in (("plan_vessel", own), ("check_vessel", other)):
        report = verify_plan(
            plant, plan.harbour, traj.t - traj.t[0], traj.x, traj.u, goal, forecast=plan.forecast
        )
        log = simulate(own, traj.t, traj.x, cfg, land=land, plant_params=plant)
        out[key] = {
            "verification_min_clearance_m": report.min_clearance_m,
            "verification_open_loop_drift_m": report.open_loop_drift_m,
            "closed_loop_min_clearance_m": log.min_clearance_m,
            "closed_loop_contacts": len(log.contacts),
            "final_position_error_m": float(np.hypot(*(log.state[:2, -1] - goal[:2]))),
            "final_heading_error_deg": float(
                np.degrees(abs(np.angle(np.exp(1j * (log.state[2, -1] - goal[2])))))
            ),
            "peak_thrust_demand_n": _peak_thrust_demand(own, log),
        }
    return out


def _peak_thrust_demand(params: VesselParams, log: SimLog) -> float:
    """The largest thrust any thruster was commanded (its rpm command through the thruster model) [N]."""
    return float(max(np.abs(t.thrust(log.rpm_cmd[i])).max() for i, t in enumerate(params.thrusters)))
