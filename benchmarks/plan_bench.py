"""Planner benchmark: median of 5 runs per scenario and configuration, side by side in one run.

Configurations:
  default  A* warm start, sector rectangles, lazily added obstacle constraints
  naive    straight-line initial guess, every rectangle of the whole map (constraints still lazy)
  dense    A* warm start, sector rectangles, but every node carries every sector rectangle

Usage: .venv/bin/python benchmarks/plan_bench.py [--runs 5] [--configs default,naive,dense]
Prints a Markdown table (for the README) and one JSON line per cell.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner_service import SCENARIOS_DIR  # noqa: E402
from planner_service.planner import PlanOptions, plan  # noqa: E402
from planner_service.scenarios import load_checked  # noqa: E402
from sim.vessel import load_vessel  # noqa: E402

CONFIGS = {
    "default": {},
    "naive": {"warm_start": "straight", "all_rectangles": True},
    "dense": {"lazy_constraints": False},
}
TARGETS = {"s1": 0.5, "s2": 2.0, "s3": 3.0}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--configs", default="default,naive,dense")
    ap.add_argument("--scenarios", default="s1,s2,s3")
    args = ap.parse_args()
    params = load_vessel()
    rows = []
    print(
        f"# machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}"
    )
    for name in args.scenarios.split(","):
        sc, harbour, _ = load_checked(SCENARIOS_DIR / f"{name}.toml")
        for cfg in args.configs.split(","):
            opts = PlanOptions(max_time_s=sc.max_time_s, docking=sc.docking, **CONFIGS[cfg])
            runs = []
            for _ in range(args.runs):
                r = plan(params, harbour, sc.start, sc.goal, opts)
                runs.append(r)
            med = {
                k: statistics.median(getattr(r.timing, k) for r in runs)
                for k in ("astar_s", "build_s", "solve_s", "total_s")
            }
            last = runs[-1]
            cell = {
                "scenario": name, "config": cfg, **med,
                "iterations": last.iterations, "rounds": last.rounds, "constraints": last.n_obstacle_constraints,
                "rectangles": last.obstacles.n, "status": last.ocp.status, "safe": last.verification.safe,
                "ok": all(r.ok for r in runs), "energy": last.energy,
            }  # fmt: skip
            print(json.dumps(cell), flush=True)
            rows.append(cell)
    print()
    print(
        "| scenario | config | A* [s] | build [s] | solve [s] | total [s] | × default | iterations | obstacle constraints | converged & safe | target |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for cell in rows:
        base = next(c for c in rows if c["scenario"] == cell["scenario"] and c["config"] == "default")
        ratio = cell["total_s"] / base["total_s"]
        target = TARGETS[cell["scenario"]]
        met = ("met" if cell["total_s"] <= target else "missed") if cell["config"] == "default" else ""
        print(
            f"| {cell['scenario']} | {cell['config']} | {cell['astar_s']:.3f} | {cell['build_s']:.3f} | {cell['solve_s']:.3f} "
            f"| {cell['total_s']:.3f} | {ratio:.1f} | {cell['iterations']} | {cell['constraints']} "
            f"| {'yes' if cell['ok'] else 'no (' + cell['status'] + ')'} | ≤ {target} s {met} |"
        )


if __name__ == "__main__":
    main()
