"""Identification and replay of a 10-minute sea-trial-like log, beside ingesting the same log.

    python benchmarks/sysid_bench.py [--minutes 10] [--runs 3]

The log: sim.excitation's manoeuvres flown by the DP on a perturbed milliAmpere (damping x1.5,
thrust 0.6, surge added mass x1.2), milliAmpere's navigation (3.7 Hz, noise), written as MCAP.
Each step is timed from the file (reading included), the median of --runs; identification's first
use compiles its interval function (cached after), shown on its own line.
Targets (issue 32): identify <= 30 s, replay <= 2 s.

--four-azimuth: the 2025 ferry instead (issue 42): two real-like 8-minute logs of the four-azimuth
vessel (its slow actuators, modes switching every 30-90 s, navigation at 1 Hz and 8.5 Hz with
dropouts, noisy actuator measurements) and `identify --fit actuators,damping,thrust` on both, whole
process (the command as a user runs it). Target: <= 60 s.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from analytics.identify import apply_factors, identify, parse_fit, with_thrust_gain
from analytics.replay import load_trial, replay
from dock.pipeline import fly_excitation, write_log
from sim.loop import SimConfig
from sim.navigation import MILLIAMPERE
from sim.vessel import load_vessel

TRUTH = {
    "damping_surge": 1.5,
    "damping_sway": 1.5,
    "damping_yaw": 1.5,
    "damping_cross": 1.5,
    "added_m11": 1.2,
}


def timed(fn, runs: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(runs):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--four-azimuth", action="store_true", help="the four-azimuth ferry's logs instead")
    args = ap.parse_args()
    if args.four_azimuth:
        four_azimuth(args.runs)
        return
    base = load_vessel()
    truth = with_thrust_gain(apply_factors(base, TRUTH), 0.6)
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "trial.mcap"
        cfg = SimConfig(seed=11, extra_time_s=0.0)
        write_log(
            fly_excitation(base, 60 * args.minutes, cfg, plant=truth, navigation=MILLIAMPERE),
            log,
            {},
            "bench",
        )
        names = parse_fit("damping,thrust,added_mass")

        def ingest():
            from analytics.ingest import connect
            from analytics.ingest import ingest as store

            con = connect(Path(tmp) / f"bench-{time.perf_counter_ns()}.duckdb")
            store(con, log)
            con.close()

        t_ingest, _ = timed(ingest, args.runs)
        t_load, _ = timed(lambda: load_trial(log), args.runs)
        t_first, _ = timed(lambda: identify(base, [load_trial(log)], names, "thrusters"), 1)
        t_ident, result = timed(lambda: identify(base, [load_trial(log)], names, "thrusters"), args.runs)
        t_replay, rep = timed(lambda: replay([log], base, "thrusters"), args.runs)
    print(f"{args.minutes:g}-minute log: {rep.windows} replay windows, {result.windows} fit windows")
    print("| step | wall [s] | x ingest | target |")
    print("|---|---|---|---|")
    rows = [
        ("ingest into DuckDB (analyze's)", t_ingest, ""),
        ("read the log's signals (load_trial)", t_load, ""),
        ("identify, first use (compiles)", t_first, ""),
        (
            "identify (8 parameters, thrusters input)",
            t_ident,
            "<= 30 s " + ("met" if t_ident <= 30 else "missed"),
        ),
        ("replay (model + constant velocity)", t_replay, "<= 2 s " + ("met" if t_replay <= 2 else "missed")),
    ]
    for name, t, target in rows:
        print(f"| {name} | {t:.2f} | {t / t_ingest:.1f} | {target} |")
    print("factors:", {k: round(v["value"], 3) for k, v in result.parameters.items()})


FOUR_AZIMUTH_TARGET_S = 60.0


def four_azimuth(runs: int) -> None:
    import subprocess
    import sys

    from dock.pipeline import measure_actuators
    from sim.navigation import MILLIAMPERE_1HZ, MILLIAMPERE_8HZ

    base = load_vessel("milliampere-4az")
    truth = with_thrust_gain(apply_factors(base, {k: 1.3 for k in TRUTH if k.startswith("damping")}), 0.8)
    with tempfile.TemporaryDirectory() as tmp:
        logs = []
        for seed, nav in ((31, MILLIAMPERE_1HZ), (32, MILLIAMPERE_8HZ)):
            flight = fly_excitation(base, 480.0, SimConfig(seed=seed, extra_time_s=0.0), plant=truth,
                                    navigation=nav, direct_every_s=(30.0, 90.0))  # fmt: skip
            measure_actuators(flight, 5.0, 0.3, seed)
            logs.append(Path(tmp) / f"trial{seed}.mcap")
            write_log(flight, logs[-1], {}, "dp")
        cmd = [sys.executable, "-m", "dock", "identify", *map(str, logs), "-o", str(Path(tmp) / "id.toml"),
               "--vessel", "milliampere-4az", "--fit", "actuators,damping,thrust", "--json"]  # fmt: skip

        def run():
            subprocess.run(cmd, check=True, capture_output=True)

        t_first, _ = timed(run, 1)
        t, _ = timed(run, runs)
    met = "met" if t <= FOUR_AZIMUTH_TARGET_S else "missed"
    print("| step | wall [s] | target |")
    print("|---|---|---|")
    print(f"| identify --fit actuators,damping,thrust, two 8-minute logs, first use (compiles) | {t_first:.1f} | |")
    print(f"| identify --fit actuators,damping,thrust, two 8-minute logs (median of {runs}) | {t:.1f} | "
          f"<= {FOUR_AZIMUTH_TARGET_S:g} s {met} |")  # fmt: skip


if __name__ == "__main__":
    main()
