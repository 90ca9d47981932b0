"""Crossings (issue 33): planning both directions beside S3, then each flown over seeds and winds.

    python benchmarks/crossing_bench.py [--seeds 20] [--winds 0,6,10]

Planning: `dock plan --from-berth A --to-berth B` in-process, forecast-aware for each wind (from
315 deg), the median of 3 runs beside S3's plan in the same run (stage functions compiled first).
Flying: each plan in gusty wind of its forecast, with the berth phase and a 60 s hold; per wind
and direction: contacts outside the berth phase (target 0), berthing impact speed (target <= 0.1
m/s in every run, median <= 0.06), slide during the hold (target <= 0.2 m), hold force and energy.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from sysid_bench import timed  # noqa: E402 - the benchmarks' median-of-runs timer

from dock.pipeline import FlightOptions, fly_trajectory_file
from planner_service import DEFAULT_MAP
from planner_service.berths import find_berth
from planner_service.crossing import Crossing
from planner_service.maps import load_map
from planner_service.messages import plan_trajectory
from planner_service.planner import Conditions, PlanOptions, keep_freed_memory, warm_up
from planner_service.scenarios import load_scenario
from planner_service.trajectory import write_trajectory
from sim.berth import BerthConfig
from sim.environment import Forecast, WindConfig
from sim.loop import SimConfig
from sim.vessel import load_vessel

DIRECTIONS = (("ravnkloa", "canal-north"), ("canal-north", "ravnkloa"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--winds", default="0,6,10")
    args = ap.parse_args()
    keep_freed_memory()
    params, harbour = load_vessel(), load_map(DEFAULT_MAP)
    warm_up(params)
    s3 = load_scenario("s3")
    tmp = Path(tempfile.mkdtemp())
    t_s3, _ = timed(
        lambda: plan_trajectory(params, harbour, s3.start, s3.goal, PlanOptions(max_time_s=306.0)), 3
    )
    print(f"S3 plan: {t_s3:.3f} s")
    print(
        "| wind [m/s] | crossing | plan [s] | ok | contacts outside berth | impact max / median [m/s] | slide max [m] | hold force [N] | hold energy [kJ] | runs |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for wind in (float(w) for w in args.winds.split(",")):
        wcfg = WindConfig(speed_mps=wind, from_deg=315.0)
        for a, b in DIRECTIONS:
            crossing = Crossing(find_berth(harbour, a, "a"), find_berth(harbour, b, "b"))
            forecast = Forecast(wind=wcfg)
            t_plan, (traj, result) = timed(
                lambda c=crossing, f=forecast: plan_trajectory(
                    params, harbour, None, None, PlanOptions(), conditions=Conditions(forecast=f, crossing=c)
                ),
                3,
            )
            path = tmp / f"{a}-{b}-{wind:g}.traj.json"
            write_trajectory(traj, path)
            if not result.ok:
                print(
                    f"| {wind:g} | {a} -> {b} | {t_plan:.3f} | False: {result.reason[:80]} | not flown |  |  |  |  |  |"
                )
                continue
            rows = []
            for seed in range(args.seeds):
                flight, _ = fly_trajectory_file(
                    path,
                    SimConfig(seed=seed, wind=wcfg),
                    flight=FlightOptions(berth_cfg=BerthConfig(hold_s=60.0)),
                )
                rows.append(flight.log.summary(_max_rpm(params), params))
            impacts = [r["berth_impact_speed_mps"] for r in rows if r["berth_impact_speed_mps"] is not None]
            slides = [r["hold_slide_m"] for r in rows if r["hold_slide_m"] is not None]
            print(
                f"| {wind:g} | {a} -> {b} | {t_plan:.3f} | {result.ok} | {sum(r['contacts_outside_berth'] for r in rows)} | "
                f"{max(impacts, default=float('nan')):.3f} / {statistics.median(impacts) if impacts else float('nan'):.3f} | "
                f"{max(slides, default=float('nan')):.3f} | {statistics.mean(r['hold_force_n'] or 0 for r in rows):.0f} | "
                f"{statistics.mean(r['hold_energy_kj'] or 0 for r in rows):.1f} | {len(rows)} ({len(slides)} held) |",
                flush=True,
            )


def _max_rpm(params):
    import numpy as np

    return np.array([t.max_rpm for t in params.thrusters])


if __name__ == "__main__":
    main()
