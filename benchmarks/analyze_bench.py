"""Analytics benchmark: ingest + metrics of a 1-hour, 10 Hz simulated log against a bare rosbags
read-and-deserialize loop over the same file, measured side by side in one run.

The log (station keeping for an hour in a 4 m/s gusty wind, two thrusters, ~0.37 M messages) is
simulated once and cached under benchmarks/.cache/. Usage:
  .venv/bin/python benchmarks/analyze_bench.py [--runs 3]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from analytics.analyze import analyze_run, store_metrics  # noqa: E402
from analytics.ingest import connect, ingest  # noqa: E402
from analytics.topicmap import load_topic_map  # noqa: E402
from planner_service import DEFAULT_MAP  # noqa: E402
from planner_service.maps import load_map  # noqa: E402
from sim.environment import WindConfig  # noqa: E402
from sim.logwriter import write_mcap  # noqa: E402
from sim.loop import SimConfig, simulate  # noqa: E402
from sim.vessel import load_vessel  # noqa: E402

CACHE = Path(__file__).resolve().parent / ".cache"


def hour_log() -> Path:
    path = CACHE / "hour.mcap"
    if not path.exists():
        CACHE.mkdir(exist_ok=True)
        cfg = SimConfig(extra_time_s=3599.0, wind=WindConfig(speed_mps=4.0, from_deg=120.0))
        log = simulate(load_vessel(), np.array([0.0, 1.0]), np.zeros((6, 2)), cfg)
        write_mcap(path, log, {"dock": {"scenario": "hour", "frame": "piren"}})
    return path


def bare_rosbags(path: Path) -> int:
    from rosbags.highlevel import AnyReader

    n = 0
    with AnyReader([path]) as reader:
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            n += 1
    return n


def analyze_once(path: Path, db: Path) -> tuple[float, float, int]:
    t0 = time.perf_counter()
    con = connect(db)
    result = ingest(con, path)
    t1 = time.perf_counter()
    a = analyze_run(con, result.run_id, load_topic_map(), load_vessel(), load_map(DEFAULT_MAP))
    store_metrics(con, a)
    con.close()
    return t1 - t0, time.perf_counter() - t1, result.message_count


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    path = hour_log()
    bare, ing, met = [], [], []
    for k in range(args.runs):
        t0 = time.perf_counter()
        n = bare_rosbags(path)
        bare.append(time.perf_counter() - t0)
        with tempfile.TemporaryDirectory() as tmp:
            i, m, count = analyze_once(path, Path(tmp) / f"b{k}.duckdb")
        ing.append(i)
        met.append(m)
    b, i, m = statistics.median(bare), statistics.median(ing), statistics.median(met)
    print(f"1-hour log: {path.stat().st_size / 1e6:.1f} MB, {n} messages; median of {args.runs} runs")
    print("| step | wall [s] | × bare loop |")
    print("|---|---|---|")
    print(f"| bare rosbags read + deserialize | {b:.2f} | 1.00 |")
    print(f"| ingest into DuckDB | {i:.2f} | {i / b:.2f} |")
    print(f"| metrics (filter, E, IAE, DNO, clearance, C, AWT) | {m:.2f} | {m / b:.2f} |")
    print(
        f"| **analyze = ingest + metrics** | **{i + m:.2f}** | **{(i + m) / b:.2f}** (target ≤ 1.5, ≤ 20 s) |"
    )


if __name__ == "__main__":
    main()
