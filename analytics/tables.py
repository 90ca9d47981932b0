"""The metric columns every table shows (analyze, compare, the study's report) and how a value is
printed in them. Light on purpose: the CLI modules import it at start-up."""

from __future__ import annotations

import math

METRIC_KEYS = (  # every metric of analyze, in its order (sweeps store one column each)
    "E_elec_kJ",
    "E_mech",
    "IAE",
    "IAEW",
    "DNO_min_m",
    "clearance_min_m",
    "C",
    "AWT",
    "contacts",
    "impact_speed_max_mps",
    "berthing_speed_mps",
)
COLUMNS = (
    ("E_elec_kJ", "E_elec [kJ]"),
    ("E_mech", "E_mech"),
    ("IAE", "IAE"),
    ("IAEW", "IAEW"),
    ("DNO_min_m", "DNO min [m]"),
    ("clearance_min_m", "clearance min [m]"),
    ("C", "C"),
    ("AWT", "AWT"),
)
BERTH_COLUMNS = (
    ("contacts", "contacts"),
    ("impact_speed_max_mps", "max impact [m/s]"),
    ("berthing_speed_mps", "berthing speed [m/s]"),
)


def format_metric(v, digits: int = 2) -> str:
    """A metric for a table cell: `digits` decimals, or "–" when it is missing or not finite."""
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{digits}f}"
