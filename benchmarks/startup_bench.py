"""Start-up of the CLI's light commands, beside `python -c pass` and a bare Typer app with rich help
(the floor any Typer CLI pays), measured in the same run: the median of --runs fresh processes each,
in two installations side by side:

- `editable`: this checkout's development install (`pip install -e`), whose import hook (setuptools'
  editable finder) every import passes through;
- `wheel`: the tool as a user installs it, a wheel built from this checkout (`pip wheel --no-deps`)
  installed into a fresh venv whose dependencies are the development venv's (a path entry in a .pth,
  so nothing is downloaded and the libraries imported are the same files).

    python benchmarks/startup_bench.py [--runs 7] [--no-wheel]

Target (issue 36): `dock --help`, `dock version`, `dock map info` and `analyze --help` <= 0.3 s in a
user's installation (the wheel column).

Then the commands that work (issue 45), whole process beside the in-process work of the same
command (its second call in one process: imports and compiled functions warm) and the target
min(limit, start-up + 1.5 x in-process), start-up being `dock version`'s: `dock plan --scenario s1`
<= 0.6 s, `dock simulate` of the S3 plan <= 0.6 s, `analyze` of the S1 log <= 0.8 s.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks.plan_bench import host_loop_ms  # noqa: E402

TYPER_FLOOR = (
    "import typer\napp = typer.Typer()\n@app.command()\ndef main(x: int = 1):\n    'A bare app.'\n"
    "app(['--help'], standalone_mode=False)\n"
)
# name -> (program in the installation's bin folder, arguments)
COMMANDS = {
    "python -c pass": ("python", ["-c", "pass"]),
    "bare Typer app --help": ("python", ["-c", TYPER_FLOOR]),
    "dock --help": ("dock", ["--help"]),
    "dock version": ("dock", ["version"]),
    "dock map info": ("dock", ["map", "info", str(ROOT / "maps" / "trondheim.json")]),
    "analyze --help": ("analyze", ["--help"]),
    "dock plan --help": ("dock", ["plan", "--help"]),
}
LIGHT = ("dock --help", "dock version", "dock map info", "analyze --help")
TARGET_S = 0.3

# as a user's installation runs: the modules' compiled bytecode cached (an environment that sets
# PYTHONDONTWRITEBYTECODE recompiles every module of the tool at every start: ~0.1 s more here)
ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def wheel_install(workdir: Path) -> Path:
    """A venv holding this checkout's wheel, its dependencies the development venv's; its bin folder."""
    venv = workdir / "venv"
    quiet = {"check": True, "capture_output": True}
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", workdir, ROOT], **quiet)
    subprocess.run([sys.executable, "-m", "venv", venv], **quiet)
    wheel = next(workdir.glob("ferry_dock-*.whl"))
    subprocess.run([venv / "bin" / "python", "-m", "pip", "install", "-q", "--no-deps", wheel], **quiet)
    site = subprocess.run(
        [venv / "bin" / "python", "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    # a plain path entry: the development venv's .pth files (its editable hook) are not run
    Path(site, "_dev_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    return venv / "bin"


def median_start(cmd: list[str], runs: int) -> float:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run(cmd, capture_output=True, check=True, env=ENV)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


IN_PROCESS = (
    "import sys, time, contextlib, io\nfrom dock.cli import main\nargs = sys.argv[1:]\n"
    "with contextlib.redirect_stdout(io.StringIO()):\n    main(args)\n    t0 = time.perf_counter()\n"
    "    main(args)\nprint(time.perf_counter() - t0)\n"
)


def work_commands(tmp: Path, bin_dir: Path) -> dict:
    """name -> (arguments of `dock`, limit [s]); makes the S1 and S3 plans and the S1 log they read."""
    dock = str(bin_dir / "dock")
    for name in ("s1", "s3"):
        subprocess.run(
            [dock, "plan", "--scenario", name, "-o", tmp / f"{name}.traj.json"],
            check=True,
            capture_output=True,
        )
    subprocess.run(
        [dock, "simulate", tmp / "s1.traj.json", "-o", tmp / "s1.mcap"], check=True, capture_output=True
    )
    return {
        "dock plan --scenario s1": (["plan", "--scenario", "s1", "-o", str(tmp / "p.traj.json")], 0.6),
        "dock simulate s3.traj.json": (
            ["simulate", str(tmp / "s3.traj.json"), "-o", str(tmp / "s.mcap")],
            0.6,
        ),
        "analyze s1.mcap": (["analyze", str(tmp / "s1.mcap"), "--db", str(tmp / "a.duckdb")], 0.8),
    }


def measure_work(tmp: Path, installs: dict, runs: int, user: str) -> None:
    """The work commands' table: whole process per installation, in process, and the verdict."""
    start = median_start([str(installs[user] / "dock"), "version"], runs)
    work = work_commands(tmp, installs[user])
    print(
        "\n| command | "
        + " | ".join(f"{i}, whole process [s]" for i in installs)
        + " | in process [s] | target [s] | verdict |"
    )
    print("|---|" + "---|" * len(installs) + "---|---|---|")
    for name, (argv, limit) in work.items():
        whole = {inst: median_start([str(b / "dock"), *argv], runs) for inst, b in installs.items()}
        inner = statistics.median(
            float(subprocess.run([str(installs[user] / "python"), "-c", IN_PROCESS, *argv], check=True,
                                 capture_output=True, text=True, env=ENV).stdout.split()[-1])
            for _ in range(max(3, runs // 2))
        )  # fmt: skip
        target = min(limit, start + 1.5 * inner)
        verdict = "met" if whole[user] <= target else "missed"
        print(f"| {name} | " + " | ".join(f"{t:.3f}" for t in whole.values())
              + f" | {inner:.3f} | {target:.2f} (start-up {start:.2f} + 1.5 x, <= {limit}) | {verdict} |", flush=True)  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--no-wheel", action="store_true", help="Measure the editable install only.")
    ap.add_argument(
        "--no-work", action="store_true", help="Only the light commands, not plan/simulate/analyze."
    )
    args = ap.parse_args()
    print(f"# host speed: a Python loop of 10^6 additions took {host_loop_ms():.0f} ms (the fastest of 5)")
    with tempfile.TemporaryDirectory() as tmp:
        installs = {"editable": Path(sys.executable).parent}
        if not args.no_wheel:
            installs["wheel"] = wheel_install(Path(tmp))
        cmds = {
            (name, inst): [str(b / prog), *argv]
            for name, (prog, argv) in COMMANDS.items()
            for inst, b in installs.items()
        }
        for cmd in cmds.values():  # warm the file cache and the .pyc files
            subprocess.run(cmd, capture_output=True, check=True, env=ENV)
        user = list(installs)[-1]
        print("| command | " + " | ".join(f"{i} [s]" for i in installs) + f" | target ({user}) |")
        print("|---|" + "---|" * len(installs) + "---|")
        for name in COMMANDS:
            times = {inst: median_start(cmds[name, inst], args.runs) for inst in installs}
            verdict = (
                f"<= {TARGET_S} s: {'met' if times[user] <= TARGET_S else 'missed'}" if name in LIGHT else ""
            )
            print(
                f"| {name} | " + " | ".join(f"{t:.3f}" for t in times.values()) + f" | {verdict} |",
                flush=True,
            )
        if not args.no_work:
            measure_work(Path(tmp), installs, args.runs, user)


if __name__ == "__main__":
    main()
