"""The top-level pipelines: plan a scenario, fly a plan (or the MPC) in closed loop, write its log.

`dock simulate`, `dock demo`, `dock study` and the tests call these; the commands only parse and
print. They live in the top-level app because they cross packages: plans come from planner_service
(trajectory files are read with its reader) and sim/ only ever sees arrays (docs/design.md §2).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from planner_service.checked import CheckedPlan, check_trajectory_file, land_contact
from sim.errors import InputError
from sim.loop import SimConfig, SimLog
from sim.provenance import provenance_record, sha256_file
from sim.vessel import VesselParams, load_vessel

Progress = Callable[[float], None]  # fraction of the run simulated, 0..1


@dataclass(frozen=True)
class FlightOptions:
    """How a plan is flown, beyond the simulator's SimConfig: re-planned every `replan_every`
    seconds (None: not), a crossing's berth phase with `berth_cfg` (sim.berth.BerthConfig), among
    `traffic_file`'s vessels (else the plan's), departing at `departure_unix` (0: the plan's), with
    `progress(fraction)` and a live `observer` (the Rerun view) watching."""

    replan_every: float | None = None
    berth_cfg: object = None
    traffic_file: Path | None = None
    departure_unix: float = 0.0
    progress: Progress | None = None
    observer: object = None


@dataclass
class Flight:
    """One closed-loop run: the simulated log and what was written."""

    log: SimLog
    name: str  # for tables: the plan file's or the scenario's name
    output: Path | None = None
    messages: int = 0
    problems: list[str] = field(default_factory=list)  # why the plan should not have flown (--allow-unsafe)
    report: dict = field(default_factory=dict)  # the MPC's re-plans
    warnings: list[str] = field(default_factory=list)  # e.g. planned for another vessel file
    params: VesselParams | None = None  # the vessel flown (None: the bundled default)


@dataclass
class PlannedScenario:
    """A bundled or user scenario, planned: the message to write and the arrays to fly."""

    scenario: object  # planner_service.scenarios.Scenario
    harbour: object  # planner_service.maps.HarbourMap
    clearance: dict  # start/goal clearance to land [m]
    trajectory: object  # docking.v1.Trajectory
    result: object  # planner_service.planner.PlanResult
    options: object  # planner_service.planner.PlanOptions


# --- planning ----------------------------------------------------------------------------------


def plan_scenario(
    scenario_path: Path, method: str = "ocp", forecast=None, progress=None, vessel: VesselParams | None = None
) -> PlannedScenario:
    """Load a scenario (start and goal checked in water) and plan it with `method` for `forecast`
    (calm by default), with the scenario's time limit, docking flag and traffic (its prediction,
    at its departure), for `vessel` (default: the bundled milliAmpere)."""
    from planner_service.messages import plan_trajectory
    from planner_service.planner import Conditions, Hooks, PlanOptions
    from planner_service.scenarios import load_checked
    from sim.environment import Forecast

    sc, harbour, clearance = load_checked(scenario_path)
    options = PlanOptions(method=method, max_time_s=sc.max_time_s, docking=sc.docking)
    traffic = None
    if sc.traffic_path is not None:
        from planner_service.avoidance import TrafficPlan
        from sim.traffic.vessels import load_traffic

        loaded = load_traffic(sc.traffic_path, harbour.origin, at_unix=sc.departure_unix or None)
        traffic = TrafficPlan(loaded, sc.departure_unix or loaded.reference_t_unix())
    traj, result = plan_trajectory(
        vessel or load_vessel(),
        harbour,
        sc.start,
        sc.goal,
        options,
        scenario=sc.name,
        scenario_sha256=sha256_file(scenario_path),
        departure_unix=traffic.departure_unix if traffic else 0.0,
        conditions=Conditions(forecast=forecast or Forecast(), traffic=traffic),
        hooks=Hooks(progress=progress),
    )
    return PlannedScenario(sc, harbour, clearance, traj, result, options)


# --- flying ------------------------------------------------------------------------------------


def crossing_berths(harbour, msg) -> tuple:
    """(start, goal) sim.berth.BerthGeometry of a crossing's trajectory message (None for an end
    that is not a berth, or without a map)."""
    from planner_service.berths import find_berth

    if harbour is None:
        return None, None
    ends = (msg.from_berth, msg.to_berth)
    return tuple(find_berth(harbour, b, "the plan's berth").geometry if b else None for b in ends)


def berth_rig(params: VesselParams, harbour, msg, cfg: SimConfig, berth_cfg):
    """The berth phase of a crossing's flight (sim.berth), or None when the plan ends at no berth."""
    from planner_service.berths import find_berth
    from sim.berth import BerthController, BerthRig, hold_force_for, mean_load_at_berth, side_sensors

    berth_cfg.validate()  # wherever it was built (a command, the study, a sweep, the envelope)
    start, goal = crossing_berths(harbour, msg)
    if goal is None:
        return None
    berth = find_berth(harbour, msg.to_berth, "the plan's to_berth")
    hold = berth_cfg.hold_force_n
    if hold is None:
        hold = hold_force_for(params, goal, cfg.forecast, berth_cfg.friction)
    phases = [(p.name, p.t0_s, p.t1_s) for p in msg.phases]
    t_berth = next((t0 for n, t0, _ in phases if n == "berth"), float(msg.t[-1]))
    away = max(mean_load_at_berth(goal, cfg.forecast, params)[0], 0.0)
    controller = BerthController(
        params, goal, side_sensors(params, berth.side), berth_cfg, t_berth, hold, away
    )
    import shapely

    near = harbour.polygons_near(shapely.Point(*goal.moored[:2]).buffer(1.0), 30.0)
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, BERTH_SENSOR_STREAM]))
    return BerthRig(controller, [p.shape.exterior for p in near], rng, phases, start)


BERTH_SENSOR_STREAM = 33  # the range sensors draw from their own generator (seeded with the run's seed)


def fly(
    params,
    harbour,
    t,
    x,
    u,
    cfg: SimConfig,
    flight: FlightOptions = FlightOptions(),
    *,
    options=None,
    berth=None,
    traffic=None,
) -> SimLog:
    """Fly the plan (t, x, u) in sim's closed loop with contact checks against `harbour`; with
    `flight.replan_every`, re-solve the OCP (with `options`) from the measured state that often; `berth`
    (sim.berth.BerthRig): a crossing's berth phase and its fenders; `traffic`
    (sim.traffic.world.TrafficWorld): other vessels, measured in the log and re-planned around."""
    from sim.loop import simulate

    fenders = () if berth is None else (berth.start_geometry, berth.controller.geometry)
    land = land_contact(params, harbour, x[:2].T, fenders)
    if flight.replan_every is None:
        log = simulate(
            params, t, x, cfg, progress=flight.progress, observer=flight.observer, land=land, berth=berth
        )
    elif berth is not None:
        raise InputError("--replan-every: re-planning a crossing is not supported yet (fly it without)")
    else:
        from dock.closed_loop import fly_with_replanning

        log = fly_with_replanning(params, harbour, t, x, u, options, cfg, flight, land=land, traffic=traffic)
    log.traffic = traffic
    return log


def traffic_world(
    msg, harbour, cfg: SimConfig, truth_file: Path | None, departure_unix: float, duration_s: float
):
    """The other vessels a plan flies among (sim.traffic.world.TrafficWorld): `truth_file`'s true
    motion, else the traffic the plan recorded (flown as predicted); departing at `departure_unix`
    (0: the plan's). None when neither has vessels."""
    from planner_service.messages import traffic_from_msg
    from sim.defaults import SAFETY_RADIUS_M
    from sim.traffic.vessels import load_traffic
    from sim.traffic.world import TrafficWorld

    departure = departure_unix or msg.departure_unix
    recorded = (
        traffic_from_msg(msg.traffic, departure, "the plan's traffic") if msg.HasField("traffic") else None
    )
    truth = (
        load_traffic(truth_file, harbour.origin, at_unix=departure)
        if truth_file
        else (recorded and recorded.traffic)
    )
    if truth is None or not truth.vessels:
        return None
    radius = recorded.safety_radius_m if recorded else SAFETY_RADIUS_M
    return TrafficWorld.build(truth, departure, duration_s, harbour.origin, cfg.seed, radius)


def fly_checked(
    plan: CheckedPlan,
    cfg: SimConfig,
    flight: FlightOptions = FlightOptions(),
) -> tuple[Flight, dict]:
    """Fly a checked plan as `flight` says (its forecast fed forward; other vessels: the
    traffic file's, else the plan's, see `traffic_world`); the flight and its provenance record."""
    replan_every, traffic_file, departure_unix = (
        flight.replan_every,
        flight.traffic_file,
        flight.departure_unix,
    )
    from planner_service.messages import options_from_msg

    traj, msg = plan.trajectory, plan.trajectory.message
    method = msg.method or "ocp"
    if replan_every is not None and method != "ocp":
        raise InputError(f"--replan-every re-solves the OCP; {plan.path} was planned with {method!r}")
    start_ns = int(round(departure_unix * 1e9)) if departure_unix else departure_ns(msg, cfg.start_time_ns)
    cfg = dataclasses.replace(cfg, forecast=plan.forecast, start_time_ns=start_ns)
    from planner_service.avoidance import MAX_WAIT_S

    world = traffic_world(
        msg,
        plan.harbour,
        cfg,
        traffic_file,
        departure_unix,
        float(traj.t[-1]) + cfg.extra_time_s + MAX_WAIT_S,
    )
    options = options_from_msg(msg.provenance.request.options) if replan_every is not None else None
    from sim.berth import BerthConfig

    berth_cfg = flight.berth_cfg or BerthConfig()
    params = plan.params or load_vessel()
    rig = berth_rig(params, plan.harbour, msg, cfg, berth_cfg)
    log = fly(
        params, plan.harbour, traj.t, traj.x, traj.u, cfg, flight, options=options, berth=rig, traffic=world
    )
    if msg.traffic.encounters:  # the plan's COLREGs encounters, published in the log (sim.traffic.colregs)
        from google.protobuf.json_format import MessageToDict

        planned = [MessageToDict(e, preserving_proto_field_name=True) for e in msg.traffic.encounters]
        log.encounters = planned + (log.encounters or [])  # then the re-planning loop's duty changes
    record = log_record(
        "dock simulate",
        cfg,
        msg.provenance.scenario,
        method,
        {
            "trajectory_file": str(plan.path),
            "trajectory_sha256": traj.sha256,
            "map_name": msg.provenance.map_name,
            "map_sha256": msg.provenance.map_sha256,
            "frame": msg.frame.name,
            "contact_map_sha256": plan.harbour.sha256 if plan.harbour else "",
            "replan_every_s": str(replan_every or ""),
            "unsafe_flown": json.dumps(plan.problems),
            **vessel_record(params),
            **({"berth": json.dumps(dataclasses.asdict(berth_cfg)), "berth_id": msg.to_berth} if rig else {}),
            **(traffic_record(world, traffic_file) if world else {}),
        },
    )
    return Flight(log, plan.path.name, problems=plan.problems, warnings=plan.warnings, params=params), record


def traffic_record(world, traffic_file: Path | None) -> dict:
    """The provenance of a run's traffic: its file's hash (or the plan's), the AIS sentences sent."""
    return {
        "traffic_file": str(traffic_file or ""),
        "traffic_sha256": world.truth.sha256,
        "traffic_vessels": ",".join(v.id for v in world.truth.vessels),
        "safety_radius_m": str(world.safety_radius_m),
        "ais_sentences": str(len(world.lines)),
    }


def departure_ns(msg, default_ns: int) -> int:
    """The log's clock starts at the plan's departure (one clock for plan, log and exports); plans
    made before departures were recorded fly on `default_ns`."""
    return int(round(msg.departure_unix * 1e9)) if msg.departure_unix > 0 else default_ns


def vessel_record(params: VesselParams) -> dict:
    """The vessel's part of a log's provenance: its file and that file's SHA-256."""
    return {"vessel_name": params.name, "vessel_file": params.source, "vessel_sha256": params.sha256}


def fly_trajectory_file(
    trajectory: Path,
    cfg: SimConfig,
    flight: FlightOptions = FlightOptions(),
    *,
    map_file: Path | None = None,
    force_map: bool = False,
    allow_unsafe: bool = False,
    vessel: VesselParams | None = None,
    strict_vessel: bool = False,
) -> tuple[Flight, dict]:
    """Read, re-verify (planner_service.checked) and fly a trajectory file (see `fly_checked`);
    returns the flight and its provenance record."""
    plan = check_trajectory_file(trajectory, map_file, force_map, allow_unsafe, vessel, strict_vessel)
    return fly_checked(plan, cfg, flight)


def fly_plan_to_files(
    traj,
    result,
    key: str,
    out: Path,
    cfg: SimConfig,
    params: VesselParams,
    flight: FlightOptions = FlightOptions(),
) -> dict:
    """A study run's plan kept and flown: its trajectory file and MCAP log written in `out` under
    `key`, and what the study tabulates (the plan's and the simulator's summaries), or the plan's
    failure."""
    from planner_service.trajectory import write_trajectory

    info = {"log": str(out / f"{key}.mcap")}
    if not result.ok:
        return {**info, "error": f"plan failed: {result.reason}"}
    path = out / f"{key}.traj.json"
    write_trajectory(traj, path)
    info.update(plan=result.summary(), trajectory=str(path))
    flight, record = fly_trajectory_file(path, cfg, flight, vessel=params)
    record.update(tool="dock study")
    write_log(flight, Path(info["log"]), record, mode="ocp")
    info["sim"] = flight.log.summary(np.array([t.max_rpm for t in params.thrusters]), params)
    return info


def fly_mpc(
    scenario_path: Path, cfg: SimConfig, progress: Progress | None = None, vessel: VesselParams | None = None
) -> tuple[Flight, dict]:
    """Dock a scenario with the docking MPC (it plans as it goes); the flight and its provenance."""
    from dock.closed_loop import run_mpc
    from planner_service.scenarios import load_checked

    params = vessel or load_vessel()
    sc, harbour, _ = load_checked(scenario_path)
    land = land_contact(params, harbour, np.array([sc.start[:2], sc.goal[:2]]))  # the MPC's region is 60 m
    log, report = run_mpc(
        params, harbour, sc.start, sc.goal, sc.max_time_s, cfg, progress=progress, land=land
    )
    record = log_record(
        "dock simulate",
        cfg,
        sc.name,
        "mpc",
        {
            "scenario_file": str(scenario_path),
            "scenario_sha256": sha256_file(scenario_path),
            "map_name": harbour.name,
            "map_sha256": harbour.sha256,
            "frame": harbour.frame,
            "mpc_replans": str(report["replans"]),
            "mpc_statuses": ",".join(report["statuses"]),
            **vessel_record(params),
        },
    )
    return Flight(log, f"{sc.name} (MPC)", report=report, params=params), record


def write_log(flight: Flight, output: Path, record: dict, mode: str, log_format: str = "mcap") -> Flight:
    """Write the flight's log (MCAP or ROS 1 bag) with its provenance record."""
    from sim.logwriter import write_bag, write_mcap

    writer = write_mcap if log_format == "mcap" else write_bag
    flight.messages = writer(output, flight.log, {"dock": record}, mode=mode)
    flight.output = output
    return flight


def log_record(tool: str, cfg: SimConfig, scenario: str, method: str, extra: dict) -> dict:
    """The provenance record of a simulated log (MCAP metadata and /dock/provenance)."""
    return provenance_record(
        tool,
        seed=cfg.seed,
        parameters={
            "scenario": scenario,
            "method": method,
            "wind": dataclasses.asdict(cfg.wind),
            "current": dataclasses.asdict(cfg.current),
            "sensor_faults": str(cfg.electrical.enabled_faults),
            "feedforward": cfg.feedforward,
            "extra_time_s": str(cfg.extra_time_s),
            "start_time_ns": str(cfg.start_time_ns),
            **extra,
        },
    )


# --- identification manoeuvres ------------------------------------------------------------------


def fly_excitation(
    model: VesselParams,
    duration_s: float,
    cfg: SimConfig,
    *,
    plant: VesselParams | None = None,
    dofs=None,
    navigation=None,
    name: str = "excitation",
    direct_every_s: tuple[float, float] | None = None,
) -> Flight:
    """Fly sim.excitation's manoeuvre (surge, sway and yaw steps, or only `dofs`) in open water with
    the DP believing `model` while the physics integrates `plant` (default: the same vessel), and
    record what `navigation` (sim.navigation; default every tick, exact) reports. With
    `direct_every_s`, the modes alternate every (min, max) s between the DP and an operator flying
    the thrusters directly (sim.excitation.DirectControl), as in the real sea-trial logs."""
    from sim.excitation import DOFS, DirectControl, excitation_trajectory, mode_spans
    from sim.loop import simulate

    t, x = excitation_trajectory(duration_s, cfg.seed, dofs or DOFS)
    direct = None
    if direct_every_s is not None:
        direct = DirectControl(plant or model, mode_spans(duration_s, cfg.seed, direct_every_s), cfg.seed)
    flight = Flight(
        simulate(model, t, x, cfg, plant_params=plant, direct=direct), name, params=plant or model
    )
    if navigation is not None:
        measure_navigation(flight, navigation, cfg.seed)
    return flight


def measure_actuators(flight: Flight, rpm_sigma: float, azimuth_sigma_deg: float, seed: int) -> None:
    """White noise on the logged propeller speeds [rpm] and azimuths [deg], as a real log's
    measurements carry (the noise from its own stream of the seed)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x616374]))  # "act"
    log = flight.log
    log.rpm = log.rpm + rng.normal(0.0, rpm_sigma, log.rpm.shape)
    log.azimuth = log.azimuth + rng.normal(0.0, np.radians(azimuth_sigma_deg), log.azimuth.shape)


def measure_navigation(flight: Flight, sensor, seed: int) -> None:
    """What the log's navigation topics report (sim.navigation): every tick, or a sensor's rate and
    noise (the noise from its own stream of the seed)."""
    from sim.navigation import IDEAL, sample_navigation

    if sensor != IDEAL:
        rng = np.random.default_rng(np.random.SeedSequence([seed, 0x6E6176]))  # "nav"
        flight.log.nav_ticks, flight.log.nav_state = sample_navigation(
            flight.log.t, flight.log.state, sensor, rng
        )
