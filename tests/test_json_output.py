"""--json output is standard JSON: no Infinity or NaN, which parsers outside Python reject (issue 35)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from sim.jsonout import dumps, finite_or_none


def _strict_loads(text: str):
    def refuse(token):
        raise ValueError(f"non-standard JSON constant {token}")

    return json.loads(text, parse_constant=refuse)


@pytest.mark.parametrize(
    "value, expected",
    [
        ({"a": math.inf}, {"a": None}),
        ({"a": [1.0, -math.inf, math.nan]}, {"a": [1.0, None, None]}),
        ({"a": (np.float64("inf"), np.float32(2.0))}, {"a": [None, 2.0]}),
        ({"nested": {"deeper": [{"x": float("nan")}]}}, {"nested": {"deeper": [{"x": None}]}}),
        ({"ok": 1, "s": "inf", "b": True}, {"ok": 1, "s": "inf", "b": True}),
    ],
)
def test_non_finite_numbers_become_null(value, expected):
    assert _strict_loads(dumps(value)) == expected
    assert finite_or_none(value) == expected


def test_an_infinite_metric_is_null_with_its_reason_in_unavailable():
    from analytics.analyze import RunAnalysis

    a = RunAnalysis(run={"run_id": 1}, t=np.zeros(1), metrics={"DNO_min_m": math.inf, "IAE": 3.0})
    doc = _strict_loads(dumps(a.to_json()))
    assert doc["metrics"]["DNO_min_m"] is None and doc["metrics"]["IAE"] == 3.0
    assert "nothing within" in doc["unavailable"]["DNO_min_m"]


def test_the_plan_summary_of_dock_plan_json_is_standard_json(run_cli, tmp_path):
    code, out, err = run_cli("plan", "--scenario", "s1", "-o", str(tmp_path / "s1.traj.json"), "--json")
    assert code == 0, err
    assert _strict_loads(out)["converged"] is True
