"""`dock simulate`: fly a trajectory file in the closed-loop simulator and write a sea-trial-like log.

The command parses and prints; the pipeline (read, re-verify, fly, write) is dock.pipeline's.
"""

from __future__ import annotations

import sys
from contextlib import contextmanager
from pathlib import Path

import typer

from analytics.tables import console as wide_console
from sim.errors import InputError, output_path
from sim.jsonout import dumps


def simulate_command(
    trajectory: Path = typer.Argument(
        None, help="Trajectory file (*.traj.json) from `dock plan` (not with --method mpc)."
    ),
    output: Path = typer.Option(..., "-o", "--output", help="Log file to write (.mcap or .bag)."),
    wind: str = typer.Option(None, "--wind", help="Mean wind SPEED@FROM_DEG \\[m/s, deg], with gusts."),
    current: str = typer.Option(None, "--current", help="Constant current SPEED@TO_DEG \\[m/s, deg]."),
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
        help="Re-solve the OCP from the measured state every SECONDS (>= 1 s, or the plan's step if shorter).",
    ),
    vessel: Path = typer.Option(
        None, "--vessel", help="Vessel TOML or bundled name flown (default: the plan's bundled vessel, else milliampere)."
    ),
    strict_vessel: bool = typer.Option(
        False, "--strict-vessel", help="Refuse a plan made for another vessel file (default: a warning)."
    ),
    navigation: str = typer.Option(
        "ideal",
        "--navigation",
        help="What the log's pose and twist report: ideal (every tick) or milliampere (3.7 Hz, noise).",
    ),
    hold: float = typer.Option(
        60.0, "--hold", help="A crossing: seconds held against the fenders at the berth."
    ),
    contact_speed: float = typer.Option(
        0.05, "--contact-speed", help="A crossing: the berthing controller's speed \\[m/s] towards the quay."
    ),
    hold_force: float = typer.Option(
        None,
        "--hold-force",
        help="A crossing: the push \\[N] against the fenders to start from (default: from the forecast).",
    ),
    fixed_hold: bool = typer.Option(
        False,
        "--fixed-hold",
        help="A crossing: hold with that push alone, not on what the hold measures (slide, gap, anemometer).",
    ),
    traffic: Path = typer.Option(
        None,
        "--traffic",
        help="Other vessels' true motion (dock-traffic/1 JSON or an AIS log; default: the traffic the plan "
        "recorded, flown as predicted).",
    ),
    depart: str = typer.Option(
        None, "--depart", help="The run's t = 0: UNIX seconds or ISO-8601 (default: the plan's departure)."
    ),
) -> None:
    """Simulate the closed loop (publisher, DP with feed-forward, NSCA, thrusters, wind) on a plan.

    Examples:
      dock simulate s2.traj.json -o s2.mcap
      dock simulate s3.traj.json -o s3-wind.bag --format bag --wind 5@270 --seed 7
      dock simulate s2.traj.json -o s2.mcap --rrd s2.rrd
      dock simulate s3-wind.traj.json -o s3.mcap --wind 6@315 --replan-every 10 --json
      dock simulate --method mpc --scenario scenarios/s1.toml -o s1-mpc.mcap
      dock simulate s2.traj.json -o s2.mcap --vessel identified.toml --navigation milliampere
      dock simulate crossing.traj.json -o crossing.mcap --wind 6@315 --hold 60 --json
      dock simulate s3-stop.traj.json -o s3-stop.mcap --traffic s3-stopping-boat.truth.json --replan-every 1

    The hull is checked against the map's land at every physics step near land; a touch is a
    contact (fender spring-damper reaction, logged on /sim/contact, counted in the summary). A
    crossing (dock plan --to-berth) ends with the berth phase: contact at --contact-speed, then a
    push against the fenders for --hold seconds (friction holds it along the quay).
    """
    from dock.pipeline import FlightOptions, fly_mpc, fly_trajectory_file, measure_navigation, write_log
    from sim.electrical import ElectricalConfig
    from sim.environment import CurrentConfig, WindConfig, parse_current, parse_wind
    from sim.loop import SimConfig
    from sim.navigation import parse_navigation
    from sim.vessel import load_vessel

    check_options(method, trajectory, scenario, log_format, extra_time, seed, replan_every)
    sensor = parse_navigation(navigation)
    output = output_path(output, "-o")
    rrd = output_path(rrd, "--rrd") if rrd else None
    cfg = SimConfig(
        extra_time_s=extra_time,
        seed=seed,
        wind=parse_wind(wind) if wind else WindConfig(),
        current=parse_current(current) if current else CurrentConfig(),
        electrical=ElectricalConfig(enabled_faults=not no_faults),
        feedforward=feedforward,
    )
    cfg.validate()
    berth_cfg = _berth_config(hold, contact_speed, hold_force, not fixed_hold)
    departure = _traffic_options(traffic, depart, method)
    from planner_service.scenarios import resolve_traffic

    traffic = resolve_traffic(traffic)
    params = load_vessel(vessel) if vessel is not None else None  # None: the plan's bundled vessel
    with progress_bar() as progress:
        if method == "mpc":
            flight, record = fly_mpc(scenario, cfg, progress, vessel=params)
        else:
            live = _live_view(params or load_vessel(), trajectory.name) if spawn else None
            flight, record = fly_trajectory_file(
                trajectory,
                cfg,
                flight=FlightOptions(
                    replan_every=replan_every,
                    berth_cfg=berth_cfg,
                    traffic_file=traffic,
                    departure_unix=departure,
                    progress=progress,
                    observer=live,
                ),
                map_file=map_file,
                force_map=force_map,
                allow_unsafe=allow_unsafe,
                vessel=params,
                strict_vessel=strict_vessel,
            )
        measure_navigation(flight, sensor, seed)
        mode = "mpc" if method == "mpc" else f"{record['method']}-tp"
        write_log(flight, output, record, mode, log_format)
    for p in flight.problems:
        typer.echo(f"dock simulate: warning: flying an unsafe plan: {p}", err=True)
    for w in flight.warnings:
        typer.echo(f"dock simulate: warning: {w}", err=True)
    if rrd or spawn:  # Rerun (and the analytics behind the views) only when asked for
        from analytics.pipeline import record_views

        record_views(output, rrd=rrd, spawn=spawn)
    print_flight(flight, as_json)


def _live_view(params, name: str):
    from analytics.views import LiveView

    return LiveView(params, name)


def _berth_config(hold: float, contact_speed: float, hold_force: float | None, measured: bool = True):
    """sim.berth.BerthConfig from the options, checked (exit 2 naming the option)."""
    from sim.berth import BerthConfig

    cfg = BerthConfig(
        contact_speed_mps=contact_speed, hold_s=hold, hold_force_n=hold_force, measured=measured
    )
    cfg.validate()
    return cfg


def _traffic_options(traffic: Path | None, depart: str | None, method: str) -> float:
    """--depart as unix seconds (0: the plan's), with --traffic/--depart refused for the MPC."""
    from sim.errors import parse_departure

    if method == "mpc" and (traffic is not None or depart is not None):
        raise InputError("--traffic and --depart fly a trajectory file; the MPC plans without traffic")
    return parse_departure(depart)


def check_options(method, trajectory, scenario, log_format, extra_time, seed, replan_every) -> None:
    """Exit-2 checks of the options that must agree with each other."""
    from sim.logwriter import LOG_FORMATS

    if log_format not in LOG_FORMATS:
        raise InputError(f"--format {log_format!r}: must be one of {', '.join(LOG_FORMATS)}")
    if not 0.0 <= extra_time <= 3600.0:
        raise InputError(f"--extra-time {extra_time}: must be in [0, 3600] s")
    if seed < 0:
        raise InputError(f"--seed {seed}: must be >= 0")
    if replan_every is not None and not replan_every > 0:
        raise InputError(f"--replan-every {replan_every:g}: must be > 0 s")
    if method not in ("plan", "mpc"):
        raise InputError(f"--method {method!r}: must be plan or mpc")
    if method == "mpc" and (scenario is None or trajectory is not None):
        raise InputError("--method mpc needs --scenario and no trajectory file (the MPC plans as it goes)")
    if method == "mpc" and replan_every is not None:
        raise InputError("--replan-every re-plans an OCP-TP trajectory file; the MPC re-plans by itself")
    if method == "plan" and trajectory is None:
        raise InputError("give a trajectory file (or --method mpc --scenario FILE)")


@contextmanager
def progress_bar():
    """A transient bar on stderr (only on a terminal); yields the function taking the fraction done."""
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TimeElapsedColumn(),
        console=Console(stderr=True),
        transient=True,
        disable=not sys.stderr.isatty(),
    ) as bar:
        task = bar.add_task("simulating", total=1.0)
        yield lambda fraction: bar.update(task, completed=fraction)


def print_flight(flight, as_json: bool) -> None:
    """The run's summary as a table, or one JSON object."""
    import numpy as np
    from rich.markup import escape
    from rich.table import Table

    log = flight.log
    from sim.vessel import load_vessel

    params = flight.params or load_vessel()
    summary = log.summary(np.array([t.max_rpm for t in params.thrusters]), params)
    summary.update(messages=flight.messages, output=str(flight.output))
    if as_json:
        typer.echo(dumps(summary))
        return
    name = flight.name
    t = Table(title=f"simulation of {name}", show_header=False)
    for key, label, fmt in (
        ("duration_s", "duration", "{:.1f} s"),
        ("final_position_error_m", "final position error", "{:.3f} m"),
        ("final_heading_error_deg", "final heading error", "{:.2f} deg"),
        ("max_position_error_m", "max tracking error", "{:.3f} m"),
        ("E_mech", "E_mech (5.9, scaled)", "{:.3f}"),
        ("E_elec_kJ", "E_elec (true power)", "{:.2f} kJ"),
        ("contacts", "contacts with land", "{}"),
        ("max_impact_speed_mps", "max impact speed", "{:.3f} m/s"),
        ("max_penetration_m", "max penetration", "{:.3f} m"),
        ("min_clearance_m", "min hull clearance", "{:.3f} m"),
        ("replans", "re-plans (ok)", "{}"),
        ("replan_failures", "re-plans kept back", "{}"),
        ("replan_time_max_s", "longest re-plan", "{:.3f} s"),
        ("contacts_outside_berth", "contacts outside the berth phase", "{}"),
        ("berth_impact_speed_mps", "berthing impact speed", "{:.3f} m/s"),
        ("hold_force_n", "hold force", "{:.0f} N"),
        ("hold_slide_m", "slide during the hold", "{:.3f} m"),
        ("hold_energy_kj", "hold energy", "{:.1f} kJ"),
        ("hold_missing_force_n", "hold short of its demand by (at most)", "{:.0f} N"),
        ("hold_saturated_s", "hold saturated for", "{:.1f} s"),
        ("time_to_steady_hold_s", "first contact to a steady hold", "{:.1f} s"),
        ("undock_clearance_gain_m", "clearance gained in 10 s of undocking", "{:.2f} m"),
        ("messages", "messages", "{}"),
        ("output", "written", "{}"),
    ):
        if summary.get(key) is None or (key.startswith("replan") and not log.replans):
            continue
        t.add_row(escape(label), escape(fmt.format(summary[key])))
    wide_console().print(t)
