"""Simulator benchmark: real-time factor of simulating S3 (plan + 30 s settling) with logging.

Plans S3 once, then runs the closed loop and writes the MCAP log `--runs` times (and once as a ROS 1
bag), reporting the median wall time of each stage and the real-time factor (simulated seconds per
wall second) on one core; side by side in the same run, the closed loop with the contact checks
against the bundled map, and with re-planning every 10 s (re-plan solve times p50/p95/max).
Usage: .venv/bin/python benchmarks/sim_bench.py [--runs 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from dock.closed_loop import fly_with_replanning  # noqa: E402
from dock.pipeline import FlightOptions
from planner_service import SCENARIOS_DIR  # noqa: E402
from planner_service.checked import land_contact  # noqa: E402
from planner_service.planner import PlanOptions, plan  # noqa: E402
from planner_service.scenarios import load_checked  # noqa: E402
from sim.logwriter import write_bag, write_mcap  # noqa: E402
from sim.loop import SimConfig, simulate  # noqa: E402
from sim.vessel import load_vessel  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args()
    try:
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core, as the target says
    except (AttributeError, OSError):
        pass
    params = load_vessel()
    sc, harbour, _ = load_checked(SCENARIOS_DIR / "s3.toml")
    r = plan(params, harbour, sc.start, sc.goal, PlanOptions(max_time_s=sc.max_time_s, docking=True))
    cfg = SimConfig()
    simulate(params, r.t, r.x, cfg)  # warm-up: builds (and compiles, first time only) the plant
    land = land_contact(params, harbour, r.x[:2].T)
    simulate(params, r.t, r.x, cfg, land=land)  # warm-up of the per-step plant
    with tempfile.TemporaryDirectory() as tmp:
        times, log, n, rlog = measure(params, harbour, sc, r, cfg, land, args.runs, Path(tmp))
    print(
        f"S3: {float(log.t[-1]):.0f} s simulated (plan {r.t[-1]:.0f} s + {cfg.extra_time_s:.0f} s settling), "
        f"{len(log.t)} log ticks, {n} messages"
    )
    report(times, float(log.t[-1]), n, rlog, args.runs)


def measure(params, harbour, sc, r, cfg, land, runs: int, tmp: Path):
    """Each stage's wall times over `runs` runs (by stage), the last log, its message count and the
    last re-planned log."""
    times = {k: [] for k in ("sim", "mcap", "py", "bag", "contact", "replan", "solves")}
    for k in range(runs):
        t0 = time.perf_counter()
        simulate(params, r.t, r.x, cfg, land=land)
        times["contact"].append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        rlog = fly_with_replanning(
            params,
            harbour,
            r.t,
            r.x,
            r.u,
            PlanOptions(max_time_s=sc.max_time_s),
            cfg,
            FlightOptions(replan_every=10.0),
            land=land,
        )
        times["replan"].append(time.perf_counter() - t0)
        times["solves"] += [rec.solve_time_s for rec in rlog.replans]
        t0 = time.perf_counter()
        log = simulate(params, r.t, r.x, cfg)
        t1 = time.perf_counter()
        n = write_mcap(tmp / "s3.mcap", log, {"dock": {"bench": "1"}})
        times["sim"].append(t1 - t0)
        times["mcap"].append(time.perf_counter() - t1)
        t3 = time.perf_counter()  # the same file through mcap's pure-Python Writer (writer options select it)
        write_mcap(tmp / "s3-py.mcap", log, {"dock": {"bench": "1"}}, chunk_size=1024 * 1024)
        times["py"].append(time.perf_counter() - t3)
        if k == 0:
            t3 = time.perf_counter()
            write_bag(tmp / "s3.bag", log, {"dock": {"bench": "1"}})
            times["bag"].append(time.perf_counter() - t3)
    return times, log, n, rlog


def report(times: dict, simulated: float, n: int, rlog, runs: int) -> None:
    sim_m, mcap_m, bag_s = statistics.median(times["sim"]), statistics.median(times["mcap"]), times["bag"][0]
    print(f"| stage | wall [s] (median of {runs}) | real-time factor |")
    print("|---|---|---|")
    print(
        f"| closed loop (100 Hz physics, 10 Hz DP) | {sim_m:.3f} | {simulated / sim_m:.0f}x (target >= 2000x) |"
    )
    print(
        f"| + MCAP log (zstd, indexed) | {sim_m + mcap_m:.3f} | {simulated / (sim_m + mcap_m):.0f}x (target >= 1000x) |"
    )
    print(f"| + ROS 1 bag log instead (1 run) | {sim_m + bag_s:.3f} | {simulated / (sim_m + bag_s):.0f}x |")
    print(f"| MCAP writing alone (foxglove-sdk writer) | {mcap_m:.3f} | {n / mcap_m:.0f} messages/s |")
    py_m = statistics.median(times["py"])
    print(
        f"| MCAP writing alone, mcap's pure-Python Writer | {py_m:.3f} | {n / py_m:.0f} messages/s "
        f"({py_m / mcap_m:.1f}x the time) |"
    )
    print(
        f"| + MCAP log through the pure-Python Writer | {sim_m + py_m:.3f} | {simulated / (sim_m + py_m):.0f}x |"
    )
    con_m, rep_m = statistics.median(times["contact"]), statistics.median(times["replan"])
    print(
        f"| closed loop with contact checks (bundled map) | {con_m:.3f} | {simulated / con_m:.0f}x "
        f"({con_m / sim_m:.2f}x the loop without) |"
    )
    print(
        f"| closed loop with contact checks + re-planning every 10 s | {rep_m:.3f} | {simulated / rep_m:.0f}x |"
    )
    q = np.percentile(times["solves"], [50, 95, 100])
    bad = sum(rec.status != "ok" for rec in rlog.replans)
    print(
        f"re-plans: {len(times['solves'])} solves over {runs} runs ({len(rlog.replans)} a run, {bad} kept back in the "
        f"last run); solve time p50 {q[0]:.3f} s, p95 {q[1]:.3f} s, max {q[2]:.3f} s (period 10 s)"
    )


if __name__ == "__main__":
    main()
