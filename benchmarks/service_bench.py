"""Service load benchmark: 4 concurrent clients x 25 requests with S1-like random goals in open
water, against a real `dock serve` (2 workers) on 127.0.0.1. Reports throughput, latency
percentiles, errors, and the server's memory (its process and worker processes) before and after.

Usage: .venv/bin/python benchmarks/service_bench.py [--clients 4] [--requests 25] [--workers 2]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import grpc  # noqa: E402
import numpy as np  # noqa: E402

from planner_service import SCENARIOS_DIR  # noqa: E402
from planner_service.messages import plan_request_msg
from planner_service.obstacles import constraint_value, sector_box, sector_obstacles  # noqa: E402
from planner_service.planner import PlanOptions  # noqa: E402
from planner_service.proto import docking_pb2_grpc as pb_grpc  # noqa: E402
from planner_service.scenarios import load_checked  # noqa: E402


def rss_mb(pid: int) -> float:
    """Resident memory of a process and its children [MB], from /proc."""
    pids = {pid}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
                if int(fields[1]) == pid:
                    pids.add(int(entry.name))
            except OSError:
                continue
    total = 0
    for p in pids:
        try:
            for line in Path(f"/proc/{p}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    total += int(line.split()[1])
        except OSError:
            continue
    return total / 1024


def random_requests(n: int, seed: int = 1):
    sc, harbour, _ = load_checked(SCENARIOS_DIR / "s1.toml")
    rng = np.random.default_rng(seed)
    obstacles = sector_obstacles(harbour, sector_box(np.array([sc.start[:2], sc.goal[:2]]), 40.0))
    out = []
    while len(out) < n:
        goal = sc.goal.copy()
        goal[:2] += rng.uniform(-6.0, 6.0, 2)
        goal[2] = rng.uniform(-np.pi, np.pi)
        if (
            constraint_value(obstacles.rects, goal[0], goal[1]).min() > 0.2
            and harbour.polygon_at(*goal[:2]) is None
        ):
            out.append(
                plan_request_msg(
                    harbour, sc.start, goal, PlanOptions(max_time_s=80.0, docking=False), "s1-like"
                )
            )
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--clients", type=int, default=4)
    ap.add_argument("--requests", type=int, default=25)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    proc, address = start_server(args.workers, args.clients)
    try:
        requests = random_requests(args.clients * args.requests)
        with grpc.insecure_channel(address) as ch:  # warm-up: each worker's first solve loads its libraries
            stub = pb_grpc.DockingPlannerStub(ch)
            for r in requests[: args.workers]:
                stub.Plan(r, timeout=120)
        time.sleep(0.5)
        mem_before = rss_mb(proc.pid)
        latencies, errors, not_ok, wall = run_clients(address, requests, args.clients, args.requests)
        mem_after = rss_mb(proc.pid)
    finally:
        proc.terminate()
        proc.wait(timeout=60)
    lat = np.array(latencies)
    n = args.clients * args.requests
    print(f"{args.clients} clients x {args.requests} requests (S1-like random goals), {args.workers} workers")
    print("| figure | value |")
    print("|---|---|")
    print(f"| requests completed | {len(lat)} of {n} |")
    print(f"| errors | {len(errors)} {sorted(set(errors)) if errors else ''} |")
    print(f"| plans not converged or unsafe | {not_ok} |")
    print(f"| throughput | {len(lat) / wall:.2f} plans/s ({wall:.1f} s wall) |")
    print(
        f"| latency p50 / p95 / p99 | {np.percentile(lat, 50):.2f} / {np.percentile(lat, 95):.2f} / "
        f"{np.percentile(lat, 99):.2f} s |"
    )
    print(f"| mean latency | {statistics.mean(latencies):.2f} s |")
    print(
        f"| server memory before / after (process + workers) | {mem_before:.0f} / {mem_after:.0f} MB "
        f"({mem_after - mem_before:+.0f} MB; bound: +50 MB) |"
    )


def start_server(workers: int, queue: int) -> tuple[subprocess.Popen, str]:
    """`dock serve` on a free port of 127.0.0.1, and its address (from its first line)."""
    cmd = [
        sys.executable,
        "-m",
        "dock",
        "serve",
        "--port",
        "0",
        "--workers",
        str(workers),
        "--queue",
        str(queue),
    ]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env)
    line = proc.stdout.readline()
    port = int(line.split("127.0.0.1:")[1].split()[0])
    return proc, f"127.0.0.1:{port}"


def run_clients(address: str, requests: list, clients: int, per_client: int):
    """`clients` threads, each sending its `per_client` requests in turn: latencies [s], error codes,
    plans not ok, wall time [s]."""
    latencies, errors, not_ok = [], [], 0
    lock = threading.Lock()

    def client(k: int) -> None:
        nonlocal not_ok
        with grpc.insecure_channel(address) as ch:
            stub = pb_grpc.DockingPlannerStub(ch)
            for r in requests[k * per_client : (k + 1) * per_client]:
                t0 = time.perf_counter()
                try:
                    resp = stub.Plan(r, timeout=120)
                    with lock:
                        latencies.append(time.perf_counter() - t0)
                        not_ok += not resp.ok
                except grpc.RpcError as exc:
                    with lock:
                        errors.append(exc.code().name)

    t0 = time.perf_counter()
    threads = [threading.Thread(target=client, args=(k,)) for k in range(clients)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return latencies, errors, not_ok, time.perf_counter() - t0


if __name__ == "__main__":
    main()
