"""Peak memory of `analyze` on big logs, side by side in one run (issue: bounded-memory ingest).

Cases (written to a temporary folder, uncompressed, from the golden S1 run):
  camera      ~1 GB: the run plus 4400 rgb8 320x240 frames; default flags (frames skipped as heavy)
  camera+all  the same log with --include-heavy (frames stored as UTINYINT[] columns)
  small       the run repeated --repeat times (many small messages, no frames)

Each case runs `analyze LOG --db DB --json` in a fresh process and reports its peak RSS
(getrusage) and wall time. Target: peak RSS <= 500 MB for a 1 GB log of any content.

Usage: .venv/bin/python benchmarks/ingest_memory_bench.py [--images 4400] [--repeat 300] [--cases camera,small]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from heavy_log import write_heavy_log  # noqa: E402

GOLDEN = ROOT / "tests" / "golden" / "s1-ocp.mcap"
RUNNER = (
    # VmHWM [KiB], the process's own peak (ru_maxrss would keep the forked parent's)
    "import sys\n"
    "from dock.cli import analyze_main\n"
    "code = analyze_main(sys.argv[1:])\n"
    "print('MAXRSS', next(l.split()[1] for l in open('/proc/self/status') if l.startswith('VmHWM')), file=sys.stderr)\n"
    "sys.exit(code)\n"
)


def run_analyze(log: Path, db: Path, *extra: str) -> dict:
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-c", RUNNER, str(log), "--db", str(db), "--json", *extra],
        capture_output=True,
        text=True,
    )
    wall = time.perf_counter() - t0
    rss_kb = int(next(line.split()[1] for line in proc.stderr.splitlines() if line.startswith("MAXRSS")))
    doc = json.loads(proc.stdout) if proc.returncode == 0 else {}
    return {
        "exit": proc.returncode,
        "wall_s": wall,
        "peak_rss_mb": rss_kb / 1024,
        "messages": doc.get("run", {}).get("message_count"),
        "skipped": list(doc.get("skipped_topics", {})),
        "error": "" if proc.returncode == 0 else proc.stderr.strip().splitlines()[0],
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--images", type=int, default=4400)
    ap.add_argument("--repeat", type=int, default=300)
    ap.add_argument(
        "--cases", default="camera,small", help="camera (with and without --include-heavy), small"
    )
    args = ap.parse_args()
    cases = args.cases.split(",")
    print(f"# machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if "camera" in cases:
            camera = tmp / "camera.mcap"
            size = write_heavy_log(GOLDEN, camera, args.images)
            rows.append(("camera", size, run_analyze(camera, tmp / "a.duckdb")))
            rows.append(("camera+all", size, run_analyze(camera, tmp / "b.duckdb", "--include-heavy")))
            camera.unlink()
        if "small" in cases:
            small = tmp / "small.mcap"
            size = write_heavy_log(GOLDEN, small, 0, repeat=args.repeat)
            rows.append(("small", size, run_analyze(small, tmp / "c.duckdb")))
    for name, size, r in rows:
        print(json.dumps({"case": name, "log_mb": size / 1e6, **r}))
    print()
    print("| case | log [MB] | messages | peak RSS [MB] | wall [s] | exit | skipped topics |")
    print("|---|---|---|---|---|---|---|")
    for name, size, r in rows:
        print(
            f"| {name} | {size / 1e6:.0f} | {r['messages']} | {r['peak_rss_mb']:.0f} | {r['wall_s']:.1f} "
            f"| {r['exit']} | {', '.join(r['skipped']) or '-'} |"
        )
    print(
        "target: peak RSS <= 500 MB for a 1 GB log of any content: "
        + ", ".join(
            f"{name} {'met' if r['peak_rss_mb'] <= 500 and r['exit'] == 0 else 'missed'} ({r['peak_rss_mb']:.0f} MB)"
            for name, _, r in rows
        )
    )


if __name__ == "__main__":
    main()
