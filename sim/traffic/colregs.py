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
from dataclasses import asdict, dataclass, replace

import numpy as np

from sim.frames import to_ned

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
    """The ferry's encounter with `vessel` (sim.traffic.vessels.TrafficVessel) along its motion: states
    (6, K) [north, east, heading, u, v, r] at `times_s` (K,) from the departure."""
    t_unix = departure_unix + np.asarray(times_s, dtype=float)
    pos_o, pos_t, vel_t = ferry_states[:2].T, vessel.position(t_unix), vessel.velocity(t_unix)
    psi = ferry_states[2]
    vel_o = np.stack(to_ned(ferry_states[3], ferry_states[4], psi), axis=1)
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


def judged_encounter(vessel, times_s: np.ndarray, departure_unix: float, states: np.ndarray) -> dict:
    """The encounter with `vessel` along the motion and what the ferry did in it (`encounter`'s
    fields and `judge`'s), as the verification, `dock traffic info --plan` and `analyze` report it."""
    e = encounter(vessel, times_s, departure_unix, states)
    return e.to_json() | judge(vessel, e, times_s, departure_unix, states)


# the independent judgement of an encounter (`judge`): over the rules' window around the CPA
JUDGE_BEFORE_S, JUDGE_AFTER_S = 40.0, 10.0
JUDGE_MAX_DRIFT_DEG, JUDGE_MAKING_WAY_MPS = 30.0, 0.2
JUDGE_MAX_PORT_TURN_DEG = 10.0
ACTION_TURN_DEG, ACTION_SPEED_FRACTION = 10.0, 0.25  # a change this large is an action (rule 8)


def judge(vessel, e: Encounter, times_s: np.ndarray, departure_unix: float, states: np.ndarray) -> dict:
    """What the ferry did in the encounter `e`, judged from its motion alone: the side it passed the
    vessel on, whether it crossed her track ahead of her bow, the largest turn to port from its
    heading at the onset, when its action began (a turn of ACTION_TURN_DEG or a speed change of
    ACTION_SPEED_FRACTION), the largest drift while making way, and a verdict per rule it owed."""
    out = {"passing_side": None, "crossed_ahead": None, "max_port_turn_deg": None, "action_s": None,
           "max_drift_deg": None, "verdicts": {}}  # fmt: skip
    if e.type == "none":
        return out
    t = np.asarray(times_s, dtype=float)
    pos = vessel.position(departure_unix + t)
    rel = pos - states[:2].T
    k = int(np.argmin(np.hypot(*rel.T)))
    bearing = (math.degrees(math.atan2(rel[k, 1], rel[k, 0]) - states[2, k])) % 360.0
    out["passing_side"] = "starboard" if 0.0 < bearing < 180.0 else "port"
    course = vessel.course(departure_unix + t)
    c, s = np.cos(course), np.sin(course)
    along = (states[0] - pos[:, 0]) * c + (states[1] - pos[:, 1]) * s
    cross = -(states[0] - pos[:, 0]) * s + (states[1] - pos[:, 1]) * c
    flips = np.flatnonzero(np.diff(np.sign(cross)) != 0)
    out["crossed_ahead"] = bool(len(flips) and (along[flips] > 0.0).any())
    window = (t >= e.tcpa_s - JUDGE_BEFORE_S) & (t <= e.tcpa_s + JUDGE_AFTER_S)
    onset = int(np.searchsorted(t, e.onset_s or 0.0))
    heading = np.unwrap(states[2])
    turn = np.degrees(heading - heading[onset])
    out["max_port_turn_deg"] = float(max(-turn[window].min(), 0.0)) if window.any() else 0.0
    speed = np.hypot(states[3], states[4])
    moved = (np.abs(turn) >= ACTION_TURN_DEG) | (np.abs(speed - speed[onset]) >= ACTION_SPEED_FRACTION * max(speed[onset], 0.2))
    acted = np.flatnonzero(moved & (t >= t[onset]))
    out["action_s"] = float(t[acted[0]]) if len(acted) else None
    way = window & (speed > JUDGE_MAKING_WAY_MPS)
    drift = np.degrees(np.abs(np.arctan2(states[4], states[3])))
    out["max_drift_deg"] = float(drift[way].max()) if way.any() else 0.0
    v = out["verdicts"]
    v["8"] = "kept" if out["max_drift_deg"] <= JUDGE_MAX_DRIFT_DEG + 1.0 else f"broken: drift {out['max_drift_deg']:.0f} deg"
    if e.rule == "14":
        v["14"] = "kept" if out["passing_side"] == "port" else "broken: passed starboard to starboard"
    if e.rule in ("15", "18"):
        v[e.rule] = "broken: crossed ahead of her" if out["crossed_ahead"] else "kept"
    if e.ferry_role == "stand-on":
        turned = out["max_port_turn_deg"]
        v["17"] = "kept" if turned <= JUDGE_MAX_PORT_TURN_DEG + 1.0 else f"broken: turned {turned:.0f} deg to port"
    return out


# --- duties kept across re-plans ---------------------------------------------------------------------

STAND_ON_KEEP_S = 60.0  # rule 17(a): a stand-on ferry keeps course and speed until this long before the CPA ...
KEEP_COURSE_DEG, KEEP_SPEED_FRACTION = 10.0, 0.75  # ... its heading within this, its surge at least this of it
KEEPS_WAY_MPS = 0.2  # ... when it is making way as the encounter begins, at the plan's start
VESSEL_ACTION_DEG, VESSEL_ACTION_FRACTION = 10.0, 0.25  # the other vessel acted: course or speed changed this much


@dataclass(frozen=True)
class Duty:
    """The ferry's duty in one encounter as it was chosen, kept across re-plans until the other
    vessel's behaviour changes it (`review_duty`): the encounter's type, the ferry's role and the rule
    ("17b": a stand-on ferry acting because the give-way vessel does not), the ferry's heading and
    surge when chosen (rule 17's port-turn floor; 17(a)'s course and speed, kept until
    `keep_until_unix`, 0: none), and the vessel's course and speed then."""

    vessel_id: str
    type: str
    ferry_role: str
    rule: str
    heading_rad: float
    surge_mps: float
    keep_until_unix: float
    vessel_course_rad: float
    vessel_speed_mps: float
    chosen_unix: float

    @classmethod
    def of(cls, e: Encounter, vessel, departure_unix: float, states: np.ndarray, h: float, keeps: bool = False) -> Duty:
        """The duty of encounter `e` along states (6, N+1) at nodes `h` apart from the departure;
        `keeps`: rule 17(a) may bind (a re-plan along the plan being flown)."""
        k = int(np.clip(round((e.onset_s or 0.0) / h), 0, states.shape[1] - 1))
        at = departure_unix + k * h
        # 17(a) binds a course and speed the ferry has: an encounter already on as a re-plan starts,
        # not one a plan meets later (its speed there is the plan's own choice)
        keep = keeps and e.ferry_role == "stand-on" and k == 0 and states[3, 0] >= KEEPS_WAY_MPS
        velocity = vessel.velocity(np.array([at]))[0]
        return cls(e.vessel_id, e.type, e.ferry_role, e.rule, float(states[2, k]), float(states[3, k]),
                   departure_unix + e.tcpa_s - STAND_ON_KEEP_S if keep else 0.0,
                   math.atan2(velocity[1], velocity[0]), float(np.hypot(*velocity)), at)  # fmt: skip

    def to_json(self) -> dict:
        return {"vessel_id": self.vessel_id, "type": self.type, "ferry_role": self.ferry_role, "rule": self.rule}


def review_duty(duty: Duty, vessel, t_unix: float, ferry_state: np.ndarray) -> tuple[Duty | None, str]:
    """The duty at a re-plan at `t_unix`, and why it changed ("" when kept): None when the vessel has
    altered course or speed since it was chosen (her behaviour changed the encounter: classify it
    again); rule 17(b) when a give-way vessel has not acted by STAND_ON_KEEP_S before the CPA."""
    velocity = vessel.velocity(np.array([t_unix]))[0]
    speed = float(np.hypot(*velocity))
    turned = abs(math.degrees(math.remainder(math.atan2(velocity[1], velocity[0]) - duty.vessel_course_rad, 2 * math.pi)))
    changed = abs(speed - duty.vessel_speed_mps) / max(duty.vessel_speed_mps, 0.2)
    if duty.vessel_speed_mps >= STATIONARY_MPS and (turned >= VESSEL_ACTION_DEG or changed >= VESSEL_ACTION_FRACTION):
        return None, (f"she altered course by {turned:.0f} deg and speed by {100 * changed:.0f} %: the encounter "
                      "is classified again")  # fmt: skip
    if duty.rule == "17" and duty.ferry_role == "stand-on" and t_unix > duty.chosen_unix:
        cpa_m, tcpa_s = _cpa(vessel.position(np.array([t_unix]))[0] - ferry_state[:2], velocity - _ned_velocity(ferry_state))
        if t_unix >= duty.keep_until_unix and 0.0 < tcpa_s <= STAND_ON_KEEP_S and cpa_m < ENCOUNTER_CPA_M:
            return replace(duty, rule="17b", keep_until_unix=0.0), (
                f"she has not given way (a CPA of {cpa_m:.1f} m in {tcpa_s:.0f} s): the ferry acts to avoid her, "
                "never turning to port (rule 17(b), (c))")  # fmt: skip
    return duty, ""


def _ned_velocity(state: np.ndarray) -> np.ndarray:
    return np.array(to_ned(state[3], state[4], state[2]))


def _cpa(rel: np.ndarray, rel_velocity: np.ndarray) -> tuple[float, float]:
    """(the distance at the closest point of approach [m], the time to it [s]) of a relative motion."""
    vv = float(rel_velocity @ rel_velocity)
    tcpa = -float(rel @ rel_velocity) / vv if vv > 1e-12 else 0.0
    return float(np.hypot(*(rel + rel_velocity * tcpa))), tcpa
