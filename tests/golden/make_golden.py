"""Regenerate the golden logs: small (2 Hz) S1 logs of the four methods from the study, and their
metrics as `expected.json`. Run: .venv/bin/python tests/golden/make_golden.py  (then commit)."""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))

from analytics.analyze import analyze_run  # noqa: E402
from analytics.ingest import connect, ingest  # noqa: E402
from analytics.topicmap import load_topic_map  # noqa: E402
from dock.study import Run, fly  # noqa: E402
from planner_service import DEFAULT_MAP  # noqa: E402
from planner_service.maps import load_map  # noqa: E402
from sim.vessel import load_vessel  # noqa: E402

RUNS = [Run("s1", m, None) for m in ("ocp", "trf", "app", "mpc")]


def main() -> None:
    expected = {}
    with tempfile.TemporaryDirectory() as tmp:
        con = connect(Path(tmp) / "g.duckdb")
        for run in RUNS:
            info = fly(run, str(HERE), seed=0, log_hz=2.0)
            for extra in HERE.glob(f"{run.key}.traj.json"):
                extra.unlink()  # only the logs are golden
            log = Path(info["log"])
            a = analyze_run(
                con, ingest(con, log).run_id, load_topic_map(), load_vessel(), load_map(DEFAULT_MAP)
            )
            expected[log.name] = a.to_json()["metrics"]
        con.close()
    (HERE / "expected.json").write_text(json.dumps(expected, indent=1, sort_keys=True) + "\n")
    print(f"wrote {len(expected)} golden logs and expected.json")


if __name__ == "__main__":
    main()
