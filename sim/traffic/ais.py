"""AIS as receivers log it: one NMEA sentence a line. Its receive time comes, in this order, from an
NMEA 4.10 tag block (`\\c:<unix seconds>*hh\\!AIVDM,...`, what the simulator writes), a leading
time on the line (Unix seconds or ISO 8601, then a space, comma or semicolon: gpsd/aisdecoder-style
logs and CSV exports), the last Gatehouse `$PGHP` time sentence before it, the last type 4
base-station UTC report before it, or the time the user gives (`ais_time`, `--ais-time`); a sentence
with none of these is skipped. Which sources were used is counted (`Traffic.time_sources`).
Reading decodes them with pyais into `sim.traffic.vessels.Traffic` in the map's frame (pymap3d).

Position reports are types 1-3 (class A), 18 and 19 (class B); static data types 5 (class A, two
sentences) and 24 (class B) give the size. A sentence that cannot be read (no or a bad tag block,
bad checksum, truncated, an unknown type, a multi-part message with a part missing) is skipped and
counted by reason; the rest is decoded. A vessel whose last report is older than `stale_s` at the
moment asked for is dropped (and named in a note); one without static data gets a default size.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from sim.errors import InputError, parse_departure
from sim.traffic.vessels import Traffic, TrafficVessel

POSITION_TYPES = (1, 2, 3, 18, 19)
STATIC_TYPES = (5, 24)
CLASS_B_TYPES = (18, 19, 24)
STALE_AFTER_S = 180.0  # class A at anchor and class B below 2 kn report every 3 min (ITU-R M.1371)
DEFAULT_SIZE_M = (10.0, 3.5)  # length, beam of a vessel without static data: a leisure boat
KNOT_MPS = 1852.0 / 3600.0
SIGMA0_M = (1.5, 5.0)  # the position's 1-sigma with the accuracy flag set (GNSS, ~3 m at 95 %) / not (> 10 m)
# a constant-velocity prediction drifts this much per second of its age: a floor, and a part of the
# speed (a stopped boat stays about where it is; a moving one may turn or slow)
SIGMA_GROWTH_MPS, SIGMA_GROWTH_PER_SPEED = 0.02, 0.1
_TAG = re.compile(r"^\\(?P<body>[^\\*]*)\*(?P<cs>[0-9A-Fa-f]{2})\\(?P<sentence>.*)$")
# a time before the sentence: Unix seconds, or ISO 8601 (date T or space time, optional zone; no zone = UTC)
_LEADING = re.compile(
    r"^\s*(?P<t>\d{9,11}(?:\.\d+)?|\d{4}-\d{2}-\d{2}[T ]\d{2}:\d{2}:\d{2}(?:\.\d+)?(?:Z|[+-]\d{2}:?\d{2})?)"
    r"\s*[,; \t]\s*(?P<sentence>[!\\$].*)$"
)
TIME_SOURCES = ("tag block", "leading time", "Gatehouse $PGHP", "type 4 base station", "--ais-time")
OUTLIER_S = 86400.0  # a receive time this far from the log's median is a clock error (skipped)


def nmea_checksum(body: str) -> str:
    """The two hex digits of an NMEA checksum: XOR of the characters between the delimiters."""
    value = 0
    for ch in body:
        value ^= ord(ch)
    return f"{value:02X}"


def tag_block(t_unix: float) -> str:
    body = f"c:{int(round(t_unix))}"
    return f"\\{body}*{nmea_checksum(body)}\\"


def split_tag_block(line: str) -> tuple[float | None, str, str | None]:
    """(receive time [unix s], the sentence, why unreadable or None) of one logged line."""
    m = _TAG.match(line)
    if m is None:
        return None, line, "no tag block"
    if nmea_checksum(m["body"]) != m["cs"].upper():
        return None, m["sentence"], "bad tag block checksum"
    fields = dict(f.split(":", 1) for f in m["body"].split(",") if ":" in f)
    try:
        t = float(fields["c"])
    except (KeyError, ValueError):
        return None, m["sentence"], "no receive time (c:) in the tag block"
    return (t / 1000.0 if t > 1e11 else t), m["sentence"], None  # milliseconds by some receivers


@dataclass
class _Report:
    t_unix: float
    lat: float
    lon: float
    sog_mps: float | None
    cog_deg: float | None
    heading_deg: float | None
    accurate: bool
    msg_type: int
    nav_status: int | None = None  # types 1-3 carry it


@dataclass
class Decoded:
    """What an AIS log's lines hold: reports {mmsi: [_Report]}, sizes {mmsi: (to_bow, to_stern,
    to_port, to_starboard)}, skipped {reason: count}, the AIS sentences read, the receive times'
    sources {source: count} and notes (e.g. a vessel reporting two sizes)."""

    reports: dict
    sizes: dict
    skipped: dict
    sentences: int
    sources: dict
    notes: list
    ship_types: dict = field(default_factory=dict)  # {mmsi: AIS ship type} from static data


@dataclass
class _Clock:
    """The receive time for the sentences that carry none themselves."""

    ais_time: float | None = None  # the user's (--ais-time)
    gatehouse: float | None = None  # the last $PGHP time sentence's
    base_station: float | None = None  # the last type 4 report's UTC


def _split_line(line: str, clock: _Clock) -> tuple[float | None, str, str | None, str | None]:
    """(receive time or None, its source, the sentence, why unreadable) of one AIS line. A tag block
    without a receive time (or one this reader cannot parse) leaves the time to the other sources."""
    t, source = None, ""
    m = _LEADING.match(line)
    if m:
        try:  # Unix seconds or ISO 8601, as --depart takes them
            t, source, line = parse_departure(m["t"], "leading time"), "leading time", m["sentence"]
        except InputError:
            return None, "", line, "bad leading time"
    if line.startswith("\\"):
        tagged, sentence, problem = split_tag_block(line)
        if problem is None:
            return tagged, "tag block", sentence, None
        if problem == "bad tag block checksum":
            return None, "", sentence, problem
        line = sentence if problem != "no tag block" else line.split("\\", 2)[-1]
    if t is None and clock.gatehouse is not None:
        t, source = clock.gatehouse, "Gatehouse $PGHP"
    return t, source, line, None


def _gatehouse(line: str) -> float | None:
    """The time of a Gatehouse `$PGHP,1,<year>,<month>,<day>,<h>,<min>,<s>,<ms>,...` sentence (UTC)."""
    import datetime as dt

    from pyais.messages import GatehouseSentence

    try:
        return GatehouseSentence(line.encode()).timestamp.replace(tzinfo=dt.UTC).timestamp()
    except Exception:  # pyais's InvalidNMEAMessageException and anything a bad line makes it raise
        return None


def _messages(lines, skipped: dict, clock: _Clock):
    """(receive time or None, its source, decoded pyais message) of each readable message;
    multi-part messages joined; $PGHP lines set the clock, comments (#) and blank lines are ignored."""
    from pyais import NMEAMessage

    parts: dict = {}
    for line in lines:
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        if line.startswith("$PGHP"):
            clock.gatehouse = _gatehouse(line) or clock.gatehouse
            continue
        t, source, sentence, problem = _split_line(line, clock)
        try:
            msg = NMEAMessage(sentence.encode()) if problem is None else None
        except Exception:  # pyais raises its own and ValueError/IndexError on truncated input
            problem = "malformed sentence"
        if problem is None and not msg.is_valid:
            problem = "bad checksum"
        if problem is not None:
            _count(skipped, problem)
            continue
        if msg.frag_cnt > 1:
            key = (msg.seq_id, msg.channel)
            if msg.frag_num == 1:
                parts[key] = []
            parts.setdefault(key, []).append(msg)
            if msg.frag_num < msg.frag_cnt:
                continue
            group = parts.pop(key)
            if [m.frag_num for m in group] != list(range(1, msg.frag_cnt + 1)):
                _count(skipped, "multi-part message with a part missing")
                continue
            msg = NMEAMessage.assemble_from_iterable(group)
        try:
            yield t, source, msg.decode()
        except Exception:  # an unknown type or a payload pyais cannot decode
            _count(skipped, "unknown or undecodable message")
    if parts:
        _count(skipped, "multi-part message with a part missing", len(parts))


def _count(skipped: dict, reason: str, n: int = 1) -> None:
    skipped[reason] = skipped.get(reason, 0) + n


def _base_station_utc(d) -> float | None:
    """A type 4 report's UTC as Unix seconds, or None where it says "not available"."""
    import datetime as dt

    try:
        t = dt.datetime(int(d.year), int(d.month), int(d.day), int(d.hour), int(d.minute), int(d.second),
                        tzinfo=dt.UTC)  # fmt: skip
    except (TypeError, ValueError):  # year 0, month 0, hour 24, second 60: not available
        return None
    return t.timestamp()


def _position(d, t: float) -> _Report | None:
    lat, lon = float(d.lat), float(d.lon)
    if not (abs(lat) <= 90.0 and abs(lon) <= 180.0):  # 91 / 181: not available
        return None
    sog = float(d.speed) if d.speed is not None and float(d.speed) < 102.2 else None
    cog = float(d.course) if d.course is not None and float(d.course) < 360.0 else None
    hdg = float(d.heading) if d.heading is not None and int(d.heading) < 360 else None
    status = getattr(d, "status", None)
    status = int(status) if status is not None and 0 <= int(status) <= 15 else None
    return _Report(
        t, lat, lon, None if sog is None else sog * KNOT_MPS, cog, hdg, bool(d.accuracy), int(d.msg_type), status
    )


NO_TIME = "no receive time (no tag block, leading time, $PGHP or type 4 report before it: give --ais-time)"


def decode_ais(lines, ais_time: float | None = None) -> Decoded:
    """What an AIS receiver log's lines hold (Decoded); `ais_time` [unix s] is the receive time of
    the sentences that carry none (and no $PGHP or type 4 report comes before them)."""
    out = Decoded({}, {}, {}, 0, {}, [])
    clock = _Clock(ais_time)
    lines = list(lines)
    for t, source, d in _messages(lines, out.skipped, clock):
        kind = int(d.msg_type)
        if kind == 4:
            clock.base_station = _base_station_utc(d) or clock.base_station
        if t is None and clock.base_station is not None:
            t, source = clock.base_station, "type 4 base station"
        elif t is None and clock.ais_time is not None:
            t, source = clock.ais_time, "--ais-time"
        if t is None:
            _count(out.skipped, NO_TIME)
            continue
        _count(out.sources, source)
        if kind in POSITION_TYPES:
            rep = _position(d, t)
            if rep is None:
                _count(out.skipped, "position not available")
                continue
            out.reports.setdefault(int(d.mmsi), []).append(rep)
        ship_type = getattr(d, "ship_type", None) if kind in (5, 19, 24) else None
        if ship_type is not None and 0 < int(ship_type) <= 99:
            out.ship_types[int(d.mmsi)] = int(ship_type)
        if kind in (5, 19) or (kind == 24 and getattr(d, "partno", 0) == 1):
            _size(out, int(d.mmsi), tuple(int(getattr(d, k, 0) or 0) for k in ("to_bow", "to_stern", "to_port", "to_starboard")))
        elif kind not in POSITION_TYPES + STATIC_TYPES + (4,):
            _count(out.skipped, "unknown message type")
    out.sentences = sum(1 for line in lines if line.strip() and not line.lstrip().startswith(("#", "$PGHP")))
    _drop_outliers(out)
    return out


def _size(out: Decoded, mmsi: int, dims: tuple) -> None:
    """A vessel's size from its static data; a second, different one is noted and the last kept."""
    if not (dims[0] + dims[1] > 0 and dims[2] + dims[3] > 0):
        return
    old = out.sizes.get(mmsi)
    if old is not None and old != dims:
        out.notes.append(f"vessel {mmsi}: reports two sizes ({old[0] + old[1]} x {old[2] + old[3]} m and "
                         f"{dims[0] + dims[1]} x {dims[2] + dims[3]} m): the last is used")  # fmt: skip
    out.sizes[mmsi] = dims


def _drop_outliers(out: Decoded) -> None:
    """Keep the reports whose receive times lie within OUTLIER_S of the densest day of the log (the
    later one on a tie); the rest — a receiver clock that jumped years ahead or back, two clocks
    that disagree — are skipped and counted."""
    times = np.sort([r.t_unix for reps in out.reports.values() for r in reps])
    if not len(times):
        return
    ends = np.searchsorted(times, times + OUTLIER_S, side="right")
    counts = ends - np.arange(len(times))
    k = len(counts) - 1 - int(np.argmax(counts[::-1]))  # the last of the densest windows
    lo, hi = times[k], times[k] + OUTLIER_S
    for mmsi in list(out.reports):
        kept = [r for r in out.reports[mmsi] if lo <= r.t_unix <= hi]
        if len(kept) < len(out.reports[mmsi]):
            _count(out.skipped, "receive time more than a day from the rest of the log", len(out.reports[mmsi]) - len(kept))
        if kept:
            out.reports[mmsi] = kept
        else:
            del out.reports[mmsi]


def _vessel(mmsi: int, rep: _Report, dims, origin, ship_type=None, notes=None) -> TrafficVessel:
    """A constant-velocity vessel from its last report: the antenna's position moved to the hull's
    centre (by the static data's offsets), in the map frame."""
    from pymap3d import geodetic2ned

    n, e, _ = geodetic2ned(rep.lat, rep.lon, 0.0, origin[0], origin[1], 0.0)
    course = math.radians(rep.cog_deg if rep.cog_deg is not None else (rep.heading_deg or 0.0))
    moving = (rep.sog_mps or 0.0) > 0.5
    if notes is not None and moving and None not in (rep.cog_deg, rep.heading_deg):
        off = abs((rep.heading_deg - rep.cog_deg + 180.0) % 360.0 - 180.0)
        if off > 90.0:
            notes.append(f"vessel {mmsi}: heading {rep.heading_deg:.0f} deg and course {rep.cog_deg:.0f} deg "
                         f"contradict ({off:.0f} deg apart): the course is used")  # fmt: skip
    length, beam = DEFAULT_SIZE_M
    if dims is not None:
        bow, stern, port, stbd = dims
        length, beam = float(bow + stern), float(port + stbd)
        fwd, right = 0.5 * (bow - stern), 0.5 * (stbd - port)
        hdg = math.radians(rep.heading_deg) if rep.heading_deg is not None else course
        n += fwd * math.cos(hdg) - right * math.sin(hdg)
        e += fwd * math.sin(hdg) + right * math.cos(hdg)
    return TrafficVessel(
        id=str(mmsi),
        length_m=max(length, 0.5),
        beam_m=min(max(beam, 0.3), max(length, 0.5)),
        state=(rep.t_unix, float(n), float(e), course, rep.sog_mps or 0.0),
        sigma0_m=SIGMA0_M[0] if rep.accurate else SIGMA0_M[1],
        sigma_growth_mps=SIGMA_GROWTH_MPS + SIGMA_GROWTH_PER_SPEED * (rep.sog_mps or 0.0),
        mmsi=mmsi,
        ais_class="B" if rep.msg_type in CLASS_B_TYPES else "A",
        nav_status=rep.nav_status,
        ship_type=ship_type,
    )


def read_ais_text(text: str, where: str, origin, sha256: str = "", stale_s: float | None = None,
                  at_unix: float | None = None, ais_time: float | None = None) -> Traffic:  # fmt: skip
    """The traffic an AIS receiver log shows at `at_unix` (default: its latest report): each
    vessel's last report at or before then, unless older than `stale_s` (default STALE_AFTER_S);
    positions in the NED frame at `origin` (lat, lon [deg], the map's). `ais_time`: the receive
    time of sentences that carry none (decode_ais)."""
    stale_s = STALE_AFTER_S if stale_s is None else stale_s
    got = decode_ais(text.splitlines(), ais_time)
    n_lines, skipped = got.sentences, got.skipped
    if not got.reports:
        reasons = ", ".join(f"{n} {r}" for r, n in skipped.items()) or "no sentences"
        raise InputError(f"{where}: no AIS position report could be read ({n_lines} lines: {reasons})")
    latest = max(r.t_unix for reps in got.reports.values() for r in reps)
    vessels, notes = vessels_at(got.reports, got.sizes, latest if at_unix is None else at_unix, origin, stale_s,
                                got.ship_types)  # fmt: skip
    notes = [", ".join(f"{n} {s}" for s, n in got.sources.items()).join(("receive times: ", ""))] + got.notes + notes
    if skipped:
        notes.append(f"skipped {sum(skipped.values())} of {n_lines} sentences: "
                     + ", ".join(f"{n} {r}" for r, n in sorted(skipped.items())))  # fmt: skip
    return Traffic(tuple(vessels), sha256=sha256, source="ais", notes=tuple(notes), sentences=n_lines,
                   skipped=sum(skipped.values()), skipped_reasons=skipped, time_sources=dict(got.sources))  # fmt: skip


def vessels_at(reports: dict, sizes: dict, at: float, origin, stale_s: float = STALE_AFTER_S, ship_types=None):
    """(vessels, notes): each vessel's last report at or before `at` as a constant-velocity
    prediction, unless older than `stale_s` (decode_ais's reports and sizes)."""
    vessels, notes = [], []
    for mmsi, reps in sorted(reports.items()):
        known = [r for r in reps if r.t_unix <= at + 1e-6]
        if not known:
            notes.append(f"vessel {mmsi}: first reported after the departure time: not known then")
            continue
        last = max(known, key=lambda r: r.t_unix)
        if at - last.t_unix > stale_s:
            notes.append(
                f"vessel {mmsi}: last report {at - last.t_unix:.0f} s old (> {stale_s:g} s): dropped as stale"
            )
            continue
        if mmsi not in sizes:
            notes.append(
                f"vessel {mmsi}: no static data: assumed {DEFAULT_SIZE_M[0]:g} x {DEFAULT_SIZE_M[1]:g} m"
            )
        vessels.append(_vessel(mmsi, last, sizes.get(mmsi), origin, (ship_types or {}).get(mmsi), notes))
    return vessels, notes


# --- writing: the simulator's AIS transmitters ---------------------------------------------------


def report_interval_s(ais_class: str, speed_mps: float) -> float:
    """ITU-R M.1371's reporting interval for a vessel under way (not turning) at a speed."""
    kn = speed_mps / KNOT_MPS
    if ais_class == "B":
        return 30.0 if kn > 2.0 else 180.0
    if kn < 0.2:  # at anchor, moored or stopped
        return 180.0
    return 10.0 if kn <= 14.0 else (6.0 if kn <= 23.0 else 2.0)


def _lines(t_unix: float, sentences) -> list[str]:
    return [tag_block(t_unix) + s for s in sentences]


def position_lines(vessel: TrafficVessel, t_unix: float, north: float, east: float, sog_mps: float,
                   cog_rad: float, origin) -> list[str]:  # fmt: skip
    """A position report (type 1 for class A, 18 for class B) of `vessel` as logged lines."""
    from pyais import encode_dict
    from pymap3d import ned2geodetic

    lat, lon, _ = ned2geodetic(north, east, 0.0, origin[0], origin[1], 0.0)
    course = math.degrees(cog_rad) % 360.0
    fields = {"type": 1 if vessel.ais_class == "A" else 18, "mmsi": vessel.mmsi, "lat": float(lat), "lon": float(lon),
              "speed": round(sog_mps / KNOT_MPS, 1), "course": round(course, 1), "heading": int(round(course)) % 360,
              "accuracy": True, "second": int(t_unix) % 60}  # fmt: skip
    return _lines(t_unix, encode_dict(fields, talker_id="AI", sentence_type="VDM"))


def static_lines(vessel: TrafficVessel, t_unix: float) -> list[str]:
    """Static data (type 5 for class A in two sentences, 24 part B for class B), the antenna at the
    centre to the metre (AIS states dimensions in whole metres)."""
    from pyais import encode_dict

    length, beam = max(int(round(vessel.length_m)), 1), max(int(round(vessel.beam_m)), 1)
    dims = {"to_bow": length // 2, "to_stern": length - length // 2, "to_port": beam // 2,
            "to_starboard": beam - beam // 2}  # fmt: skip
    if vessel.ais_class == "A":
        fields = {"type": 5, "mmsi": vessel.mmsi, "shipname": vessel.id.upper()[:20], **dims}
    else:
        fields = {"type": 24, "mmsi": vessel.mmsi, "partno": 1, **dims}
    return _lines(t_unix, encode_dict(fields, talker_id="AI", sentence_type="VDM", seq_id=int(t_unix) % 10))


def mmsi_of(index: int, vessel: TrafficVessel) -> int:
    """The vessel's MMSI, or a made-up one in Norway's range (257) for a file without it."""
    return vessel.mmsi if vessel.mmsi is not None else 257_900_000 + index


def simulated_reports(vessels, t0_unix: float, t1_unix: float, origin, rng: np.random.Generator,
                      noise_m: float = 1.5) -> list[tuple[float, str]]:  # fmt: skip
    """(receive time [unix s], logged line) of every AIS sentence the vessels' true motion sends
    between the times, at their class's rates, on whole seconds, positions with `noise_m` noise."""
    from dataclasses import replace

    out = []
    for i, v in enumerate(vessels):
        v = replace(v, mmsi=mmsi_of(i, v))
        t = math.ceil(t0_unix + rng.uniform(0.0, 2.0))  # the first report soon after the start
        next_static = t
        while t <= t1_unix:
            pos, vel = v.position(t)[0], v.velocity(t)[0]
            speed = float(np.hypot(*vel))
            if t >= next_static:
                out += [(t, line) for line in static_lines(v, t)]
                next_static = t + 360.0
            noisy = pos + rng.normal(0.0, noise_m / math.sqrt(2.0), 2)
            out += [(t, line) for line in position_lines(v, t, *noisy, speed, float(v.course(t)[0]), origin)]
            t += report_interval_s(v.ais_class, speed)
    return sorted(out, key=lambda r: r[0])
