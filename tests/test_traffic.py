"""Other vessels (issue 34): traffic files and AIS logs, plans around vessels, the vessel metrics.

The AIS sentences are NMEA 0183 as receivers log them; the two-part type 5 (EVER DIADEM) and the
type 1 from San Francisco Bay are public sample sentences (gpsd's AIVDM documentation and pyais's
tests carry them); the Trondheim position reports are encoded here with pyais at exact positions.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from pyais import encode_dict

from planner_service import PIREN_ORIGIN, SCENARIOS_DIR
from planner_service.avoidance import VESSEL_SLOTS, TrafficPlan
from sim.defaults import SAFETY_RADIUS_M
from sim.errors import InputError
from sim.traffic.ais import NO_TIME, nmea_checksum, read_ais_text, tag_block
from sim.traffic.clearance import hull_distances, traffic_metrics
from sim.traffic.vessels import Traffic, TrafficVessel, parse_traffic
from sim.vessel import hull_outline, load_vessel

T0 = 1798761600.0
EVER_DIADEM = [  # a real two-part type 5: mmsi 351759000, 225 + 70 m long, 1 + 31 m wide
    "!AIVDM,2,1,1,A,55?MbV02;H;s<HtKR20EHE:0@T4@Dn2222222216L961O5Gf0NSQEp6ClRp8,0*1C",
    "!AIVDM,2,2,1,A,88888888880,2*25",
]
SF_TYPE1 = "!AIVDM,1,1,,B,15M67FC000G?ufbE`FepT@3n00Sa,0*5C"  # a real type 1, mmsi 366053209


def _wgs84_ned(lat: float, lon: float, lat0: float, lon0: float) -> tuple[float, float]:
    """North, east [m] of a nearby point by the ellipsoid's radii of curvature at the origin."""
    a, e2 = 6378137.0, 6.69437999014e-3
    s2 = math.sin(math.radians(lat0)) ** 2
    meridian = a * (1 - e2) / (1 - e2 * s2) ** 1.5
    normal = a / math.sqrt(1 - e2 * s2)
    return (
        math.radians(lat - lat0) * meridian,
        math.radians(lon - lon0) * normal * math.cos(math.radians(lat0)),
    )


def _line(t: float, sentence: str) -> str:
    return tag_block(t) + sentence


def test_nmea_decoding_real_sentences_to_the_piren_frame():
    lat, lon = 63.4360, 10.3950  # whole 1/10000 minutes: AIS carries them exactly
    pos = encode_dict(
        {"type": 1, "mmsi": 351759000, "lat": lat, "lon": lon, "speed": 2.0, "course": 90.0, "heading": 90,
         "accuracy": True},
        talker_id="AI", sentence_type="VDM",
    )[0]  # fmt: skip
    bad = SF_TYPE1[:-2] + "00"
    lines = [
        _line(T0 - 5, EVER_DIADEM[0]),
        _line(T0 - 5, EVER_DIADEM[1]),
        _line(T0, pos),
        _line(T0, bad),  # bad checksum
        _line(T0, pos[:20]),  # truncated
        "\\c:1798761600*00\\" + pos,  # bad tag block checksum
        pos,  # no tag block, nothing before it gives a time: no receive time
    ]
    traffic = read_ais_text("\n".join(lines), "sample.nmea", PIREN_ORIGIN)
    assert traffic.skipped == 4 and traffic.sentences == 7
    assert traffic.skipped_reasons == {
        "bad checksum": 1, "malformed sentence": 1, "bad tag block checksum": 1, NO_TIME: 1,
    }  # fmt: skip
    (v,) = traffic.vessels
    assert (v.id, v.mmsi, v.length_m, v.beam_m, v.ais_class) == ("351759000", 351759000, 295.0, 32.0, "A")
    n, e = _wgs84_ned(lat, lon, *PIREN_ORIGIN)
    # the antenna is 225 m from the bow and 70 from the stern, 1 from port and 31 from starboard: the
    # centre lies (225 - 70) / 2 = 77.5 m ahead (east, heading 90) and (31 - 1) / 2 = 15 m to starboard (south)
    t0, north, east, course, speed = v.state
    assert t0 == T0
    assert north == pytest.approx(n - 15.0, abs=0.05)
    assert east == pytest.approx(e + 77.5, abs=0.05)
    assert math.degrees(course) == pytest.approx(90.0)
    assert speed == pytest.approx(2.0 * 1852 / 3600)


def test_tag_block_checksum_and_stale_tracks():
    assert nmea_checksum("c:1798761600") == tag_block(T0)[-3:-1]
    old = encode_dict({"type": 18, "mmsi": 257000001, "lat": 63.436, "lon": 10.395, "speed": 1.0, "course": 0.0},
                      talker_id="AI", sentence_type="VDM")[0]  # fmt: skip
    new = encode_dict({"type": 1, "mmsi": 257000002, "lat": 63.437, "lon": 10.396, "speed": 1.0, "course": 0.0},
                      talker_id="AI", sentence_type="VDM")[0]  # fmt: skip
    text = "\n".join([_line(T0 - 400, old), _line(T0, new)])
    traffic = read_ais_text(text, "log.nmea", PIREN_ORIGIN)
    assert [v.id for v in traffic.vessels] == ["257000002"]
    assert any("257000001" in n and "stale" in n for n in traffic.notes)
    assert any("no static data" in n for n in traffic.notes)
    earlier = read_ais_text(text, "log.nmea", PIREN_ORIGIN, at_unix=T0 - 300)
    assert [(v.id, v.ais_class) for v in earlier.vessels] == [("257000001", "B")]


@pytest.mark.parametrize(
    "vessel, message",
    [
        ({"length_m": 1000.0, "beam_m": 3.0, "track": [[T0, 0, 0]]}, "'boat': length_m = 1000 is unphysical"),
        (
            {"length_m": 8.0, "beam_m": 3.0, "track": [[T0, 0, 0], [T0 + 1, 100, 0]]},
            "'boat': track moves at 100.0 m/s",
        ),
        ({"length_m": 8.0, "beam_m": 3.0, "track": [[T0, 0, 0], [T0 - 1, 1, 0]]}, "'boat': track time"),
        (
            {
                "length_m": 8.0,
                "beam_m": 3.0,
                "state": {"t_unix": T0, "north": 0, "east": 0, "course_deg": 0, "speed_mps": 40.0},
            },
            "'boat'.state: speed_mps = 40 is unphysical",
        ),  # fmt: skip
    ],
)
def test_bad_traffic_file_exits_2_naming_the_vessel(tmp_path, run_cli, vessel, message):
    path = tmp_path / "bad.traffic.json"
    path.write_text(json.dumps({"format": "dock-traffic/1", "vessels": [{"id": "boat", **vessel}]}))
    code, _, err = run_cli("plan", "--scenario", "s3", "--traffic", path, "-o", tmp_path / "x.traj.json")
    assert code == 2, err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "x.traj.json").exists()


def test_crossing_vessel_kept_at_the_safety_radius_and_no_vessels_is_the_old_plan(scenarios, harbour):
    from planner_service.planner import Conditions, PlanOptions, plan

    sc, params = scenarios["s3"], load_vessel()
    opts = PlanOptions(max_time_s=sc.max_time_s)
    before = plan(params, harbour, sc.start, sc.goal, opts)
    empty = plan(
        params, harbour, sc.start, sc.goal, opts, conditions=Conditions(traffic=TrafficPlan(Traffic(()), T0))
    )
    np.testing.assert_array_equal(before.x, empty.x)
    np.testing.assert_array_equal(before.u, empty.u)
    # a boat crossing the straight route where the plan passes at t = 80 s, at 0.8 m/s
    k = 40
    crossing = TrafficVessel("crosser", 8.0, 3.0, state=(T0, before.x[0, k] - 64.0, before.x[1, k], 0.0, 0.8))
    hull = hull_outline(params)
    t_unix = T0 + before.t
    assert (
        hull_distances(hull, before.x[:3], t_unix, [crossing]).min() < SAFETY_RADIUS_M
    )  # the old plan hits it
    around = plan(
        params,
        harbour,
        sc.start,
        sc.goal,
        opts,
        conditions=Conditions(traffic=TrafficPlan(Traffic((crossing,)), T0)),
    )
    assert around.ok, around.reason
    assert around.verification.min_vessel_distance_m >= SAFETY_RADIUS_M
    assert around.summary()["min_vessel_distance_m"] >= SAFETY_RADIUS_M
    fine_t = np.arange(0.0, around.t[-1], 0.5)
    fine = np.stack([np.interp(fine_t, around.t, around.x[i]) for i in range(3)])
    assert hull_distances(hull, fine, T0 + fine_t, [crossing]).min() >= SAFETY_RADIUS_M - 0.1


def test_more_vessels_than_slots_keeps_the_nearest():
    from planner_service.avoidance import slot_vessels

    vessels = tuple(
        TrafficVessel(f"v{i}", 5.0, 2.0, state=(T0, 100.0 + 10 * i, 0.0, 0.0, 0.0))
        for i in range(VESSEL_SLOTS + 2)
    )
    notes: list[str] = []
    kept = slot_vessels(TrafficPlan(Traffic(vessels[::-1]), T0), np.zeros(2), notes)
    assert sorted(v.id for v in kept) == sorted(f"v{i}" for i in range(VESSEL_SLOTS))
    assert f"v{VESSEL_SLOTS}" in notes[0] and f"v{VESSEL_SLOTS + 1}" in notes[0]


def test_min_distance_metric_equals_the_closed_form():
    """The ferry sails north at 0.1 m/s towards a moored boat ahead on the same heading: the hulls'
    facing edges are flat, so the gap is 20 - 0.1 t - 4 - L/2 (L the ferry's length)."""
    params = load_vessel()
    hull = hull_outline(params)
    t = np.arange(0.0, 100.0 + 1e-9, 0.1)
    poses = np.stack([0.1 * t, np.zeros_like(t), np.zeros_like(t)])
    boat = TrafficVessel("moored", 8.0, 3.0, state=(T0, 20.0, 0.0, 0.0, 0.0))
    d = hull_distances(hull, poses, T0 + t, [boat])
    gap = 20.0 - 0.1 * t - 4.0 - params.length_m / 2.0
    np.testing.assert_allclose(d[0], gap, atol=1e-9)
    m = traffic_metrics(d, t, 5.0)
    assert m["min_vessel_distance_m"] == pytest.approx(gap[-1])
    # gap < 5 m once 0.1 t > 11 - L/2
    inside = t > (11.0 - params.length_m / 2.0) / 0.1 + 1e-9
    assert m["safety_domain_time_s"] == pytest.approx(0.1 * inside[:-1].sum(), abs=1e-9)
    assert m["vessel_contacts"] == 0
    closer = TrafficVessel("closer", 8.0, 3.0, state=(T0, 10.0, 0.0, 0.0, 0.0))
    assert traffic_metrics(hull_distances(hull, poses, T0 + t, [closer]), t, 5.0)["vessel_contacts"] == 1


def test_bundled_traffic_scenarios_read():
    for name in ("crossing", "stopping", "overtaking"):
        from planner_service.scenarios import load_scenario

        sc = load_scenario(SCENARIOS_DIR / f"s3-{name}-boat.toml")
        for path in (sc.traffic_path, sc.true_traffic_path):
            doc = json.loads(path.read_text())
            assert parse_traffic(doc, str(path)).vessels
    with pytest.raises(InputError, match="not a dock-traffic/1 file"):
        parse_traffic({"vessels": []}, "x.json")


@pytest.mark.slow
def test_a_boat_that_stops_in_the_path_is_avoided_by_replanning_at_1_s(run_cli, tmp_path):
    """The plan predicts the workboat crossing; it stops in the ferry's path instead. Flown as
    planned, the ferry enters its safety domain; re-planning every second from the received AIS
    reports goes round it (fixed seed)."""
    plan = tmp_path / "stop.traj.json"
    code, out, err = run_cli("plan", "--scenario", "s3-stopping-boat", "-o", plan, "--json")
    assert code == 0, err
    assert json.loads(out)["min_vessel_distance_m"] >= SAFETY_RADIUS_M  # safe against the prediction
    truth = SCENARIOS_DIR / "s3-stopping-boat.truth.json"
    runs = {}
    for name, extra in (("static", ()), ("replanned", ("--replan-every", "1"))):
        code, out, err = run_cli("simulate", plan, "-o", tmp_path / f"{name}.mcap", "--traffic", truth,
                                 "--seed", "3", "--json", *extra)  # fmt: skip
        assert code == 0, err
        runs[name] = json.loads(out)
    assert runs["static"]["safety_domain_time_s"] > 5.0 and runs["static"]["min_vessel_distance_m"] < 1.0
    assert runs["replanned"]["safety_domain_time_s"] == 0.0, runs["replanned"]
    assert runs["replanned"]["vessel_contacts"] == 0 and runs["replanned"]["contacts"] == 0
    assert runs["replanned"]["min_vessel_distance_m"] >= SAFETY_RADIUS_M
    # the log carries the truth, the receiver's vessels and the raw NMEA (docs/design.md §9), readable by mcap
    from mcap.reader import make_reader

    with open(tmp_path / "replanned.mcap", "rb") as fh:
        summary = make_reader(fh).get_summary()
    topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    assert topics["/sim/traffic"] == topics["/perception/vessels"] == "dock_msgs/msg/VesselArray"
    assert topics["/sensors/ais/nmea"] == "nmea_msgs/msg/Sentence"


def test_traffic_info_on_the_bundled_ais_sample(run_cli):
    code, out, err = run_cli(
        "traffic", "info", "s3-crossing-boat.nmea", "--depart", "2027-01-01T00:00:00Z", "--json"
    )
    assert code == 0, err
    info = json.loads(out)
    assert info["source"] == "ais" and info["at_unix"] == T0
    assert sorted(v["id"] for v in info["vessels"]) == ["257123450", "257123460"]
    assert info["skipped_sentences"] == 2 and info["skipped_reasons"] == {
        "bad checksum": 1,
        "malformed sentence": 1,
    }
    assert any("257123461" in n and "stale" in n for n in info["notes"])
    moored = next(v for v in info["vessels"] if v["id"] == "257123460")
    assert (moored["length_m"], moored["beam_m"], moored["speed_mps"]) == (12.0, 4.0, 0.0)  # from its type 5


def test_a_plan_records_its_traffic_and_departs_at_the_latest_report(run_cli, tmp_path):
    out_file = tmp_path / "ais.traj.json"
    code, out, err = run_cli(
        "plan", "--scenario", "s3", "--traffic", "s3-crossing-boat.nmea", "-o", out_file, "--json"
    )
    assert code == 0, err
    doc = json.loads(out_file.read_text())
    from sim.provenance import sha256_file

    assert doc["traffic"]["sha256"] == sha256_file(SCENARIOS_DIR / "s3-crossing-boat.nmea")
    assert doc["traffic"]["source"] == "ais" and doc["traffic"]["safety_radius_m"] == SAFETY_RADIUS_M
    latest = max(v["state"]["t_unix"] for v in doc["traffic"]["vessels"])
    assert doc["departure_unix"] == latest  # no --depart: the latest report
    assert "stale" in err  # the dropped vessel is named on stderr
    assert json.loads(out)["min_vessel_distance_m"] == doc["verification"]["min_vessel_distance_m"]


def test_the_study_has_a_traffic_block(run_cli, tmp_path):
    out = tmp_path / "study"
    code, _, err = run_cli("study", "--only", "traffic-s3-crossing-boat-planned", "--out", out, "--jobs", "1")
    assert code == 0, err
    report = (out / "report.md").read_text()
    assert "## Traffic block" in report
    row = next(line for line in report.splitlines() if line.startswith("| s3-crossing-boat | plan around"))
    distance = float(row.split("|")[3])
    assert distance >= SAFETY_RADIUS_M


@pytest.mark.parametrize("radius_m", [0.0, 2.5, SAFETY_RADIUS_M])
def test_a_safety_radius_round_trips_through_a_file_and_a_grpc_request(radius_m):
    """The traffic block's radius is an optional field: 0 (which validation accepts) comes back as 0
    from the trajectory file's JSON and from a serialized gRPC request, not as the default."""
    from google.protobuf import json_format

    from planner_service.messages import traffic_from_msg, traffic_msg
    from planner_service.proto import docking_pb2 as pb

    boat = TrafficVessel("boat", 6.0, 2.0, state=(T0, 100.0, 0.0, 0.0, 0.5))
    sent = traffic_msg(TrafficPlan(Traffic((boat,)), T0, radius_m))
    as_file = json_format.Parse(json_format.MessageToJson(sent), pb.Traffic())
    request = pb.PlanRequest.FromString(pb.PlanRequest(traffic=sent).SerializeToString())
    for msg in (as_file, request.traffic):
        assert traffic_from_msg(msg, T0).safety_radius_m == radius_m
    unset = pb.Traffic(vessels=sent.vessels)  # a client that does not say: the default
    assert traffic_from_msg(unset, T0).safety_radius_m == SAFETY_RADIUS_M


def test_the_safety_radius_default_is_defined_once():
    """sim.defaults holds it; every layer's default is that object, and no module writes 5.0 for it."""
    import inspect
    import re

    import analytics.topicmap
    import planner_service.avoidance
    import planner_service.cli
    import sim.traffic.vessels
    import sim.traffic.world
    from sim.defaults import SAFETY_RADIUS_M as default

    assert planner_service.avoidance.TrafficPlan.safety_radius_m == default
    assert sim.traffic.world.TrafficWorld.safety_radius_m == default
    assert analytics.topicmap.TopicMap.__dataclass_fields__["safety_radius_m"].default == default
    for module in (
        analytics.topicmap,
        planner_service.cli,
        planner_service.avoidance,
        sim.traffic.vessels,
        sim.traffic.world,
    ):
        assert not re.search(r"safety_radius\w*\W+(float\s*=\s*)?5\.0", inspect.getsource(module)), (
            module.__name__
        )
