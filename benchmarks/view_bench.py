"""Rerun benchmark: a 1-hour 10 Hz log (the one of analyze_bench.py) to an .rrd file.

Reports the whole `dock view LOG --rrd` path (ingest, metrics, views) and the views alone.
Usage: .venv/bin/python benchmarks/view_bench.py [--runs 3]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from analytics import views  # noqa: E402
from analytics.analyze import analyze_run  # noqa: E402
from analytics.ingest import connect, ingest  # noqa: E402
from analytics.topicmap import load_topic_map  # noqa: E402
from benchmarks.analyze_bench import hour_log  # noqa: E402
from planner_service import DEFAULT_MAP  # noqa: E402
from planner_service.maps import load_map  # noqa: E402
from sim.vessel import load_vessel  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    path = hour_log()
    params, harbour = load_vessel(), load_map(DEFAULT_MAP)
    whole, only = [], []
    for k in range(args.runs):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            con = connect(Path(tmp) / "v.duckdb")
            a = analyze_run(con, ingest(con, path).run_id, load_topic_map(), params, harbour)
            con.close()
            t1 = time.perf_counter()
            data = views.from_analysis(a, params, f"hour-{k}")
            rrd = Path(tmp) / "hour.rrd"
            views.record(data, params, harbour, views.obstacles_for(data, harbour), rrd=rrd)
            t2 = time.perf_counter()
            size = rrd.stat().st_size
        whole.append(t2 - t0)
        only.append(t2 - t1)
    print(f"1-hour 10 Hz log ({len(a.t)} samples) to .rrd ({size / 1e6:.1f} MB); median of {args.runs} runs")
    print("| step | wall [s] |")
    print("|---|---|")
    print(f"| views only (from the analysed run) | {statistics.median(only):.2f} |")
    print(
        f"| **log → .rrd (ingest + metrics + views)** | **{statistics.median(whole):.2f}** (target ≤ 10 s) |"
    )


if __name__ == "__main__":
    main()
