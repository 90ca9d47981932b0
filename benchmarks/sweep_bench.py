"""Sweep benchmark: `dock sweep` throughput with 1 and 2 Dask workers, side by side in one run, and
the wall time of a 100-run sweep (S1, winds 2-10 m/s from four directions, 5 seeds, 2 workers).

Each measurement starts from an empty folder (its plan included) on a fresh LocalCluster; the
runs per minute count only the simulation tasks (from the first result to the last, so the
cluster's start-up is left out) and the wall time counts everything the command does.
Usage: .venv/bin/python benchmarks/sweep_bench.py [--skip-100]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from dock.sweep import SweepGrid, run_sweep  # noqa: E402

THROUGHPUT_GRID = SweepGrid(
    scenarios=("s1",), wind_mps=(2.0, 4.0, 6.0), wind_from_deg=(0.0, 90.0, 180.0, 270.0), seeds=4
)  # 48 runs
HUNDRED = SweepGrid(
    scenarios=("s1",), wind_mps=(2.0, 4.0, 6.0, 8.0, 10.0), wind_from_deg=(0.0, 90.0, 180.0, 270.0), seeds=5
)


def measure(grid: SweepGrid, workers: int) -> dict:
    times: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        result = run_sweep(
            grid,
            Path(tmp) / "sw",
            workers=workers,
            logs="none",
            progress=lambda n, total: times.append(time.perf_counter()),
        )
        wall = time.perf_counter() - t0
    assert result.failed == 0, "a benchmark run failed"
    span = times[-1] - times[0]
    per_min = 60.0 * (len(times) - 1) / span if span > 0 else float("nan")
    return {"runs": result.total, "wall_s": wall, "runs_per_min": per_min}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--skip-100", action="store_true", help="Leave out the 100-run sweep.")
    args = ap.parse_args()
    one = measure(THROUGHPUT_GRID, 1)
    two = measure(THROUGHPUT_GRID, 2)
    print(f"throughput, {one['runs']} runs of S1 in wind:")
    print(f"  1 worker : {one['runs_per_min']:6.1f} runs/min (wall {one['wall_s']:.1f} s)")
    print(f"  2 workers: {two['runs_per_min']:6.1f} runs/min (wall {two['wall_s']:.1f} s)")
    print(f"  ratio 2/1: {two['runs_per_min'] / one['runs_per_min']:.2f}x (target >= 1.7x)")
    if not args.skip_100:
        hundred = measure(HUNDRED, 2)
        print(
            f"100-run sweep, 2 workers: {hundred['runs']} runs in {hundred['wall_s']:.1f} s wall "
            f"({hundred['runs_per_min']:.1f} runs/min)"
        )


if __name__ == "__main__":
    main()
