"""The study's traffic block (`dock study`): the three traffic scenarios, each flown among its true
traffic on the traffic-blind S3 plan, on the plan made around the predicted traffic, and on that
plan re-planned every second from the received AIS reports (sim.traffic.world)."""

from __future__ import annotations

from pathlib import Path

from analytics.tables import format_metric

TRAFFIC_SCENARIOS = ("s3-crossing-boat", "s3-stopping-boat", "s3-overtaking-boat")
TRAFFIC_VARIANTS = (("blind", None), ("planned", None), ("planned", 1.0))  # (plan, re-plan period [s])
VARIANT_LABELS = {"blind": "traffic-blind plan", "planned": "plan around the predicted traffic"}


def fly_traffic(run, out: Path, seed: int, log_hz: float, params) -> dict:
    """Plan the run's scenario (with or without its predicted traffic), fly it among the true
    traffic (re-planned every run.replan_s), write plan and log."""
    from dock.pipeline import FlightOptions, fly_plan_to_files
    from planner_service import SCENARIOS_DIR
    from planner_service.avoidance import TrafficPlan
    from planner_service.maps import load_map
    from planner_service.messages import plan_trajectory
    from planner_service.planner import Conditions, PlanOptions
    from planner_service.scenarios import load_scenario
    from sim.loop import SimConfig
    from sim.traffic.vessels import load_traffic

    sc = load_scenario(SCENARIOS_DIR / f"{run.scenario}.toml")
    harbour = load_map(sc.map_path)
    traffic = None
    if run.traffic == "planned":
        traffic = TrafficPlan(load_traffic(sc.traffic_path, harbour.origin), sc.departure_unix)
    options = PlanOptions(max_time_s=sc.max_time_s, docking=sc.docking)
    traj, result = plan_trajectory(
        params,
        harbour,
        sc.start,
        sc.goal,
        options,
        scenario=sc.name,
        departure_unix=sc.departure_unix,
        conditions=Conditions(traffic=traffic),
    )
    cfg = SimConfig(seed=seed, log_hz=log_hz)
    flown = fly_plan_to_files(
        traj,
        result,
        run.key,
        out,
        cfg,
        params,
        flight=FlightOptions(replan_every=run.replan_s, traffic_file=sc.true_traffic_path),
    )
    return {"run": run.__dict__, **flown}


def traffic_section(records: list[dict]) -> list[str]:
    """The traffic block's table: the distance to the vessels, from the analysed logs."""
    rows = [r for r in records if r.get("block") == "traffic"]
    if not rows:
        return []
    lines = [
        "## Traffic block: other vessels, predicted and true",
        "",
        "Each scenario's vessel moves along its true track (`true_traffic`) and sends AIS at its class's rates; "
        "the ferry flies the S3 plan made without it, the plan made around its predicted motion, and that plan "
        "re-planned every second from the received reports. Seed 0; `benchmarks/traffic_bench.py` flies more.",
        "",
        "| scenario | flown | min vessel distance [m] | in safety domain [s] | vessel contacts | COLREGs rules broken | re-plans ok | E_elec [kJ] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        flown = VARIANT_LABELS.get(r.get("traffic"), "") + (
            f" + re-plan {r['replan_s']:g} s" if r["replan_s"] else ""
        )
        if r.get("error"):
            lines.append(f"| {r['scenario']} | {flown} | {r['error']} |" + " |" * 5)
            continue
        m, s = r.get("metrics") or {}, r.get("sim") or {}
        replans = (
            f"{s.get('replans', 0)}/{s.get('replans', 0) + s.get('replan_failures', 0)}"
            if r["replan_s"]
            else "–"
        )
        lines.append(
            f"| {r['scenario']} | {flown} | {format_metric(m.get('min_vessel_distance_m'), 1)} | "
            f"{format_metric(m.get('safety_domain_time_s'), 1)} | {format_metric(m.get('vessel_contacts'), 0)} | "
            f"{format_metric(m.get('rules_broken'), 0)} | {replans} | {format_metric(m.get('E_elec_kJ'))} |"
        )
    return lines + [""]
