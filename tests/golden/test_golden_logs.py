"""The golden logs (2 Hz S1 logs of the study's four methods, tests/golden/*.mcap) re-analyse to the
metrics recorded when they were made (make_golden.py).

These detect change, not correctness: the expected numbers come from the same code. The closed-form
tests (test_closed_form.py) are the correctness tests of the metrics."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
EXPECTED = json.loads((HERE / "expected.json").read_text())


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_golden_log_metrics(run_cli, tmp_path, name):
    code, out, err = run_cli("analyze", HERE / name, "--db", tmp_path / "g.duckdb", "--json")
    assert code == 0, err
    got = json.loads(out)["metrics"]
    for key, want in EXPECTED[name].items():
        if want is None:  # unavailable when made (e.g. berthing speed: S1 does not end at a quay)
            assert got[key] is None, key
        else:
            assert got[key] == pytest.approx(want, rel=1e-6, abs=1e-9), key


@pytest.mark.slow
def test_golden_logs_keep_the_thesis_ranking(tmp_path):
    """OCP-TP is the lowest-energy automatic method in S1, as in thesis Table 5.10: computed now,
    through the library's pipeline, from the four logs (not read from expected.json)."""
    from analytics.pipeline import analyze_log

    db = tmp_path / "rank.duckdb"
    e = {
        name.split("-")[1].split(".")[0]: analyze_log(HERE / name, db).analysis.metrics["E_mech"]
        for name in EXPECTED
    }
    assert set(e) == {"ocp", "trf", "app", "mpc"}
    assert e["ocp"] == min(e.values())
