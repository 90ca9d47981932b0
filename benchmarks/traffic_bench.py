"""Traffic (issue 34): planning around 0-10 vessels, re-planning at 1 Hz, AIS decoding, scenarios.

    python benchmarks/traffic_bench.py [--seeds 100] [--first-seed 0] [--parts plan,decode,replan,sweep]
                                       [--scenarios crossing,stopping,overtaking] [--flown blind,traffic,replan]
                                       [--runs-out runs.jsonl]
    python benchmarks/traffic_bench.py --merge runs-a.jsonl runs-b.jsonl

plan: S3 with 0, 1, 5 and 10 vessels (the crossing boat, then boats moving slowly along the canal's
banks, clear of the route), the median of 3 plans each, side by side in one run: the time ratio to
0 vessels (target <= 2x at 5). decode: 10 000 AIS sentences (20 vessels' position reports and
static data, tag blocks) read with `read_ais_text` (target <= 1 s). replan: the stopping-boat
scenario flown with --replan-every 1: each re-plan's solve time p50/p95/max (target p95 <= 0.2 s).
sweep: each traffic scenario over seeds (wind gusts, AIS noise and timing): vessel contacts,
minimum distance and time in the safety domain for the traffic-blind S3 plan, the traffic plan
flown as it is and the traffic plan re-planned every 1 s (target 0 contacts with re-planning).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
from sysid_bench import timed  # noqa: E402 - the benchmarks' median-of-runs timer

from dock.pipeline import FlightOptions, fly_trajectory_file  # noqa: E402
from planner_service import DEFAULT_MAP, PIREN_ORIGIN, SCENARIOS_DIR  # noqa: E402
from planner_service.avoidance import TrafficPlan  # noqa: E402
from planner_service.maps import load_map  # noqa: E402
from planner_service.messages import plan_trajectory  # noqa: E402
from planner_service.planner import Conditions, PlanOptions, keep_freed_memory, warm_up  # noqa: E402
from planner_service.scenarios import load_scenario  # noqa: E402
from planner_service.trajectory import write_trajectory  # noqa: E402
from sim.loop import SimConfig  # noqa: E402
from sim.traffic.ais import read_ais_text, simulated_reports  # noqa: E402
from sim.traffic.vessels import Traffic, TrafficVessel, load_traffic  # noqa: E402
from sim.vessel import load_vessel  # noqa: E402

T0 = 1798761600.0
SCENARIOS = ("crossing", "stopping", "overtaking")
BANK_BOATS = [  # (north, east, course_deg, speed): slowly along the basin's north side and the south channel
    (-400.0, -240.0, 90.0, 0.2), (-395.0, -215.0, 270.0, 0.2), (-478.0, -300.0, 90.0, 0.1),
    (-480.0, -320.0, 270.0, 0.1), (-405.0, -200.0, 90.0, 0.1), (-478.0, -290.0, 270.0, 0.1),
    (-392.0, -260.0, 270.0, 0.2), (-475.0, -280.0, 90.0, 0.1), (-400.0, -190.0, 270.0, 0.2),
]  # fmt: skip


def vessels(n: int) -> tuple[TrafficVessel, ...]:
    crossing = load_traffic(SCENARIOS_DIR / "s3-crossing-boat.traffic.json").vessels[0]
    boats = [
        TrafficVessel(
            f"bank{i}", 7.0, 2.5, state=(T0, n_, e, math.radians(c), s), sigma0_m=1.0, sigma_growth_mps=0.03
        )
        for i, (n_, e, c, s) in enumerate(BANK_BOATS)
    ]
    return tuple(([crossing] + boats)[:n])


def plan_part(params, harbour) -> None:
    """S3 with 0-10 vessels, the encounters classified and their rules in the OCP (issue 44) beside
    the same plans without the rules (issue 34's traffic-aware plan), side by side."""
    import dataclasses

    s3 = load_scenario("s3")
    opts = PlanOptions(max_time_s=s3.max_time_s)
    print("| vessels | plan with the rules [s] | without [s] | rules / without | ratio to 0 | ok | min vessel distance [m] |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    base = None
    for n in (0, 1, 5, 10):
        tp = TrafficPlan(Traffic(vessels(n)), T0) if n else None
        times = {}
        for rules in (True, False):
            o = dataclasses.replace(opts, rules_of_the_road=rules)
            times[rules], (_, result) = timed(
                lambda tp=tp, o=o: plan_trajectory(
                    params, harbour, s3.start, s3.goal, o, conditions=Conditions(traffic=tp)
                ),
                3,
            )
            if rules:
                ruled = result
        t = times[True]
        base = base or t
        dist = ruled.verification.min_vessel_distance_m
        print(f"| {n} | {t:.3f} | {times[False]:.3f} | {t / times[False]:.2f} | {t / base:.2f} | {ruled.ok} | "
              f"{'–' if dist is None else f'{dist:.1f}'} |")  # fmt: skip


def decode_part() -> None:
    rng = np.random.default_rng(1)
    fleet = [
        TrafficVessel(
            f"v{i}", 10.0, 3.0, state=(T0, -430.0 + i, -250.0, math.radians(90.0 * i), 3.0), ais_class="A"
        )
        for i in range(20)
    ]  # 3 m/s class A: a report every 10 s, static data every 6 min
    lines = simulated_reports(fleet, T0, T0 + 4800.0, PIREN_ORIGIN, rng)[:10_000]
    text = "\n".join(line for _, line in lines)
    t, traffic = timed(lambda: read_ais_text(text, "bench.nmea", PIREN_ORIGIN), 3)
    print(
        f"decode {len(lines)} sentences: {t:.3f} s ({len(traffic.vessels)} vessels, {traffic.skipped} skipped)"
    )


def _plans(params, harbour, tmp: Path, name: str) -> dict[str, Path]:
    sc = load_scenario(SCENARIOS_DIR / f"s3-{name}-boat.toml")
    opts = PlanOptions(max_time_s=sc.max_time_s)
    out = {}
    for label, traffic in (("blind", None), ("traffic", load_traffic(sc.traffic_path))):
        tp = TrafficPlan(traffic, sc.departure_unix) if traffic else None
        traj, result = plan_trajectory(
            params,
            harbour,
            sc.start,
            sc.goal,
            opts,
            departure_unix=sc.departure_unix,
            conditions=Conditions(traffic=tp),
        )
        out[label] = tmp / f"{name}-{label}.traj.json"
        write_trajectory(traj, out[label])
    return out


def replan_part(params, harbour, tmp: Path) -> None:
    sc = load_scenario(SCENARIOS_DIR / "s3-stopping-boat.toml")
    plan = _plans(params, harbour, tmp, "stopping")["traffic"]
    flight, _ = fly_trajectory_file(
        plan, SimConfig(seed=0), flight=FlightOptions(replan_every=1.0, traffic_file=sc.true_traffic_path)
    )
    solves = [r.solve_time_s for r in flight.log.replans]
    ok = sum(r.status == "ok" for r in flight.log.replans)
    p50, p95, pmax = np.percentile(solves, [50, 95, 100])
    print(
        f"re-planning at 1 Hz (stopping boat): {len(solves)} re-plans, {ok} ok; solve p50 {p50:.3f} / p95 {p95:.3f} / max {pmax:.3f} s"
    )


RUN_KEYS = ("vessel_contacts", "min_vessel_distance_m", "safety_domain_time_s", "replans", "replan_failures")
FLOWN = {"blind": "blind plan", "traffic": "traffic plan", "replan": "traffic plan + re-plan 1 s"}


def _append_run(runs_out: Path, name: str, label: str, seed: int, summary: dict) -> None:
    """One JSON line per run, to merge runs split over processes."""
    with open(runs_out, "a") as fh:
        row = {"scenario": name, "flown": label, "seed": seed, **{k: summary[k] for k in RUN_KEYS}}
        fh.write(json.dumps(row) + "\n")


def sweep_part(
    params,
    harbour,
    tmp: Path,
    seeds: range,
    scenarios=SCENARIOS,
    runs_out: Path | None = None,
    flown=tuple(FLOWN),
) -> None:
    _table_head()
    for name in scenarios:
        sc = load_scenario(SCENARIOS_DIR / f"s3-{name}-boat.toml")
        plans = _plans(params, harbour, tmp, name)
        variants = {
            "blind": (plans["blind"], None),
            "traffic": (plans["traffic"], None),
            "replan": (plans["traffic"], 1.0),
        }
        for key in flown:
            (plan, replan), label = variants[key], FLOWN[key]
            rows = []
            for seed in seeds:
                flight, _ = fly_trajectory_file(
                    plan,
                    SimConfig(seed=seed),
                    flight=FlightOptions(
                        replan_every=replan,
                        traffic_file=sc.true_traffic_path,
                        departure_unix=sc.departure_unix,
                    ),
                )
                rows.append(flight.log.summary(np.array([th.max_rpm for th in params.thrusters]), params))
                if runs_out is not None:
                    _append_run(runs_out, name, label, seed, rows[-1])
            _table_row(name, label, rows)


def _table_head() -> None:
    print(
        "| scenario | flown | vessel contacts (runs with any) | min distance min / median [m] "
        "| in safety domain: runs with any, median [s] | re-plans ok | runs |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")


def _table_row(name: str, label: str, rows: list[dict], runs: str = "") -> None:
    contacts = [r["vessel_contacts"] for r in rows]
    dist = [r["min_vessel_distance_m"] for r in rows]
    inside = [r["safety_domain_time_s"] for r in rows]
    replans = sum(r["replans"] for r in rows)
    tried = replans + sum(r["replan_failures"] for r in rows)
    print(f"| {name} | {label} | {sum(contacts)} ({sum(c > 0 for c in contacts)}) | {min(dist):.1f} / "
          f"{statistics.median(dist):.1f} | {sum(t > 0 for t in inside)}, {statistics.median(inside):.1f} | "
          f"{replans}/{tried} | {runs or len(rows)} |")  # fmt: skip


def merge_runs(files: list[Path]) -> None:
    """The sweep's table from --runs-out files (a sweep split over processes or sessions)."""
    groups: dict[tuple[str, str], dict[int, dict]] = {}
    for f in files:
        for line in f.read_text().splitlines():
            run = json.loads(line)
            groups.setdefault((run["scenario"], run["flown"]), {})[run["seed"]] = run  # a seed once
    _table_head()
    for (name, label), runs in groups.items():
        seeds = sorted(runs)
        _table_row(name, label, list(runs.values()), f"{len(seeds)} (seeds {seeds[0]}-{seeds[-1]})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--parts", default="plan,decode,replan,sweep")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument(
        "--merge", nargs="+", type=Path, help="Only print the sweep's table from --runs-out files."
    )
    ap.add_argument("--flown", default=",".join(FLOWN), help="Variants to fly: blind,traffic,replan.")
    ap.add_argument(
        "--runs-out", type=Path, default=None, help="Append one JSON line per flown run to this file."
    )
    args = ap.parse_args()
    if args.merge:
        return merge_runs(args.merge)
    parts = args.parts.split(",")
    keep_freed_memory()
    params, harbour = load_vessel(), load_map(DEFAULT_MAP)
    warm_up(params)
    tmp = Path(tempfile.mkdtemp())
    started = time.perf_counter()
    if "plan" in parts:
        plan_part(params, harbour)
    if "decode" in parts:
        decode_part()
    if "replan" in parts:
        replan_part(params, harbour, tmp)
    if "sweep" in parts:
        seeds = range(args.first_seed, args.first_seed + args.seeds)
        flown = args.flown.split(",")
        if unknown := set(flown) - set(FLOWN):
            ap.error(f"--flown {args.flown}: unknown variant(s) {', '.join(sorted(unknown))}")
        sweep_part(params, harbour, tmp, seeds, args.scenarios.split(","), args.runs_out, flown)
    print(f"benchmark wall time {time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()
