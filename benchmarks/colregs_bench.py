"""Classifying encounters (sim.traffic.colregs): 100 vessel tracks against one plan's motion (S3's 135
nodes at 2 s), the median of --runs.

    python benchmarks/colregs_bench.py [--runs 20]

Target (issue 44): <= 10 ms for 100 tracks.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from sim.traffic.colregs import encounters
from sim.traffic.vessels import TrafficVessel

TARGET_MS = 10.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 270.0 + 1e-9, 2.0)
    x = np.zeros((6, len(t)))
    x[0], x[3] = 0.8 * t, 0.8
    vessels = [TrafficVessel(f"v{k}", 8.0, 3.0, state=(0.0, float(rng.uniform(-300, 300)), float(rng.uniform(-300, 300)),
                             float(rng.uniform(0, 2 * math.pi)), float(rng.uniform(0.0, 3.0)))) for k in range(100)]  # fmt: skip
    times = []
    for _ in range(args.runs):
        t0 = time.perf_counter()
        found = encounters(vessels, t, 0.0, x)
        times.append(time.perf_counter() - t0)
    ms = 1000 * statistics.median(times)
    kinds = {}
    for e in found:
        kinds[e.type] = kinds.get(e.type, 0) + 1
    print("| what | median [ms] | target |\n|---|---|---|")
    print(f"| classify 100 tracks against a {len(t)}-node plan | {ms:.2f} | <= {TARGET_MS:g} ms {'met' if ms <= TARGET_MS else 'missed'} |")
    print("types:", kinds)


if __name__ == "__main__":
    main()
