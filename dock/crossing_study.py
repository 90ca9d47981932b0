"""The study's crossing block (`dock study`): quay to quay in both directions between the bundled
map's berths, in calm water and in 6 and 10 m/s gusty wind from 315°, each planned for its wind
(forecast-aware, full feed-forward) and flown with the berth phase and a 60 s hold (sim.berth)."""

from __future__ import annotations

from pathlib import Path

from analytics.tables import format_metric

CROSSING_ROUTES = ("ravnkloa:canal-north", "canal-north:ravnkloa")
CROSSING_WINDS = (None, "6@315", "10@315")
HOLD_S = 60.0


def fly_crossing(run, out: Path, seed: int, log_hz: float, params) -> dict:
    """Plan the run's crossing for its wind, fly it with the berth phase, write plan and log."""
    from dock.pipeline import FlightOptions, fly_plan_to_files
    from planner_service import DEFAULT_MAP
    from planner_service.berths import find_berth
    from planner_service.crossing import Crossing
    from planner_service.maps import load_map
    from planner_service.messages import plan_trajectory
    from planner_service.planner import Conditions, PlanOptions
    from sim.berth import BerthConfig
    from sim.environment import Forecast, WindConfig, parse_forecast, parse_wind
    from sim.loop import SimConfig

    harbour = load_map(DEFAULT_MAP)
    a, b = run.route.split(":")
    crossing = Crossing(find_berth(harbour, a, "route"), find_berth(harbour, b, "route"))
    forecast = parse_forecast(run.wind, None) if run.wind else Forecast()
    traj, result = plan_trajectory(params, harbour, None, None, PlanOptions(), Conditions(forecast=forecast, crossing=crossing))
    cfg = SimConfig(seed=seed, wind=parse_wind(run.wind) if run.wind else WindConfig(), log_hz=log_hz)
    flown = fly_plan_to_files(
        traj, result, run.key, out, cfg, params, flight=FlightOptions(berth_cfg=BerthConfig(hold_s=HOLD_S))
    )
    return {"run": run.__dict__, **flown}


def crossing_section(records: list[dict]) -> list[str]:
    """The crossing block's table: the berth phase and the hold, from the simulator's summaries."""
    rows = [r for r in records if r.get("block") == "crossing"]
    if not rows:
        return []
    lines = [
        "## Crossing block: quay to quay with the berth phase and a hold",
        "",
        f"Each crossing planned for its wind (forecast-aware, the near-quay speed limit 0.3 m/s within 5 m) and "
        f"flown with the berthing controller: contact at 0.05 m/s from the range sensors, then {HOLD_S:g} s "
        "pressed against the fenders (friction holds it along the quay). Seed 0; `benchmarks/crossing_bench.py` "
        "flies 20 seeds.",
        "",
        "| crossing | wind [m/s] | planned [s] | contacts outside berth | berth impact [m/s] | hold slide [m] | "
        "hold force [N] | hold energy [kJ] | to steady hold [s] | E_elec [kJ] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        route = r["scenario"].replace(":", " → ")
        wind = r["wind"].split("@")[0] if r["wind"] else "0"
        if r.get("error"):
            lines.append(f"| {route} | {wind} | {r['error']} |" + " |" * 7)
            continue
        s = r.get("sim") or {}
        lines.append(
            f"| {route} | {wind} | {format_metric((r.get('plan') or {}).get('total_time_s'))} | "
            f"{format_metric(s.get('contacts_outside_berth'), 0)} | {format_metric(s.get('berth_impact_speed_mps'), 3)} | "
            f"{format_metric(s.get('hold_slide_m'), 3)} | {format_metric(s.get('hold_force_n'), 0)} | "
            f"{format_metric(s.get('hold_energy_kj'), 1)} | {format_metric(s.get('time_to_steady_hold_s'), 1)} | "
            f"{format_metric(s.get('E_elec_kJ'))} |"
        )
    return lines + [""]
