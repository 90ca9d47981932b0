"""Start-up of the CLI's light commands, beside `python -c pass` and a bare Typer app with rich help
(the floor any Typer CLI pays), measured in the same run: the median of --runs fresh processes each.

    python benchmarks/startup_bench.py [--runs 7]

Target (issue 36): `dock --help`, `dock version`, `dock map info` and `analyze --help` <= 0.3 s.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
TYPER_FLOOR = (
    "import typer\napp = typer.Typer()\n@app.command()\ndef main(x: int = 1):\n    'A bare app.'\n"
    "app(['--help'], standalone_mode=False)\n"
)
COMMANDS = {
    "python -c pass": [sys.executable, "-c", "pass"],
    "bare Typer app --help": [sys.executable, "-c", TYPER_FLOOR],
    "dock --help": [str(BIN / "dock"), "--help"],
    "dock version": [str(BIN / "dock"), "version"],
    "dock map info": [str(BIN / "dock"), "map", "info", str(ROOT / "maps" / "trondheim.json")],
    "analyze --help": [str(BIN / "analyze"), "--help"],
    "dock plan --help": [str(BIN / "dock"), "plan", "--help"],
}


# as a user's installation runs: the modules' compiled bytecode cached (an environment that sets
# PYTHONDONTWRITEBYTECODE recompiles every module of the tool at every start: ~0.1 s more here)
ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def median_start(cmd: list[str], runs: int) -> float:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run(cmd, capture_output=True, check=True, env=ENV)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7)
    args = ap.parse_args()
    for cmd in COMMANDS.values():  # warm the file cache and the .pyc files
        subprocess.run(cmd, capture_output=True, check=True, env=ENV)
    print("| command | median start-up [s] | target |")
    print("|---|---|---|")
    for name, cmd in COMMANDS.items():
        t = median_start(cmd, args.runs)
        light = name in ("dock --help", "dock version", "dock map info", "analyze --help")
        verdict = ("met" if t <= 0.3 else "missed") if light else ""
        print(f"| {name} | {t:.3f} | {'<= 0.3 s ' + verdict if light else ''} |", flush=True)


if __name__ == "__main__":
    main()
