"""Rules of the road (COLREGs rules 13-18): the encounter the ferry has with each other vessel.

The geometry at the moment the encounter begins (the first time the closest point of approach, CPA,
comes within ENCOUNTER_CPA_M and its time, TCPA, within ENCOUNTER_TCPA_S), classified with the
thresholds NTNU's rlmpc publishes (Eriksen et al.): head-on when the other vessel lies within
HEAD_ON_DEG of the ferry's bow and their courses are opposite within HEAD_ON_DEG (rule 14);
overtaking when one comes up from more than 22.5 deg abaft the other's beam, the relative bearing in
OVERTAKING_SECTOR_DEG (rule 13): the ferry overtaking (it gives way) or being overtaken (it stands on,
rule 17); crossing otherwise (rule 15): the other vessel on the ferry's starboard side, the ferry gives
way; on its port side, it stands on. Rule 18 comes first: a vessel not under command, restricted in
her ability to manoeuvre, constrained by her draught, engaged in fishing or sailing (its AIS
navigational status or ship type) is kept clear of — the power-driven ferry gives way whatever the
geometry (except when it is being overtaken: rule 13 binds the overtaker). A vessel making less than
STATIONARY_MPS has no course: no encounter, an obstacle.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

HEAD_ON_DEG = 13.0
OVERTAKING_SECTOR_DEG = (112.5, 247.5)  # relative bearing from the overtaken vessel's bow
ENCOUNTER_CPA_M = 50.0  # a CPA closer than this ...
ENCOUNTER_TCPA_S = 300.0  # ... within this many seconds is an encounter
STATIONARY_MPS = 0.1

# AIS navigational status (ITU-R M.1371 table 45) and ship type (table 53) of rule 18's vessels
NAV_STATUS = {0: "under way using engine", 1: "at anchor", 2: "not under command",
              3: "restricted manoeuvrability", 4: "constrained by her draught", 5: "moored", 6: "aground",
              7: "engaged in fishing", 8: "under way sailing", 15: "not defined"}  # fmt: skip
RULE_18_STATUS = {2: "not under command", 3: "restricted in her ability to manoeuvre",
                  4: "constrained by her draught", 7: "engaged in fishing", 8: "sailing"}  # fmt: skip
RULE_18_SHIP_TYPE = {30: "engaged in fishing", 36: "sailing"}
TYPES = ("head-on", "crossing", "overtaking", "being overtaken", "none")


@dataclass(frozen=True)
class Encounter:
    """The ferry's encounter with one vessel: its type, the ferry's duty and the rule, the geometry
    at the onset (relative bearing of the vessel from the ferry's bow, clockwise; course difference,
    the vessel's less the ferry's) and the CPA over the plan."""

    vessel_id: str
    type: str  # TYPES
    ferry_role: str  # "give-way", "stand-on" or "none"
    rule: str  # "13", "14", "15", "17", "18" or ""
    cpa_m: float
    tcpa_s: float  # seconds from the departure to the CPA
    onset_s: float | None  # seconds from the departure to the encounter's start (None: none)
    relative_bearing_deg: float | None
    course_difference_deg: float | None
    nav_status: str
    reason: str = ""  # why a rule 18 duty, why none

    def to_json(self) -> dict:
        return asdict(self)


def status_of(nav_status: int | None, ship_type: int | None) -> tuple[str, str]:
    """(the status as text, rule 18's reason or "")."""
    text = NAV_STATUS.get(nav_status, "unknown") if nav_status is not None else "unknown"
    if nav_status in RULE_18_STATUS:
        return text, RULE_18_STATUS[nav_status]
    if ship_type in RULE_18_SHIP_TYPE:
        return text, RULE_18_SHIP_TYPE[ship_type]
    return text, ""


def classify_geometry(bearing_deg: float, course_diff_deg: float, bearing_from_other_deg: float,
                      ferry_speed: float, other_speed: float) -> tuple[str, str, str]:  # fmt: skip
    """(type, ferry role, rule) from the relative geometry: the other vessel's bearing from the
    ferry's bow, the courses' difference and the ferry's bearing from the other's bow [deg]."""
    b, d, bo = bearing_deg % 360.0, course_diff_deg % 360.0, bearing_from_other_deg % 360.0
    lo, hi = OVERTAKING_SECTOR_DEG
    if min(b, 360.0 - b) < HEAD_ON_DEG and abs(d - 180.0) < HEAD_ON_DEG:
        return "head-on", "give-way", "14"  # both alter to starboard
    if lo <= bo <= hi and ferry_speed > other_speed:
        return "overtaking", "give-way", "13"
    if lo <= b <= hi and other_speed > ferry_speed:
        return "being overtaken", "stand-on", "17"
    if 0.0 < b < lo:
        return "crossing", "give-way", "15"
    return "crossing", "stand-on", "17"


def encounter(vessel, times_s: np.ndarray, departure_unix: float, ferry_states: np.ndarray) -> Encounter:
    """The ferry's encounter with `vessel` (sim.traffic.TrafficVessel) along its motion: states
    (6, K) [north, east, heading, u, v, r] at `times_s` (K,) from the departure."""
    t_unix = departure_unix + np.asarray(times_s, dtype=float)
    pos_o, pos_t, vel_t = ferry_states[:2].T, vessel.position(t_unix), vessel.velocity(t_unix)
    psi = ferry_states[2]
    c, s = np.cos(psi), np.sin(psi)
    vel_o = np.stack([c * ferry_states[3] - s * ferry_states[4], s * ferry_states[3] + c * ferry_states[4]], axis=1)
    dist = np.hypot(*(pos_t - pos_o).T)
    k_cpa = int(np.argmin(dist))
    status, rule18 = status_of(getattr(vessel, "nav_status", None), getattr(vessel, "ship_type", None))
    base = {"vessel_id": vessel.id, "cpa_m": float(dist[k_cpa]), "tcpa_s": float(times_s[k_cpa]), "nav_status": status}
    rel, rv = pos_t - pos_o, vel_t - vel_o
    vv = np.maximum(np.einsum("ij,ij->i", rv, rv), 1e-12)
    tcpa = -np.einsum("ij,ij->i", rel, rv) / vv
    dcpa = np.hypot(*(rel + rv * tcpa[:, None]).T)
    risky = (tcpa >= 0.0) & (tcpa <= ENCOUNTER_TCPA_S) & (dcpa <= ENCOUNTER_CPA_M)
    speed_t = np.hypot(*vel_t.T)
    if not risky.any():
        return Encounter(**base, type="none", ferry_role="none", rule="", onset_s=None, relative_bearing_deg=None,
                         course_difference_deg=None, reason=f"no CPA within {ENCOUNTER_CPA_M:g} m in {ENCOUNTER_TCPA_S:g} s")  # fmt: skip
    k = int(np.argmax(risky))
    if speed_t[k] < STATIONARY_MPS:
        return Encounter(**base, type="none", ferry_role="none", rule="", onset_s=float(times_s[k]),
                         relative_bearing_deg=None, course_difference_deg=None,
                         reason="stationary (no course over ground): an obstacle")  # fmt: skip
    course_o = math.atan2(vel_o[k, 1], vel_o[k, 0]) if np.hypot(*vel_o[k]) > STATIONARY_MPS else float(psi[k])
    course_t = math.atan2(vel_t[k, 1], vel_t[k, 0])
    bearing = math.degrees(math.atan2(rel[k, 1], rel[k, 0]) - float(psi[k]))
    from_other = math.degrees(math.atan2(-rel[k, 1], -rel[k, 0]) - course_t)
    diff = math.degrees(course_t - course_o)
    kind, role, rule = classify_geometry(bearing, diff, from_other, float(np.hypot(*vel_o[k])), float(speed_t[k]))
    reason = ""
    if rule18 and kind != "being overtaken":
        role, rule, reason = "give-way", "18", f"the other vessel is {rule18}: the ferry keeps out of her way"
    return Encounter(**base, type=kind, ferry_role=role, rule=rule, onset_s=float(times_s[k]),
                     relative_bearing_deg=bearing % 360.0, course_difference_deg=(diff + 180.0) % 360.0 - 180.0,
                     reason=reason)  # fmt: skip


def encounters(vessels, times_s: np.ndarray, departure_unix: float, ferry_states: np.ndarray) -> list[Encounter]:
    return [encounter(v, times_s, departure_unix, ferry_states) for v in vessels]
