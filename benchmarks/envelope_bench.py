"""`dock envelope` on 2 local Dask workers: the 8-direction x 6-speed x 3-seed envelope of the
ravnkloa -> canal-north crossing (144 closed-loop crossings with the hold), beside one crossing's
closed-loop flight in process, in the same run.

    python benchmarks/envelope_bench.py [--seeds 3] [--workers 2]

Prints the wall times, runs per second, the ratio to one crossing and the envelope's table.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path


def one_crossing() -> float:
    """One crossing planned for 6 m/s from 315 deg and flown in it with a 60 s hold (the flight's time)."""
    from dock.envelope import EnvelopeGrid, make_plan, run_task

    task = EnvelopeGrid("ravnkloa", "canal-north", (6.0,), (315.0,), 1).tasks()[0]
    with tempfile.TemporaryDirectory() as tmp:
        plan = make_plan(task, tmp)
        t0 = time.perf_counter()
        row = run_task(task, plan)
        assert row["status"] == "ok", row
        return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    from dock.envelope import EnvelopeGrid, envelope_table, run_envelope

    single = one_crossing()
    grid = EnvelopeGrid("ravnkloa", "canal-north", (0.0, 4.0, 6.0, 8.0, 10.0, 12.0),
                        tuple(float(d) for d in range(0, 360, 45)), args.seeds)  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        summary = run_envelope(grid, Path(tmp) / "env", workers=args.workers)
        wall = time.perf_counter() - t0
    n = summary["runs"]
    print("| what | wall [s] | runs/s | x one crossing |\n|---|---|---|---|")
    print(f"| one crossing, in process (6 m/s, 60 s hold) | {single:.2f} | {1 / single:.2f} | 1.0 |")
    print(f"| envelope, {n} runs, {args.workers} workers (plans included) | {wall:.1f} | {n / wall:.2f} | {wall / single:.1f} |")
    from rich.console import Console

    Console(width=200).print(envelope_table(summary))
    print(json.dumps({d["wind_from_deg"]: d["max_wind_mps"] for d in summary["directions"]}))


if __name__ == "__main__":
    main()
