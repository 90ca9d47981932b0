"""`dock simulate`: fly a trajectory file in the closed-loop simulator and write a sea-trial-like log.

This command lives in the top-level app because it crosses packages: the trajectory file is read
with planner_service's reader, and sim/ only ever sees arrays (shared/DESIGN.md §2).
"""

from __future__ import annotations

import dataclasses
import json
import sys
from importlib import metadata
from pathlib import Path

import numpy as np
import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

import sim
from sim.errors import InputError, output_path


def simulate_command(
    trajectory: Path = typer.Argument(
        None, help="Trajectory file (*.traj.json) from `dock plan` (not with --method mpc)."
    ),
    output: Path = typer.Option(..., "-o", "--output", help="Log file to write (.mcap or .bag)."),
    wind: str = typer.Option(None, "--wind", help="Mean wind SPEED@FROM_DEG [m/s, deg], with gusts."),
    current: str = typer.Option(None, "--current", help="Constant current SPEED@TO_DEG [m/s, deg]."),
    seed: int = typer.Option(0, "--seed", help="Seed of the wind gusts and sensor noise."),
    log_format: str = typer.Option("mcap", "--format", help="mcap (ROS 2) or bag (ROS 1)."),
    extra_time: float = typer.Option(30.0, "--extra-time", help="Seconds simulated after the plan ends."),
    allow_unsafe: bool = typer.Option(False, "--allow-unsafe", help="Fly a plan whose verification failed."),
    no_faults: bool = typer.Option(
        False, "--no-faults", help="No wild points or NaN dropouts in current/voltage."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as one JSON object."),
    method: str = typer.Option(
        "plan", "--method", help="plan: fly the trajectory file; mpc: dock with the docking MPC."
    ),
    scenario: Path = typer.Option(None, "--scenario", help="Scenario TOML for --method mpc."),
    rrd: Path = typer.Option(None, "--rrd", help="Also write the Rerun views of the run to this .rrd file."),
    spawn: bool = typer.Option(
        False, "--spawn", help="Stream to a Rerun viewer on 127.0.0.1 while simulating."
    ),
    map_file: Path = typer.Option(
        None,
        "--map",
        help="Land for the contact checks (default: the plan's map, found by hash among the "
        "bundled maps, or the bundled map for the piren frame).",
    ),
    force_map: bool = typer.Option(
        False, "--force-map", help="Use --map even if its hash differs from the plan's."
    ),
    feedforward: str = typer.Option(
        "full",
        "--feedforward",
        help="DP feed-forward: full (inverse dynamics with C(nu)nu and the plan's "
        "forecast), thesis ((3.30) as printed) or anemometer (full with the measured wind load).",
    ),
    replan_every: float = typer.Option(
        None,
        "--replan-every",
        help="Re-solve the OCP from the measured state every SECONDS (>= the plan's step).",
    ),
) -> None:
    """Simulate the closed loop (publisher, DP with feed-forward, NSCA, thrusters, wind) on a plan.

    Examples:
      dock simulate s2.traj.json -o s2.mcap
      dock simulate s3.traj.json -o s3-wind.bag --format bag --wind 5@270 --seed 7
      dock simulate s2.traj.json -o s2.mcap --rrd s2.rrd
      dock simulate s3-wind.traj.json -o s3.mcap --wind 6@315 --replan-every 10 --json
      dock simulate --method mpc --scenario scenarios/s1.toml -o s1-mpc.mcap

    The hull is checked against the map's land at every physics step near land; a touch is a
    contact (fender spring-damper reaction, logged on /sim/contact, counted in the summary).
    """
    from planner_service.trajectory import read_trajectory
    from sim.electrical import ElectricalConfig
    from sim.environment import CurrentConfig, WindConfig, parse_current, parse_wind
    from sim.logwriter import LOG_FORMATS, write_bag, write_mcap
    from sim.loop import SimConfig, simulate
    from sim.vessel import load_vessel

    if log_format not in LOG_FORMATS:
        raise InputError(f"--format {log_format!r}: must be one of {', '.join(LOG_FORMATS)}")
    if not 0.0 <= extra_time <= 3600.0:
        raise InputError(f"--extra-time {extra_time}: must be in [0, 3600] s")
    output = output_path(output, "-o")
    rrd = output_path(rrd, "--rrd") if rrd else None
    wind_cfg = parse_wind(wind) if wind else WindConfig()
    current_cfg = parse_current(current) if current else CurrentConfig()
    if seed < 0:
        raise InputError(f"--seed {seed}: must be >= 0")
    if replan_every is not None and not replan_every > 0:
        raise InputError(f"--replan-every {replan_every:g}: must be > 0 s")
    params = load_vessel()
    cfg = SimConfig(extra_time_s=extra_time, seed=seed, wind=wind_cfg, current=current_cfg,
                    electrical=ElectricalConfig(enabled_faults=not no_faults), feedforward=feedforward)  # fmt: skip
    cfg.validate()
    if method not in ("plan", "mpc"):
        raise InputError(f"--method {method!r}: must be plan or mpc")
    if method == "mpc":
        if scenario is None or trajectory is not None:
            raise InputError(
                "--method mpc needs --scenario and no trajectory file (the MPC plans as it goes)"
            )
        if replan_every is not None:
            raise InputError("--replan-every re-plans an OCP-TP trajectory file; the MPC re-plans by itself")
        return _simulate_mpc(params, scenario, output, cfg, log_format, as_json, rrd, spawn)
    if trajectory is None:
        raise InputError("give a trajectory file (or --method mpc --scenario FILE)")
    traj = read_trajectory(trajectory)
    msg = traj.message
    harbour = resolve_map(msg, map_file, force_map, trajectory)
    forecast = plan_forecast(msg)
    cfg = dataclasses.replace(cfg, forecast=forecast)
    if replan_every is not None and (msg.method or "ocp") != "ocp":
        raise InputError(f"--replan-every re-solves the OCP; {trajectory} was planned with {msg.method!r}")
    problems = reverify(params, harbour, traj, forecast)
    if problems and not allow_unsafe:
        kinds = ", ".join(dict.fromkeys(p.split(" ")[0] for p in problems))
        raise InputError(f"{trajectory}: refused ({len(problems)} problem(s): {kinds}): {problems[0]}; pass "
                         "--allow-unsafe to fly it anyway")  # fmt: skip
    for p in problems:
        typer.echo(f"dock simulate: warning: flying an unsafe plan: {p}", err=True)
    if not msg.verification.safe and not allow_unsafe:
        raise InputError(
            f"{trajectory}: the plan's verification marked it unsafe (pass --allow-unsafe to fly it anyway)"
        )
    if [t.name for t in msg.vessel.thrusters] not in ([], [t.name for t in params.thrusters]):
        raise InputError(f"{trajectory}: planned for thrusters {[t.name for t in msg.vessel.thrusters]}, "
                         f"the vessel has {[t.name for t in params.thrusters]}")  # fmt: skip

    out = Console(stderr=True)
    with Progress(TextColumn("{task.description}"), BarColumn(), TimeElapsedColumn(), console=out,
                  transient=True, disable=not sys.stderr.isatty()) as bar:  # fmt: skip
        task = bar.add_task("simulating", total=1.0)
        live = LiveView(params, traj.message.provenance.scenario or trajectory.name) if spawn else None
        land = land_contact(params, harbour, traj.x[:2].T)
        progress = lambda f: bar.update(task, completed=f)  # noqa: E731
        if replan_every is not None:
            from dock.replan import fly_with_replanning
            from planner_service.planner import options_from_msg

            log = fly_with_replanning(params, harbour, traj.t, traj.x, traj.u, options_from_msg(msg.provenance.request.options),
                                      cfg, replan_every, forecast, land, progress, live)  # fmt: skip
        else:
            log = simulate(params, traj.t, traj.x, cfg, progress=progress, observer=live, land=land)
        bar.update(task, completed=1.0, description=f"writing {output.name}")
        record = run_record(cfg, msg.provenance.scenario, msg.method or "ocp", seed, {
            "trajectory_file": str(trajectory), "trajectory_sha256": traj.sha256,
            "map_name": msg.provenance.map_name, "map_sha256": msg.provenance.map_sha256, "frame": msg.frame.name,
            "contact_map_sha256": harbour.sha256 if harbour else "", "forecast": forecast.describe(),
            "replan_every_s": str(replan_every or ""), "unsafe_flown": json.dumps(problems),
        })  # fmt: skip
        writer = write_mcap if log_format == "mcap" else write_bag
        n_messages = writer(output, log, {"dock": record}, mode=f"{msg.method or 'ocp'}-tp")
    _report(log, params, n_messages, output, trajectory.name, as_json, rrd, spawn)


def reverify(params, harbour, traj, forecast) -> list[str]:
    """Why a trajectory file must not be flown, trusting nothing in it: the solver's own status, an
    independent re-run of the verification (hull against the map between nodes, jumps, bounds, end
    state, dynamics for OCP plans) and the file's safe flag. Empty when it may fly."""
    from planner_service.trajectory import state_array
    from planner_service.verify import verify_plan

    msg = traj.message
    problems = []
    if not msg.solver.converged:
        problems.append(
            f"the solver did not converge ({msg.solver.status or 'no status'}): an unconverged iterate"
        )
    ocp = (msg.method or "ocp") == "ocp"
    report = verify_plan(params, harbour, traj.t - traj.t[0], traj.x, traj.u, state_array(msg.goal) if
                         msg.HasField("goal") else traj.x[:, -1], forecast=forecast,
                         max_dynamics_error_m=0.1 if ocp else float("inf"))  # fmt: skip
    problems += [f"{v.kind} at t={v.time_s:.1f} s: {v.detail} ({v.value:.3g})" for v in report.violations]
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
            raise InputError(f"--map {map_file}: its SHA-256 {harbour.sha256[:12]}... differs from the map {where} was "
                             f"planned on ({want[:12]}...); pass --force-map to use it anyway")  # fmt: skip
        return harbour
    bundled = sorted(MAPS_DIR.glob("*.json"))
    for path in bundled:
        harbour = load_map(path)
        if want and harbour.sha256 == want:
            return harbour
    if msg.frame.name == "piren" and bundled:
        return load_map(MAPS_DIR / "trondheim.json")
    raise InputError(f"{where}: its map ({msg.provenance.map_name or 'unnamed'}) is not bundled and its frame is "
                     f"{msg.frame.name!r}: give --map for the contact checks")  # fmt: skip


def land_contact(params, harbour, track=None):
    """The contact checks against a map's land, clipped to 100 m around `track` ((K, 2) [north,
    east]: the plan, or start and goal) when given."""
    from sim.contact import LandContact, around_track

    region = around_track(np.asarray(track, dtype=float)) if track is not None else None
    return LandContact(params, [p.vertices for p in harbour.polygons], region=region)


def plan_forecast(msg):
    """The weather a trajectory file was planned for (calm when it names none)."""
    from planner_service.trajectory import forecast_from_msg
    from sim.environment import Forecast

    return forecast_from_msg(msg.forecast) if msg.HasField("forecast") else Forecast()


def _report(log, params, n_messages, output, name, as_json, rrd, spawn) -> None:
    summary = log.summary(params_max_rpm(params))
    summary.update(messages=n_messages, output=str(output))
    if rrd or spawn:
        show_log(output, rrd, spawn)
    if as_json:
        typer.echo(json.dumps(summary))
        return
    t = Table(title=f"simulation of {name}", show_header=False)
    for key, label, fmt in (
        ("duration_s", "duration", "{:.1f} s"), ("final_position_error_m", "final position error", "{:.3f} m"),
        ("final_heading_error_deg", "final heading error", "{:.2f} deg"),
        ("max_position_error_m", "max tracking error", "{:.3f} m"), ("E_mech", "E_mech (5.9, scaled)", "{:.3f}"),
        ("E_elec_kJ", "E_elec (true power)", "{:.2f} kJ"), ("contacts", "contacts with land", "{}"),
        ("max_impact_speed_mps", "max impact speed", "{:.3f} m/s"), ("max_penetration_m", "max penetration", "{:.3f} m"),
        ("min_clearance_m", "min hull clearance", "{:.3f} m"), ("replans", "re-plans (ok)", "{}"),
        ("replan_failures", "re-plans kept back", "{}"), ("replan_time_max_s", "longest re-plan", "{:.3f} s"),
        ("messages", "messages", "{}"), ("output", "written", "{}"),
    ):  # fmt: skip
        if summary.get(key) is None or (key.startswith("replan") and not log.replans):
            continue
        t.add_row(escape(label), escape(fmt.format(summary[key])))
    Console().print(t)


def run_record(cfg, scenario: str, method: str, seed: int, extra: dict) -> dict:
    """The provenance record of a simulated log (MCAP metadata and /dock/provenance)."""
    record = {
        "tool": "dock simulate", "tool_version": sim.__version__, "scenario": scenario, "method": method,
        "seed": str(seed), "wind": json.dumps(dataclasses.asdict(cfg.wind)),
        "current": json.dumps(dataclasses.asdict(cfg.current)), "sensor_faults": str(cfg.electrical.enabled_faults),
        "extra_time_s": str(cfg.extra_time_s), "start_time_ns": str(cfg.start_time_ns), **extra,
    }  # fmt: skip
    for lib in ("casadi", "numpy", "rosbags", "mcap"):
        record[f"version_{lib}"] = metadata.version(lib)
    return record


def _simulate_mpc(params, scenario_path: Path, output: Path, cfg, log_format, as_json, rrd, spawn) -> None:
    from planner_service.maps import sha256_file
    from planner_service.mpc import run_mpc
    from planner_service.scenarios import load_checked
    from sim.logwriter import write_bag, write_mcap

    sc, harbour, _ = load_checked(scenario_path)
    log, report = run_mpc(
        params,
        harbour,
        sc.start,
        sc.goal,
        sc.max_time_s,
        cfg,
        land=land_contact(params, harbour, np.array([sc.start[:2], sc.goal[:2]])),
    )
    record = run_record(cfg, sc.name, "mpc", cfg.seed, {
        "scenario_file": str(scenario_path), "scenario_sha256": sha256_file(scenario_path),
        "map_name": harbour.name, "map_sha256": harbour.sha256, "frame": harbour.frame,
        "mpc_replans": str(report["replans"]), "mpc_statuses": ",".join(report["statuses"]),
    })  # fmt: skip
    writer = write_mcap if log_format == "mcap" else write_bag
    n = writer(output, log, {"dock": record}, mode="mpc")
    _report(log, params, n, output, f"{sc.name} (MPC)", as_json, rrd, spawn)


def params_max_rpm(params):
    return np.array([t.max_rpm for t in params.thrusters])


class LiveView:
    """Streams the vessel and reference poses to a Rerun viewer (127.0.0.1) while simulating."""

    def __init__(self, params, name: str, every_s: float = 0.5):
        import rerun as rr

        from analytics.views import spawn_viewer

        self.rr, self.params, self.every, self.next_t = rr, params, every_s, 0.0
        spawn_viewer()
        rr.init("ferry-dock", recording_id=f"{name}-live")
        rr.connect_grpc("rerun+http://127.0.0.1:9876/proxy")

    def __call__(self, t, state, ref_pose, tau) -> None:
        if t < self.next_t:
            return
        from analytics.views import BLUE, RED, _hull_strips

        self.next_t = t + self.every
        self.rr.set_time("time", duration=t)
        self.rr.log(
            "live/vessel", self.rr.LineStrips2D(_hull_strips(self.params, state[:3, None]), colors=[BLUE])
        )
        self.rr.log(
            "live/reference",
            self.rr.LineStrips2D(_hull_strips(self.params, np.asarray(ref_pose)[:, None]), colors=[RED]),
        )


def show_log(log_path: Path, rrd: Path | None, spawn: bool) -> None:
    """The full views of a written log (through the analytics, so the metrics are there too)."""
    from analytics.cli import view

    view(log_path, rrd=rrd, spawn=spawn, map_file=None, db=None, topics=None)
