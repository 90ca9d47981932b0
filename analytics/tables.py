"""The metric columns every table shows (analyze, compare, the study's report) and how a value is
printed in them. Light on purpose: the CLI modules import it at start-up."""

from __future__ import annotations

import math

from sim.names import CROSSING_KEYS, TRAFFIC_KEYS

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
    *CROSSING_KEYS,  # a crossing's (docs/design.md §9; unavailable for a run that does not end at a berth)
    *TRAFFIC_KEYS,  # other vessels' (docs/design.md §9; unavailable without a tracked-vessels topic)
)
# the thesis's indices integrate a dimensionless rate over time, so they are in seconds: E_mech of
# full-speed thrusters (sum_i (|n_i|/n_max)^3), IAE of the normalised error, C of the normalised
# accelerations, AWT of the normalised actuator rates; IAEW = IAE * E_elec
METRIC_UNITS = {
    "E_elec_kJ": "kJ",
    "E_mech": "s",
    "IAE": "s",
    "IAEW": "kJ s",
    "DNO_min_m": "m",
    "clearance_min_m": "m",
    "C": "s",
    "AWT": "s",
    "contacts": "",
    "impact_speed_max_mps": "m/s",
    "berthing_speed_mps": "m/s",
    "contacts_outside_berth": "",
    "berth_impact_speed_mps": "m/s",
    "hold_slide_m": "m",
    "hold_force_n": "N",
    "hold_energy_kj": "kJ",
    "time_to_steady_hold_s": "s",
    "undock_clearance_gain_m": "m",
    "hold_missing_force_n": "N",
    "hold_saturated_s": "s",
    "min_vessel_distance_m": "m",
    "safety_domain_time_s": "s",
    "vessel_contacts": "",
    "rules_broken": "",
}
COLUMNS = (
    ("E_elec_kJ", "E_elec [kJ]"),
    ("E_mech", "E_mech [s]"),
    ("IAE", "IAE [s]"),
    ("IAEW", "IAEW [kJ s]"),
    ("DNO_min_m", "DNO min [m]"),
    ("clearance_min_m", "clearance min [m]"),
    ("C", "C [s]"),
    ("AWT", "AWT [s]"),
)
BERTH_COLUMNS = (
    ("contacts", "contacts"),
    ("impact_speed_max_mps", "max impact [m/s]"),
    ("berthing_speed_mps", "berthing speed [m/s]"),
)


CROSSING_COLUMNS = (
    ("contacts_outside_berth", "contacts outside berth"),
    ("berth_impact_speed_mps", "berth impact [m/s]"),
    ("hold_slide_m", "hold slide [m]"),
    ("hold_force_n", "hold force [N]"),
    ("hold_energy_kj", "hold energy [kJ]"),
    ("time_to_steady_hold_s", "to steady hold [s]"),
    ("undock_clearance_gain_m", "undock gain 10 s [m]"),
    ("hold_missing_force_n", "hold short by [N]"),
    ("hold_saturated_s", "hold saturated [s]"),
)


COUNT_KEYS = ("contacts", "contacts_outside_berth", "vessel_contacts", "rules_broken")  # shown and exported as integers
TRAFFIC_COLUMNS = (
    ("min_vessel_distance_m", "min vessel distance [m]"),
    ("safety_domain_time_s", "in safety domain [s]"),
    ("vessel_contacts", "vessel contacts"),
    ("rules_broken", "COLREGs rules broken"),
)


def format_metric(v, digits: int = 2) -> str:
    """A metric for a table cell: `digits` decimals, or "–" when it is missing or not finite."""
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{digits}f}"


def column_name(key: str) -> str:
    """A metric's exported column name, its unit in the name (IAE -> IAE_s, E_elec_kJ stays)."""
    unit = METRIC_UNITS.get(key, "")
    suffix = "_" + unit.replace(" ", "_").replace("/", "p")
    return (
        key
        if not unit or key.endswith(suffix) or key.endswith(("_m", "_mps", "_kJ", "_kj", "_n"))
        else key + suffix
    )


def console(stderr: bool = False):
    """A rich Console for tables: the terminal's width, or 200 columns when piped (rich's default of
    80 cut names short: "cleara...")."""
    import sys

    from rich.console import Console

    stream = sys.stderr if stderr else sys.stdout
    return Console(stderr=stderr, width=None if stream.isatty() else 200)
