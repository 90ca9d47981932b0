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


def test_the_recorded_library_versions_are_importlib_metadata_s():
    """Provenance reads the versions from the dist-info folder names (fast): the same as asking
    importlib.metadata for each."""
    from importlib import metadata

    from sim.provenance import LIBRARIES, _dist_info_versions, library_versions

    for name in LIBRARIES:
        try:
            want = metadata.version(name)
        except metadata.PackageNotFoundError:
            want = "not installed"
        assert library_versions()[name] == want, name
    assert _dist_info_versions()  # the fast path is what found them
