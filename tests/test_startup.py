"""A CLI that starts at once: importing it leaves the heavy libraries out (their cost is paid only by
the commands that use them). Checked in a fresh interpreter, not timed (benchmarks/startup_bench.py
times it)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = ("casadi", "duckdb", "rerun", "scipy", "matplotlib", "grpc", "dask", "pyarrow")


@pytest.mark.parametrize("module", ["dock.cli", "analytics.cli", "planner_service.cli"])
def test_importing_a_cli_module_leaves_the_heavy_libraries_out(module):
    probe = f"import json, sys, {module}; print(json.dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)))"
    run = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert json.loads(run.stdout) == []
