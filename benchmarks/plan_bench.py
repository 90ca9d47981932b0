"""Planner benchmark, side by side in one run.

The compile cache (sim.fastcall) is a fresh temporary folder: a warm-up plans once and prints what
the first use on a machine costs; every figure after it is with the cache filled.

(a) S1-S3: median of --runs runs per scenario and configuration:
  default  A* warm start, drift-aware guess, sector rectangles, lazily added obstacle constraints,
           the OCP's stage functions compiled with their derivatives
  vm       the same evaluated by CasADi's virtual machine (DOCK_NO_COMPILE=1)
  thesis   the same with the thesis's initial guess (3.28)
  naive    straight-line initial guess, every rectangle of the whole map (constraints still lazy)
  dense    A* warm start, sector rectangles, but every node carries every sector rectangle
(b) 40 reachable start/goal pairs over the whole bundled map (benchmarks/harbour_pairs.py, fixed
    seed; 50-400 m apart, a third of them berths), drift and thesis guess (--pair-configs; "vm" too),
    each planned --pair-runs times (3): the median run counts, the slowest single run is printed too
(c) open water, 25 m to 2 km, drift and thesis guess
(d) the path search over the whole bundled map (the grid a detour grows to): the thesis's A* in
    Python, the compiled Dijkstra over the whole graph (least_cost_path) and the coarse-to-fine
    search the grown sectors use (grid_path), on the same graph, and the whole warm start

Usage: .venv/bin/python benchmarks/plan_bench.py [--runs 5] [--configs default,vm,thesis,naive,dense]
       [--sections scenarios,pairs,openwater,wholemap,vessels] [--pairs 40] [--pair-configs drift,thesis]
       [--pair-runs 3]
Prints Markdown tables (for benchmarks/RESULTS.md) and one JSON line per cell.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402

from planner_service import DEFAULT_MAP, SCENARIOS_DIR  # noqa: E402
from planner_service.maps import PIREN_ORIGIN, HarbourMap, load_map, make_polygon  # noqa: E402
from planner_service.planner import PlanOptions, keep_freed_memory, plan, prefault_heap  # noqa: E402
from planner_service.scenarios import load_checked  # noqa: E402
from sim.errors import InputError  # noqa: E402
from sim.vessel import load_vessel  # noqa: E402

CONFIGS = {
    "default": {},
    "thesis": {"guess": "thesis"},
    "naive": {"warm_start": "straight", "all_rectangles": True},
    "dense": {"lazy_constraints": False},
    "vm": {},  # the default with the stage functions evaluated by CasADi's VM, not compiled
}
ENVIRONMENTS = {"vm": {"DOCK_NO_COMPILE": "1"}}  # environment variables a configuration sets
TARGETS = {"s1": 0.1, "s2": 0.2, "s3": 0.3}
GUESSES = ("drift", "thesis")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--configs", default="default,vm,thesis,naive,dense")
    ap.add_argument("--scenarios", default="s1,s2,s3")
    ap.add_argument("--sections", default="scenarios,pairs,openwater,wholemap")
    ap.add_argument("--pairs", type=int, default=40)
    ap.add_argument("--pair-configs", default="drift,thesis")
    ap.add_argument("--pair-runs", type=int, default=3, help="runs per pair and configuration (median)")
    args = ap.parse_args()
    params = load_vessel()
    print(
        f"# machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}"
    )
    print(f"# host speed: a Python loop of 10^6 additions took {host_loop_ms():.0f} ms (the fastest of 5)")
    os.environ["XDG_CACHE_HOME"] = tempfile.mkdtemp(prefix="plan-bench-cache-")
    keep_freed_memory()  # as `dock plan` and the service's workers run
    warm_up(params)
    prefault_heap()  # as the service's workers do before they report ready
    sections = args.sections.split(",")
    if "scenarios" in sections:
        scenarios(args, params)
    if "pairs" in sections:
        pairs(args, params)
    if "openwater" in sections:
        open_water(params)
    if "wholemap" in sections:
        whole_map(params)
    if "vessels" in sections:
        vessels(args)


def host_loop_ms(runs: int = 5) -> float:
    """This host's speed of the moment, for comparing runs of other days: this shared host's speed
    moved ~2x between sessions, the same code with it."""
    best = math.inf
    for _ in range(runs):
        t0, total = time.perf_counter(), 0
        for i in range(10**6):
            total += i
        best = min(best, time.perf_counter() - t0)
    return 1e3 * best


@contextmanager
def environment(config: str):
    """The environment variables of a configuration, set for its runs only."""
    saved = {k: os.environ.get(k) for k in ENVIRONMENTS.get(config, {})}
    os.environ.update(ENVIRONMENTS.get(config, {}))
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def warm_up(params) -> None:
    """Fill the empty compile cache: S1 and a 600 m trip (h = 3 s; one RK4 substep in calm water)."""
    sc, harbour, _ = load_checked(SCENARIOS_DIR / "s1.toml")
    opts = PlanOptions(max_time_s=sc.max_time_s, docking=sc.docking)
    long_trip = (_open_sea(), np.array([0, 0, 0.3, 0, 0, 0.0]), np.array([0.0, 600.0, 1.2, 0, 0, 0]))
    times = []
    for _ in range(2):
        t0 = time.perf_counter()
        plan(params, harbour, sc.start, sc.goal, opts)
        t1 = time.perf_counter()
        plan(params, *long_trip, PlanOptions(docking=False))
        times.append((t1 - t0, time.perf_counter() - t1))
    (s1_cold, trip_cold), (s1, trip) = times
    print(
        f"# first use on this machine (empty compile cache): S1 {s1_cold:.2f} s (then {s1:.3f} s), "
        f"a 600 m trip {trip_cold:.2f} s (then {trip:.2f} s)"
    )


def _open_sea() -> HarbourMap:
    """Open water: two far-away 20 m islands make the map's extent."""
    a = 10.0
    buoys = [
        make_polygon(pid, "land", [[n - a, e - a], [n - a, e + a], [n + a, e + a], [n + a, e - a]], "bench")
        for pid, n, e in (("sw", -1500.0, -1500.0), ("ne", 1500.0, 2500.0))
    ]
    return HarbourMap("open-water", "piren", PIREN_ORIGIN, tuple(buoys))


def _timed_plan(params, harbour, start, goal, opts) -> dict:
    t0 = time.perf_counter()
    try:
        r = plan(params, harbour, start, goal, opts)
    except InputError as exc:
        return {"ok": False, "total_s": time.perf_counter() - t0, "iterations": 0, "error": str(exc)[:100]}
    s = r.summary()
    return {
        "ok": bool(r.ok),
        "total_s": time.perf_counter() - t0,
        "iterations": s["iterations"],
        "rounds": s["rounds"],
        "energy": r.energy,
        "n_steps": r.n_steps,
        "reason": r.reason[:100],
    }


def _stats(cells: list[dict]) -> dict:
    times = sorted(c["total_s"] for c in cells)
    its = sorted(c["iterations"] for c in cells)
    return {
        "ok": sum(c["ok"] for c in cells),
        "n": len(cells),
        "median_s": statistics.median(times),
        "p95_s": times[min(len(times) - 1, int(math.ceil(0.95 * len(times))) - 1)],
        "max_s": times[-1],
        "sum_s": sum(times),
        "median_it": statistics.median(its),
        "max_it": its[-1],
    }


def pairs(args, params) -> None:
    from harbour_pairs import harbour_pairs

    harbour = load_map(DEFAULT_MAP)
    drawn = harbour_pairs(harbour, params, args.pairs)
    configs = args.pair_configs.split(",")
    results = {g: [] for g in configs}
    for k, p in enumerate(drawn):
        for g in configs:
            with environment(g):
                guess = "drift" if g == "vm" else g
                runs = [
                    _timed_plan(
                        params, harbour, p["start"], p["goal"], PlanOptions(docking=p["docking"], guess=guess)
                    )
                    for _ in range(args.pair_runs)
                ]
            # the run of median time (this host's load comes in bursts that can double one run)
            cell = sorted(runs, key=lambda c: c["total_s"])[len(runs) // 2]
            cell.update(runs_s=[round(c["total_s"], 3) for c in runs])
            cell.update(pair=k, guess=g, distance_m=round(p["distance_m"], 1), docking=p["docking"])
            print(json.dumps(cell), flush=True)
            results[g].append(cell)
    print()
    print(
        f"(b) {len(drawn)} pairs over the bundled map (seed 20201), the median of {args.pair_runs} runs each"
    )
    if "thesis" in results and "drift" in results:
        both = [(a, b) for a, b in zip(results["drift"], results["thesis"]) if a["ok"] and b["ok"]]
        lower = sum(a["energy"] <= b["energy"] * 1.001 for a, b in both)
        print(f"energy drift <= thesis (+0.1 %) on {lower} of {len(both)} pairs both planned")
    print(
        "| configuration | planned & safe | median [s] | p95 [s] | max [s] | slowest single run [s] | sum [s] "
        "| median iterations | max iterations |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for g in configs:
        st = _stats(results[g])
        single = max(t for c in results[g] for t in c["runs_s"])
        print(
            f"| {g} | {st['ok']}/{st['n']} | {st['median_s']:.2f} | {st['p95_s']:.2f} | {st['max_s']:.2f} "
            f"| {single:.2f} | {st['sum_s']:.1f} | {st['median_it']:g} | {st['max_it']} |"
        )
    st = _stats(results[configs[0]])
    print(
        f"targets ({configs[0]}): 100 % planned ({'met' if st['ok'] == st['n'] else 'missed'}), median <= 0.4 s "
        f"({'met' if st['median_s'] <= 0.4 else 'missed'}), max <= 1.5 s ({'met' if st['max_s'] <= 1.5 else 'missed'})"
    )


def open_water(params) -> None:
    sea = _open_sea()
    print()
    print("(c) open water, due east, start heading 17 deg, goal heading 69 deg")
    print(
        "| distance [m] | N | drift [s] | drift iterations | thesis [s] | thesis iterations | energy drift / thesis | verified (drift) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for d in (25, 50, 100, 200, 400, 600, 1000, 1500, 2000):
        start, goal = np.array([0, 0, 0.3, 0, 0, 0.0]), np.array([0.0, d, 1.2, 0, 0, 0])
        cells = {
            g: _timed_plan(params, sea, start, goal, PlanOptions(docking=False, guess=g)) for g in GUESSES
        }
        for g, c in cells.items():
            print(json.dumps({"distance_m": d, "guess": g, **c}), flush=True)
        dr, th = cells["drift"], cells["thesis"]
        ratio = dr["energy"] / th["energy"] if dr.get("energy") and th.get("energy") else float("nan")
        print(
            f"| {d} | {dr.get('n_steps', '-')} | {dr['total_s']:.2f} | {dr['iterations']} | {th['total_s']:.2f} "
            f"| {th['iterations']} | {ratio:.3f} | {'yes' if dr['ok'] else 'no'} |"
        )
    print("target: 2 km <= 5 s, iterations flat with distance")


def whole_map(params, runs: int = 5) -> None:
    """Two pairs of (b) whose sectors grow to most of the map (pair 23: 386 m apart, 2.6 km around
    the piers; pair 33: 1.5 km), on the grid of the map's whole extent at the grown-sector resolution."""
    from harbour_pairs import harbour_pairs

    from planner_service.astar import astar, grid_path, least_cost_path, path_cost
    from planner_service.maps import load_map
    from planner_service.obstacles import IllegalGrid, sector_obstacles
    from planner_service.planner import GRID_MAX_RESOLUTION_M, SIMPLIFY_TOLERANCE_M, Timing, prepare

    harbour = load_map(DEFAULT_MAP)
    drawn = harbour_pairs(harbour, params, 40)
    chosen = {"pair 23": drawn[23], "pair 33": drawn[33]}
    n0, n1, e0, e1 = harbour.extent
    simple, _ = harbour.simplified(SIMPLIFY_TOLERANCE_M)

    def timed(fn):
        times, out = [], None
        for _ in range(runs):
            t0 = time.perf_counter()
            out = fn()
            times.append(time.perf_counter() - t0)
        return statistics.median(times), out

    opts = PlanOptions()
    m = opts.sector_margin_m
    sector = (n0 - m, n1 + m, e0 - m, e1 + m)
    t_grid, grid = timed(
        lambda: IllegalGrid(
            sector_obstacles(simple, sector, opts.obstacle_half_width_m, opts.length_padding_m),
            simple,
            resolution=GRID_MAX_RESOLUTION_M,
        )
    )
    print()
    print(
        f"(d) path search over the whole bundled map: {grid.shape[0]} x {grid.shape[1]} cells at {grid.res:g} m, "
        f"{int((~grid.illegal).sum())} free (obstacle set + grid {t_grid:.3f} s); median of {runs}"
    )
    print(
        "| pair | apart [m] | path [m] | A* (thesis, Python) [s] | Dijkstra, whole graph [s] | "
        "coarse to fine (grid_path) [s] | A* / coarse to fine | same cost | whole warm start [s] |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for name, pair in chosen.items():
        start, goal = pair["start"], pair["goal"]
        s_ij, g_ij = grid.nearest_legal(*start[:2]), grid.nearest_legal(*goal[:2])
        t_py, p_py = timed(lambda s=s_ij, g=g_ij: astar(grid, s, g))
        t_d, p_d = timed(lambda s=s_ij, g=g_ij: least_cost_path(~grid.illegal, s, g))
        t_c, p_c = timed(lambda s=s_ij, g=g_ij: grid_path(grid, s, g))
        popts = PlanOptions(docking=pair["docking"])
        t_prep, _ = timed(lambda a=start, b=goal, o=popts: prepare(params, harbour, a, b, o, Timing(), []))
        same = max(abs(path_cost(p) - path_cost(p_py)) for p in (p_d, p_c)) < 1e-6
        print(
            f"| {name} | {pair['distance_m']:.0f} | {path_cost(p_c) * grid.res:.0f} | {t_py:.3f} | {t_d:.3f} "
            f"| {t_c:.3f} | {t_py / t_c:.1f}x | {'yes' if same else 'no'} | {t_prep:.3f} |"
        )
    print("target: A* over the whole bundled map <= 0.3 s")


def scenarios(args, params) -> None:
    rows = []
    for name in args.scenarios.split(","):
        sc, harbour, _ = load_checked(SCENARIOS_DIR / f"{name}.toml")
        for cfg in args.configs.split(","):
            opts = PlanOptions(max_time_s=sc.max_time_s, docking=sc.docking, **CONFIGS[cfg])
            with environment(cfg):
                runs = [plan(params, harbour, sc.start, sc.goal, opts) for _ in range(args.runs)]
            med = {
                k: statistics.median(getattr(r.timing, k) for r in runs)
                for k in ("astar_s", "build_s", "solve_s", "total_s")
            }
            last = runs[-1]
            cell = {
                "scenario": name,
                "config": cfg,
                **med,
                "iterations": last.iterations,
                "rounds": last.rounds,
                "constraints": last.n_obstacle_constraints,
                "rectangles": last.obstacles.n,
                "status": last.ocp.status,
                "safe": last.verification.safe,
                "ok": all(r.ok for r in runs),
                "energy": last.energy,
            }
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


FOUR_AZIMUTH_TARGET = 2.0  # S3 on the four-azimuth vessel: at most this times the two-thruster plan


def vessels(args) -> None:
    """Each scenario planned for the thesis's two thrusters and for the four azimuths in sectors,
    the two alternating run by run (side by side on this noisy machine); the median of each."""
    fleet = {name: load_vessel(name) for name in ("milliampere", "milliampere-4az")}
    for params in fleet.values():
        warm_up(params)
    print("\n| scenario | vessel | total [s] | × two thrusters | iterations | energy [N^1.5 s] | ok | target |")
    print("|---|---|---|---|---|---|---|---|")
    for name in args.scenarios.split(","):
        sc, harbour, _ = load_checked(SCENARIOS_DIR / f"{name}.toml")
        opts = PlanOptions(max_time_s=sc.max_time_s, docking=sc.docking)
        cells = {v: [] for v in fleet}
        for _ in range(args.runs):
            for v, params in fleet.items():
                cells[v].append(_timed_plan(params, harbour, sc.start, sc.goal, opts))
        base = statistics.median(c["total_s"] for c in cells["milliampere"])
        for v, runs in cells.items():
            med = statistics.median(c["total_s"] for c in runs)
            ratio = med / base
            target = ""
            if v != "milliampere" and name == "s3":
                target = f"≤ {FOUR_AZIMUTH_TARGET:g}× {'met' if ratio <= FOUR_AZIMUTH_TARGET else 'missed'}"
            print(
                f"| {name} | {v} | {med:.3f} | {ratio:.2f} | {runs[-1]['iterations']} | {runs[-1]['energy']:.0f} "
                f"| {sum(c['ok'] for c in runs)}/{len(runs)} | {target} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
