"""AIS logs as receivers write them (issue 47): besides NMEA 4.10 tag blocks, Gatehouse `$PGHP`
times, a leading time per line (Unix seconds or ISO 8601), type 4 base-station UTC and, for a raw
stream, the time the user gives (`--ais-time`); the source used is said. Real files from the
pyais repository (tests/data/external/ais, MIT) and sentences encoded here by pyais."""

from __future__ import annotations

import datetime as dt
import json
import math
from pathlib import Path

import pytest
from pyais import encode_dict

from planner_service.maps import PIREN_ORIGIN
from sim.traffic.ais import NO_TIME, decode_ais, read_ais_text, tag_block

AIS = Path(__file__).parent / "data" / "external" / "ais"
T0 = 1798761600.0  # 2027-01-01T00:00:00Z


def _position(mmsi: int, lat: float = 63.436, lon: float = 10.395, **extra) -> str:
    fields = {"type": 1, "mmsi": mmsi, "lat": lat, "lon": lon, "speed": 2.0, "course": 90.0, "heading": 90,
              "accuracy": True, **extra}  # fmt: skip
    return encode_dict(fields, talker_id="AI", sentence_type="VDM")[0]


def _static(mmsi: int, length: int, beam: int) -> list[str]:
    dims = {"to_bow": length // 2, "to_stern": length - length // 2, "to_port": beam // 2,
            "to_starboard": beam - beam // 2}  # fmt: skip
    return encode_dict({"type": 5, "mmsi": mmsi, "shipname": "X", **dims}, talker_id="AI", sentence_type="VDM")


def test_a_gatehouse_log_is_read_with_its_pghp_times(run_cli):
    code, out, err = run_cli("traffic", "info", AIS / "gatehouse.nmea", "--json")
    assert code == 0, err
    info = json.loads(out)
    assert info["time_sources"] == {"Gatehouse $PGHP": 4} and len(info["vessels"]) == 2
    assert info["at_unix"] == dt.datetime(2009, 5, 9, 0, 0, 0, 10000, tzinfo=dt.UTC).timestamp()
    # the log's two clocks (2008 and 2009): the reports a year off the rest are skipped and counted
    assert info["skipped_reasons"] == {"receive time more than a day from the rest of the log": 2}
    assert info["far_outside_map"] == 2  # pyais's sample vessels are thousands of km from Trondheim


def test_a_raw_stream_needs_a_time_and_takes_type_4_where_present(run_cli):
    raw = AIS / "nmea_data_sample_excerpt.txt"
    lines = raw.read_text().splitlines()
    before_type_4 = "\n".join(lines[:30])
    with pytest.raises(Exception, match="give --ais-time"):
        read_ais_text(before_type_4, "raw.txt", PIREN_ORIGIN)
    code, out, err = run_cli("traffic", "info", raw, "--ais-time", "2025-06-01T12:00:00Z", "--json")
    assert code == 0, err
    info = json.loads(out)
    assert info["time_sources"]["--ais-time"] == 26 and info["time_sources"]["type 4 base station"] == 6
    assert len(info["vessels"]) >= 10
    # the base station's own clock is used after its report: type 4 alone times those sentences
    got = decode_ais(lines)
    assert got.sources == {"type 4 base station": 6} and got.skipped[NO_TIME] == 26


def test_the_aishub_capture_is_read_with_a_given_time(run_cli):
    code, out, err = run_cli("traffic", "info", AIS / "sample.ais", "--ais-time", "1700000000", "--json")
    assert code == 0, err
    info = json.loads(out)
    assert "--ais-time" in info["time_sources"] and len(info["vessels"]) >= 5


@pytest.mark.parametrize(
    "stamp",
    [lambda t: f"{t:.3f} ", lambda t: f"{t:.0f},", (lambda t: dt.datetime.fromtimestamp(t, dt.UTC).isoformat()
                                                              .replace("+00:00", "Z") + ";"),
     lambda t: dt.datetime.fromtimestamp(t, dt.UTC).strftime("%Y-%m-%d %H:%M:%S ")],
)  # fmt: skip
def test_a_leading_time_per_line_unix_or_iso(stamp):
    lines = [stamp(T0 - 10) + _position(257000001, speed=1.0), stamp(T0) + _position(257000001)]
    traffic = read_ais_text("\n".join(lines), "leading.log", PIREN_ORIGIN)
    (v,) = traffic.vessels
    assert v.state[0] == pytest.approx(T0) and traffic.time_sources == {"leading time": 2}


def test_out_of_order_sentences_and_a_clock_that_jumps_years_ahead():
    lines = [
        tag_block(T0) + _position(257000001, lat=63.437),
        tag_block(T0 - 30) + _position(257000001, lat=63.436),  # older, logged later: not the last report
        tag_block(T0 + 3 * 365 * 86400) + _position(257000002),  # three years ahead: a clock error
        tag_block(T0 - 5) + _position(257000003),
    ]
    traffic = read_ais_text("\n".join(lines), "jumps.nmea", PIREN_ORIGIN)
    assert sorted(v.id for v in traffic.vessels) == ["257000001", "257000003"]
    first = next(v for v in traffic.vessels if v.id == "257000001")
    assert first.state[0] == T0
    assert traffic.skipped_reasons == {"receive time more than a day from the rest of the log": 1}


def test_one_mmsi_with_two_sizes_and_a_type_5_without_its_second_part():
    a, b = _static(257000001, 20, 6), _static(257000001, 12, 4)
    lines = [tag_block(T0 - 20) + s for s in a] + [tag_block(T0 - 10) + s for s in b]
    lines += [tag_block(T0 - 5) + _static(257000002, 30, 8)[0]]  # its second part never comes
    lines += [tag_block(T0) + _position(257000001), tag_block(T0) + _position(257000002)]
    traffic = read_ais_text("\n".join(lines), "sizes.nmea", PIREN_ORIGIN)
    sizes = {v.id: (v.length_m, v.beam_m) for v in traffic.vessels}
    assert sizes == {"257000001": (12.0, 4.0), "257000002": (10.0, 3.5)}  # the last size; the default
    assert any("reports two sizes (20 x 6 m and 12 x 4 m)" in n for n in traffic.notes)
    assert traffic.skipped_reasons == {"multi-part message with a part missing": 1}


def test_ten_thousand_vessels_are_read_and_the_planner_keeps_the_nearest(harbour):
    from planner_service.avoidance import VESSEL_SLOTS, TrafficPlan, slot_vessels

    lines = []
    for k in range(10_000):
        lat = 63.436 + 0.0001 * (k % 100) + (0 if k < 9_990 else 10.0)  # ten of them ~1100 km north
        lines.append(tag_block(T0) + _position(200_000_000 + k, lat=lat, lon=10.395 + 0.0001 * (k // 100)))
    traffic = read_ais_text("\n".join(lines), "crowd.nmea", harbour.origin)
    assert len(traffic.vessels) == 10_000
    notes: list = []
    kept = slot_vessels(TrafficPlan(traffic, T0), traffic.vessels[0].state[1:3], notes)
    assert len(kept) == VESSEL_SLOTS
    assert any("ignored 10 vessel(s) more than 20 km from the start" in n for n in notes)


def test_the_planner_ignores_vessels_far_outside_the_map_with_a_count(run_cli, tmp_path):
    code, out, err = run_cli("plan", "--scenario", "s1", "--traffic", AIS / "gatehouse.nmea", "-o",
                             tmp_path / "p.json", "--json")  # fmt: skip
    assert code == 0, err
    assert json.loads(out)["ok"]
    notes = json.loads((tmp_path / "p.json").read_text())["solver"]["notes"]
    assert any("ignored 2 vessel(s) more than 20 km from the start" in n for n in notes), notes


def test_a_bad_ais_time_exits_2(run_cli):
    code, out, err = run_cli("traffic", "info", AIS / "sample.ais", "--ais-time", "yesterday")
    assert code == 2 and "--ais-time" in err and len(err.strip().splitlines()) == 1
    assert math.isfinite(T0)
