"""Rules of the road (issue 44, deliverable 1): the ferry's encounter with each vessel — type, duty,
rule — from relative bearing, course difference, CPA and TCPA, and rule 18's order from AIS."""

from __future__ import annotations

import json
import math
import sys

import numpy as np
import pytest
from pyais import encode_dict

from sim.traffic.colregs import classify_geometry, encounter, judge
from sim.traffic.vessels import TrafficVessel, parse_traffic

T0 = 1798761600.0


def _ferry(n: int = 121, speed: float = 1.0):
    """The ferry sailing north at `speed` from the origin, states (6, n) at 1 s."""
    t = np.arange(n, dtype=float)
    x = np.zeros((6, n))
    x[0], x[3] = speed * t, speed
    return t, x


def _boat(north: float, east: float, course_deg: float, speed: float, **extra) -> TrafficVessel:
    return TrafficVessel("boat", 8.0, 3.0, state=(T0, north, east, math.radians(course_deg), speed), **extra)


@pytest.mark.parametrize(
    "boat, kind, role, rule",
    [
        (_boat(120.0, 0.0, 180.0, 1.0), "head-on", "give-way", "14"),
        (_boat(60.0, 60.0, 270.0, 1.0), "crossing", "give-way", "15"),  # from starboard
        (_boat(60.0, -60.0, 90.0, 1.0), "crossing", "stand-on", "17"),  # from port
        (_boat(30.0, 0.0, 0.0, 0.3), "overtaking", "give-way", "13"),  # the ferry comes up from astern
        (_boat(-30.0, 0.0, 0.0, 1.6), "being overtaken", "stand-on", "17"),
    ],
)
def test_each_encounter_type_on_open_water(boat, kind, role, rule):
    t, x = _ferry()
    e = encounter(boat, t, T0, x)
    assert (e.type, e.ferry_role, e.rule) == (kind, role, rule), e
    assert e.cpa_m < 10.0 and e.onset_s is not None


def test_rule_18_the_ferry_gives_way_to_a_vessel_restricted_in_her_ability_to_manoeuvre():
    t, x = _ferry()
    e = encounter(_boat(60.0, -60.0, 90.0, 1.0, nav_status=3), t, T0, x)  # crossing from port
    assert (e.type, e.ferry_role, e.rule) == ("crossing", "give-way", "18")
    assert "restricted in her ability to manoeuvre" in e.reason
    sailing = encounter(_boat(60.0, -60.0, 90.0, 1.0, ship_type=36), t, T0, x)
    assert sailing.rule == "18" and "sailing" in sailing.reason
    # rule 13 binds the overtaker whatever her status: being overtaken, the ferry stands on
    e = encounter(_boat(-30.0, 0.0, 0.0, 1.6, nav_status=7), t, T0, x)
    assert (e.type, e.ferry_role) == ("being overtaken", "stand-on")


def test_no_encounter_for_a_distant_or_a_stationary_vessel():
    t, x = _ferry()
    far = encounter(_boat(0.0, 400.0, 0.0, 1.0), t, T0, x)
    assert far.type == "none" and "no CPA within 50 m" in far.reason
    still = encounter(_boat(60.0, 2.0, 0.0, 0.0), t, T0, x)
    assert still.type == "none" and "stationary" in still.reason


def test_the_thresholds_of_the_geometry():
    # head-on within 13 deg of the bow and of opposite courses; just outside it a crossing
    assert classify_geometry(12.0, 180.0, 0.0, 1.0, 1.0)[0] == "head-on"
    assert classify_geometry(14.0, 200.0, 350.0, 1.0, 1.0)[:2] == ("crossing", "give-way")
    # overtaking: the ferry more than 22.5 deg abaft the other's beam (112.5-247.5 from her bow)
    assert classify_geometry(0.0, 0.0, 113.0, 2.0, 1.0)[0] == "overtaking"
    assert classify_geometry(0.0, 0.0, 111.0, 2.0, 1.0)[0] != "overtaking"


def test_bad_ais_codes_are_kept_as_unknown_with_a_note():
    doc = {"format": "dock-traffic/1", "vessels": [
        {"id": "a", "length_m": 8, "beam_m": 3, "state": {"t_unix": T0, "north": 0, "east": 0, "course_deg": 0,
         "speed_mps": 1}, "nav_status": 42, "ship_type": "fishing"}]}  # fmt: skip
    traffic = parse_traffic(doc, "t.json")
    (v,) = traffic.vessels
    assert v.nav_status is None and v.ship_type is None
    assert any("nav_status 42" in n for n in traffic.notes) and any("ship_type 'fishing'" in n for n in traffic.notes)


def test_ais_status_and_a_contradictory_heading():
    from planner_service.maps import PIREN_ORIGIN
    from sim.traffic.ais import read_ais_text, tag_block

    pos = encode_dict({"type": 1, "mmsi": 257000009, "lat": 63.436, "lon": 10.395, "speed": 3.0, "course": 90.0,
                       "heading": 270, "status": 7, "accuracy": True}, talker_id="AI", sentence_type="VDM")[0]  # fmt: skip
    traffic = read_ais_text(tag_block(T0) + pos, "s.nmea", PIREN_ORIGIN)
    (v,) = traffic.vessels
    assert v.nav_status == 7 and math.degrees(v.state[3]) == pytest.approx(90.0)
    assert any("heading 270 deg and course 90 deg contradict" in n for n in traffic.notes)


def test_the_encounter_is_shown_recorded_and_published(run_cli, tmp_path):
    """The bundled crossing boat comes from the ferry's port side: the ferry stands on (rule 17)."""
    plan = tmp_path / "s3-boat.traj.json"
    code, out, err = run_cli("plan", "--scenario", "s3-crossing-boat", "-o", plan, "--json")
    assert code == 0, err
    (rec,) = json.loads(plan.read_text())["traffic"]["encounters"]
    assert (rec["type"], rec["ferry_role"], rec["rule"]) == ("crossing", "stand-on", "17")
    from planner_service import SCENARIOS_DIR

    code, out, err = run_cli("traffic", "info", SCENARIOS_DIR / "s3-crossing-boat.traffic.json", "--plan", plan, "--json")
    assert code == 0, err
    assert json.loads(out)["vessels"][0]["encounter"]["ferry_role"] == "stand-on"
    log = tmp_path / "boat.mcap"
    code, out, err = run_cli("simulate", plan, "-o", log, "--extra-time", "0")
    assert code == 0, err
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(log, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        got = [json.loads(d.data) for _, _, _, d in reader.iter_decoded_messages(topics=["/guidance/encounter"])]
    assert got and got[0]["type"] == "crossing"


def test_the_stand_on_ferry_does_not_swing_to_port_nor_crab_past_the_crossing_boat():
    """Issue 44's measured case: the traffic-aware S3 plan swung its heading ~100 deg to port (-90 ->
    -189 deg) in the 40 s before the crossing boat passed. With the encounter's rules in the OCP the
    stand-on ferry turns at most 10 deg to port, keeps its heading within 30 deg of its course while
    making way, and still keeps the safety radius."""
    from dock.pipeline import plan_scenario
    from planner_service import SCENARIOS_DIR
    from planner_service.constraints import DRIFT_FREE_MPS, MAX_DRIFT_DEG, MAX_PORT_TURN_DEG

    planned = plan_scenario(SCENARIOS_DIR / "s3-crossing-boat.toml")
    r = planned.result
    assert r.ok, r.reason
    x, t = r.x, r.t - r.t[0]
    (e,) = encounter_list = [encounter(v, t, r.traffic.departure_unix, x) for v in r.traffic.traffic.vessels]
    assert (e.type, e.ferry_role) == ("crossing", "stand-on"), encounter_list
    window = (t >= e.tcpa_s - 40.0) & (t <= e.tcpa_s + 10.0)
    heading = np.degrees(np.unwrap(x[2]))
    onset = heading[int(round(e.onset_s / (t[1] - t[0])))]
    assert heading[window].min() >= onset - MAX_PORT_TURN_DEG - 1.0
    making_way = window & (np.hypot(x[3], x[4]) > DRIFT_FREE_MPS + 0.01)
    drift = np.degrees(np.abs(np.arctan2(x[4], x[3])))
    assert (drift[making_way] <= MAX_DRIFT_DEG + 1.0).all()
    assert r.summary()["min_vessel_distance_m"] >= 5.0 - 0.05


def _open_sea():
    from planner_service.maps import PIREN_ORIGIN, HarbourMap, make_polygon

    a = 10.0
    buoys = [make_polygon(pid, "land", [[n - a, e - a], [n - a, e + a], [n + a, e + a], [n + a, e - a]], "test")
             for pid, n, e in (("sw", -1500.0, -1500.0), ("ne", 1500.0, 2500.0))]  # fmt: skip
    return HarbourMap("open-water", "piren", PIREN_ORIGIN, tuple(buoys))


def _open_water_plan(boat: TrafficVessel | None, rules: bool = True):
    """200 m north on open water (at rest at both ends), with the boat."""
    from planner_service.avoidance import TrafficPlan
    from planner_service.planner import Conditions, PlanOptions, plan
    from sim.traffic.vessels import Traffic
    from sim.vessel import load_vessel

    start, goal = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0]), np.array([200.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    tp = TrafficPlan(Traffic((boat,)), T0) if boat is not None else None
    return plan(
        load_vessel(),
        _open_sea(),
        start,
        goal,
        PlanOptions(docking=False, rules_of_the_road=rules),
        conditions=Conditions(traffic=tp),
    )


def _side_and_astern(boat, r):
    """(the boat's bearing from the ferry's bow at the CPA [deg], where along her track the ferry
    crossed it [m], None if it did not)."""
    t, x = r.t - r.t[0], r.x
    pos = boat.position(T0 + t)
    k = int(np.argmin(np.hypot(*(pos - x[:2].T).T)))
    bearing = math.degrees(math.atan2(pos[k, 1] - x[1, k], pos[k, 0] - x[0, k]) - x[2, k]) % 360.0
    c, s = math.cos(boat.state[3]), math.sin(boat.state[3])
    rel = x[:2].T - pos
    along, cross = rel @ np.array([c, s]), rel @ np.array([-s, c])
    flips = np.flatnonzero(np.diff(np.sign(cross)))
    return bearing, (float(along[flips[0]]) if len(flips) else None)


@pytest.mark.slow
def test_open_water_head_on_passes_port_to_port_and_a_crossing_from_starboard_astern():
    blind = _open_water_plan(None)
    t, x = blind.t - blind.t[0], blind.x
    mid = len(t) // 2
    # head-on: a boat on the blind plan's own track, coming the other way, meeting it halfway
    speed = 0.8
    head_on = TrafficVessel(
        "oncoming", 8.0, 3.0, state=(T0, x[0, mid] + speed * t[mid], x[1, mid] + 0.5, math.pi, speed)
    )
    r = _open_water_plan(head_on)
    assert r.ok, r.reason
    e = encounter(head_on, r.t - r.t[0], T0, r.x)
    assert (e.type, e.rule) == ("head-on", "14")
    bearing, _ = _side_and_astern(head_on, r)
    assert 180.0 < bearing < 360.0, bearing  # she passes on the ferry's port side
    # crossing from starboard: she would pass the blind plan's midpoint at its time, from the east
    crossing = TrafficVessel(
        "from-starboard", 8.0, 3.0, state=(T0, x[0, mid], x[1, mid] + speed * t[mid], -math.pi / 2, speed)
    )
    r = _open_water_plan(crossing)
    assert r.ok, r.reason
    e = encounter(crossing, r.t - r.t[0], T0, r.x)
    assert (e.type, e.ferry_role, e.rule) == ("crossing", "give-way", "15")
    _, along = _side_and_astern(crossing, r)
    assert along is not None and along < 0.0, along  # the ferry crosses her track astern of her
    assert r.summary()["min_vessel_distance_m"] >= 5.0 - 0.05


@pytest.mark.slow
def test_the_crossing_boat_restricted_in_her_ability_to_manoeuvre_is_given_way_and_passed_astern(harbour):
    import dataclasses

    from planner_service import SCENARIOS_DIR
    from planner_service.avoidance import TrafficPlan
    from planner_service.planner import Conditions, PlanOptions, plan
    from planner_service.scenarios import load_scenario
    from sim.traffic.vessels import load_traffic
    from sim.vessel import load_vessel

    sc = load_scenario(SCENARIOS_DIR / "s3.toml")
    base = load_traffic(SCENARIOS_DIR / "s3-crossing-boat.traffic.json", harbour.origin)
    boat = dataclasses.replace(base.vessels[0], nav_status=3)
    tp = TrafficPlan(dataclasses.replace(base, vessels=(boat,)), T0)
    r = plan(
        load_vessel(),
        harbour,
        sc.start,
        sc.goal,
        PlanOptions(max_time_s=sc.max_time_s),
        conditions=Conditions(traffic=tp),
    )
    assert r.ok, r.reason
    e = encounter(boat, r.t - r.t[0], T0, r.x)
    assert (e.ferry_role, e.rule) == ("give-way", "18") and "restricted" in e.reason
    _, along = _side_and_astern(boat, r)
    assert along is not None and along < 0.0  # across her track astern of her
    assert any("keeps out of her way, passing astern" in n for n in r.notes)


@pytest.mark.slow
def test_two_boats_at_once_a_head_on_and_a_crossing_from_starboard_both_rules_kept():
    from planner_service.avoidance import TrafficPlan
    from planner_service.planner import Conditions, PlanOptions, plan
    from sim.traffic.vessels import Traffic
    from sim.vessel import load_vessel

    blind = _open_water_plan(None)
    t, x = blind.t - blind.t[0], blind.x
    mid, speed = len(t) // 2, 0.8
    head_on = TrafficVessel(
        "oncoming", 8.0, 3.0, state=(T0, x[0, mid] + speed * t[mid], x[1, mid] + 0.5, math.pi, speed)
    )
    crossing = TrafficVessel("from-starboard", 8.0, 3.0,
                             state=(T0, x[0, mid] + 30.0, x[1, mid] + speed * (t[mid] + 30.0), -math.pi / 2, speed))  # fmt: skip
    start, goal = np.zeros(6), np.array([200.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    r = plan(
        load_vessel(),
        _open_sea(),
        start,
        goal,
        PlanOptions(docking=False),
        conditions=Conditions(traffic=TrafficPlan(Traffic((head_on, crossing)), T0)),
    )
    assert r.ok, r.reason
    assert r.summary()["min_vessel_distance_m"] >= 5.0 - 0.05
    assert encounter(head_on, r.t - r.t[0], T0, r.x).rule == "14"
    assert 180.0 < _side_and_astern(head_on, r)[0] < 360.0  # port to port
    assert encounter(crossing, r.t - r.t[0], T0, r.x).rule == "15"
    along = _side_and_astern(crossing, r)[1]
    assert along is not None and along < 0.0  # astern of her


@pytest.mark.slow
def test_the_encounter_is_judged_from_the_motion_in_the_plan_and_in_the_log(run_cli, tmp_path):
    """Without the rules, the S3 crossing-boat plan backs away from the boat (its heading 170 deg off
    its course): rule 8 broken; with them, every rule it owes kept — in traffic info and in analyze."""
    from planner_service import SCENARIOS_DIR

    traffic = SCENARIOS_DIR / "s3-crossing-boat.traffic.json"
    judged = {}
    for rules in (True, False):
        plan = tmp_path / f"plan-{rules}.traj.json"
        from planner_service.planner import PlanOptions
        from planner_service.trajectory import write_trajectory

        code, out, err = run_cli("plan", "--scenario", "s3-crossing-boat", "-o", plan)
        assert code == 0, err
        if not rules:  # the same plan with the rules off, in process
            from planner_service.cli import load_traffic_plan
            from planner_service.maps import load_map
            from planner_service.messages import plan_trajectory
            from planner_service.planner import Conditions
            from planner_service.scenarios import load_scenario
            from sim.vessel import load_vessel

            sc = load_scenario(SCENARIOS_DIR / "s3-crossing-boat.toml")
            harbour = load_map(sc.map_path)
            tp = load_traffic_plan(None, sc, harbour, 0.0, 5.0)
            traj, result = plan_trajectory(
                load_vessel(),
                harbour,
                sc.start,
                sc.goal,
                PlanOptions(max_time_s=sc.max_time_s, rules_of_the_road=False),
                departure_unix=tp.departure_unix,
                conditions=Conditions(traffic=tp),
            )
            write_trajectory(traj, plan)
        code, out, err = run_cli("traffic", "info", traffic, "--plan", plan, "--json")
        assert code == 0, err
        judged[rules] = json.loads(out)["vessels"][0]["encounter"]
        from planner_service.trajectory import read_trajectory

        verification = read_trajectory(plan).message.verification  # judged in the file too
        (inside,) = verification.encounters
        assert dict(inside.verdicts).keys() == judged[rules]["verdicts"].keys()
        relaxed = [v.detail for v in verification.violations if v.kind == "rule"]
        assert verification.safe and bool(relaxed) == (not rules), relaxed
    assert judged[True]["verdicts"] == {"8": "kept", "17": "kept"}
    assert judged[False]["verdicts"]["8"].startswith("broken: drift")
    assert any("rule 8 relaxed for vessel" in d for d in relaxed)
    log = tmp_path / "boat.mcap"
    code, out, err = run_cli("simulate", tmp_path / "plan-True.traj.json", "-o", log, "--traffic",
                             SCENARIOS_DIR / "s3-crossing-boat.truth.json")  # fmt: skip
    assert code == 0, err
    code, out, err = run_cli("analyze", log, "--db", tmp_path / "a.duckdb", "--json")
    (flown,) = json.loads(out)["encounters"]
    assert (flown["type"], flown["ferry_role"]) == ("crossing", "stand-on")
    assert flown["verdicts"]["17"] == "kept" and flown["passing_side"] in ("port", "starboard")
    broken = sum(v != "kept" for v in flown["verdicts"].values())
    assert json.loads(out)["metrics"]["rules_broken"] == broken  # the metric sweeps and the study carry


@pytest.mark.slow
def test_where_the_rules_cannot_be_met_the_plan_names_the_rule_it_relaxed(monkeypatch):
    """A head-on boat in a canal whose starboard side is a quay wall: passing port to port would take
    the ferry into the wall, so the rule-aware OCP is infeasible; the plan keeps the safety radius,
    passes starboard to starboard, says so in a note and names rule 14 in its verification (exit 0)."""
    from planner_service.maps import HarbourMap, make_polygon

    blind = _open_water_plan(None)
    t, x = blind.t - blind.t[0], blind.x
    mid, speed = len(t) // 2, 0.8
    head_on = TrafficVessel(
        "oncoming", 8.0, 3.0, state=(T0, x[0, mid] + speed * t[mid], x[1, mid] + 0.5, math.pi, speed)
    )
    sea = _open_sea()
    wall = make_polygon("wall", "land", [[-60.0, 11.0], [-60.0, 40.0], [260.0, 40.0], [260.0, 11.0]], "test")
    monkeypatch.setattr(sys.modules[__name__], "_open_sea",
                        lambda: HarbourMap(sea.name, sea.frame, sea.origin, sea.polygons + (wall,)))  # fmt: skip
    r = _open_water_plan(head_on)
    assert r.ok and r.verification.safe, r.reason
    assert r.notes[0].startswith("the rules of the road relaxed: with them no plan"), r.notes
    relaxed = [v.detail for v in r.verification.violations if v.kind == "rule"]
    assert relaxed == ["rule 14 relaxed for vessel oncoming (head-on): broken: passed starboard to starboard"]
    assert r.summary()["min_vessel_distance_m"] >= 5.0 - 0.05
    assert 0.0 < _side_and_astern(head_on, r)[0] < 180.0  # she passed on the ferry's starboard side


def _fly_among(boat_plan: TrafficVessel, truth: TrafficVessel, period_s: float, tmp_path):
    """The rule-aware open-water plan around `boat_plan` (her prediction), flown re-planning every
    `period_s` among her true motion `truth` (AIS received); the log and its /guidance/encounter."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from dock.closed_loop import fly_with_replanning
    from dock.pipeline import FlightOptions
    from planner_service import PIREN_ORIGIN
    from planner_service.planner import PlanOptions
    from sim.logwriter import write_mcap
    from sim.loop import SimConfig
    from sim.traffic.vessels import Traffic
    from sim.traffic.world import TrafficWorld
    from sim.vessel import load_vessel

    r = _open_water_plan(boat_plan)
    assert r.ok, r.reason
    world = TrafficWorld.build(Traffic((truth,)), T0, float(r.t[-1]) + 200.0, PIREN_ORIGIN, seed=0)
    options = PlanOptions(docking=False, max_time_s=float(r.t[-1]) + 60.0)
    log = fly_with_replanning(load_vessel(), _open_sea(), r.t, r.x, r.u, options, SimConfig(seed=0),
                              FlightOptions(replan_every=period_s), traffic=world)  # fmt: skip
    log.traffic = world
    write_mcap(tmp_path / "run.mcap", log, {"dock": {"test": "duties"}})
    with open(tmp_path / "run.mcap", "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        logged = [json.loads(d.data) for _, _, _, d in reader.iter_decoded_messages(topics=["/guidance/encounter"])]
    return log, logged


def _crossing_from_port():
    blind = _open_water_plan(None)
    t, x = blind.t - blind.t[0], blind.x
    mid, speed = len(t) // 2, 0.8  # she would pass the blind plan's midpoint at its time, from the west
    return TrafficVessel("crosser", 8.0, 3.0, state=(T0, x[0, mid], x[1, mid] - speed * t[mid], math.pi / 2, speed))


@pytest.mark.slow
def test_re_planning_keeps_the_stand_on_duty_until_the_give_way_boat_fails_to_act(tmp_path):
    """Re-planning at 1 Hz keeps rule 17 for a boat crossing from port (the ferry stands on); she
    holds her course, so 60 s before the CPA the duty becomes rule 17(b): the ferry acts, never
    turning to port, and keeps the safety radius. The log says when and why."""
    from sim.traffic.clearance import hull_distances
    from sim.vessel import hull_outline, load_vessel

    boat = _crossing_from_port()
    log, logged = _fly_among(boat, boat, 1.0, tmp_path)
    assert all(rec.status == "ok" for rec in log.replans[:5]), [rec.status for rec in log.replans[:5]]
    changes = [(e["rule"], e["change"]) for e in log.encounters]
    assert changes[0] == ("17", "chosen") and ("17b" in dict(changes)), changes
    assert len(changes) == 2, changes  # kept in every other re-plan: no flip-flopping
    assert dict(changes)["17b"].startswith("she has not given way")
    assert logged == log.encounters  # on /guidance/encounter, each at its time
    verdict = judge(boat, encounter(boat, log.t, T0, log.state), log.t, T0, log.state)
    assert verdict["verdicts"].get("17") == "kept" and verdict["max_port_turn_deg"] <= 10.0 + 1.0, verdict
    distance = hull_distances(hull_outline(load_vessel()), log.state[:3], T0 + log.t, [boat])
    assert distance.min() >= 5.0 - 0.5, distance.min()


@pytest.mark.slow
def test_a_boat_that_alters_course_is_classified_again_and_the_log_says_why(tmp_path):
    """The same boat gives way: 60 s in she turns 60 deg to starboard. The re-plan after her turn drops
    the kept duty ("she altered course ..."), classifies the encounter again, and the ferry is never
    told to act under rule 17(b)."""
    planned = _crossing_from_port()
    n0, e0 = planned.position(np.array([T0]))[0]
    turn_at, speed, course = 60.0, 0.8, math.radians(150.0)
    n1, e1 = n0, e0 + speed * turn_at
    end = 600.0
    track = [[T0, n0, e0], [T0 + turn_at, n1, e1],
             [T0 + end, n1 + speed * (end - turn_at) * math.cos(course), e1 + speed * (end - turn_at) * math.sin(course)]]  # fmt: skip
    truth = TrafficVessel("crosser", 8.0, 3.0, track=np.array(track))
    log, logged = _fly_among(planned, truth, 2.0, tmp_path)
    changes = [(e["t_s"], e["rule"], e["change"]) for e in log.encounters]
    altered = [c for c in changes if c[2].startswith("she altered course")]
    assert altered and turn_at <= altered[0][0] <= turn_at + 20.0, changes  # AIS reports every 10 s underway
    assert not any(rule == "17b" for _, rule, _ in changes), changes
    assert logged == log.encounters


@pytest.mark.slow
def test_a_re_plan_underway_keeps_course_and_speed_until_the_give_way_boat_can_no_longer_act():
    """Rule 17(a) in a re-plan: the ferry making way (the loop's warm start, the plan being flown),
    a boat crossing from port 120 s ahead. Until 60 s before the CPA the ferry keeps its heading within
    10 deg and its surge at least 75 % of what it had; then it may act (and keeps the safety radius)."""
    from planner_service.avoidance import TrafficPlan
    from planner_service.planner import Conditions, PlanOptions, plan
    from sim.traffic.colregs import KEEP_COURSE_DEG, KEEP_SPEED_FRACTION, STAND_ON_KEEP_S
    from sim.traffic.vessels import Traffic
    from sim.vessel import load_vessel

    blind = _open_water_plan(None)
    t, x = blind.t - blind.t[0], blind.x
    m = int(np.searchsorted(t, 100.0))  # underway, halfway to its top speed
    q = int(np.searchsorted(t, t[m] + 120.0))  # where she would cross the ferry's track
    speed = 0.8
    departure = T0 + t[m]
    boat = TrafficVessel("crosser", 8.0, 3.0, state=(departure, x[0, q], x[1, q] - speed * (t[q] - t[m]), math.pi / 2, speed))
    r = plan(load_vessel(), _open_sea(), x[:, m], x[:, -1], PlanOptions(docking=False, max_time_s=float(t[-1] - t[m]) + 60.0),
             Conditions(traffic=TrafficPlan(Traffic((boat,)), departure)), warm_start=(x[:, m:], blind.u[:, m:]))  # fmt: skip
    assert r.ok, r.reason
    duty = r.duties["crosser"]
    assert (duty.ferry_role, duty.rule) == ("stand-on", "17") and duty.keep_until_unix > departure, duty
    kept = (r.t - r.t[0]) <= duty.keep_until_unix - departure
    assert kept.sum() >= 10 and 20.0 <= duty.keep_until_unix - departure <= 120.0 + 30.0 - STAND_ON_KEEP_S
    turn = np.degrees(np.abs(r.x[2, kept] - x[2, m]))
    assert turn.max() <= KEEP_COURSE_DEG + 0.3, turn.max()  # 11 deg without rule 17(a)
    assert r.x[3, kept].min() >= KEEP_SPEED_FRACTION * x[3, m] - 0.02
    assert r.summary()["min_vessel_distance_m"] >= 5.0 - 0.05
