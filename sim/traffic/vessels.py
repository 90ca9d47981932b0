"""Other vessels: the `dock-traffic/1` file (docs/design.md §9), their motion and predictions (their
distances from the ferry: sim.traffic.clearance).

A vessel is either a timed track (its true or planned motion, linear between the points and held
at its ends) or a state at t0 with a constant-velocity prediction whose position uncertainty grows
with time (sigma0_m + sigma_growth_mps * (t - t0)). Its hull is a length x beam rectangle centred
on its position, along its course. Times are unix seconds (UTC); positions are in the map's NED
frame [m]. AIS receiver logs become the same `Traffic` (sim.traffic.ais).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sim.errors import InputError, parse_json, read_text

TRAFFIC_FORMAT = "dock-traffic/1"
MAX_LENGTH_M = 400.0  # the largest ships afloat
MAX_BEAM_M = 70.0
MAX_SPEED_MPS = 25.0  # ~50 kn: faster than any boat in a harbour canal
MAX_SIGMA_M = 1000.0
MAX_SIGMA_GROWTH_MPS = 10.0
MAX_VESSELS = 1000
PREDICTIONS = ("constant_velocity",)
AIS_CLASSES = ("A", "B")


@dataclass(frozen=True)
class TrafficVessel:
    """One other vessel: a timed track, or a state at t0 with a constant-velocity prediction."""

    id: str
    length_m: float
    beam_m: float
    track: np.ndarray | None = None  # (n, 3) [t_unix, north, east], times increasing
    state: tuple | None = None  # (t_unix, north, east, course_rad, speed_mps)
    sigma0_m: float = 0.0
    sigma_growth_mps: float = 0.0
    mmsi: int | None = None
    ais_class: str = "A"  # which AIS reporting rates it has in the simulator (sim.traffic.ais)
    track_course: np.ndarray | None = None  # (n,) a tracked vessel's course at its track points [rad]
    nav_status: int | None = None  # AIS navigational status 0-15 (sim.traffic.colregs.NAV_STATUS); None: unknown
    ship_type: int | None = None  # AIS ship type 0-99; None: unknown

    @property
    def radius_m(self) -> float:
        """The hull's circumscribed circle about its centre."""
        return 0.5 * math.hypot(self.length_m, self.beam_m)

    def position(self, t_unix) -> np.ndarray:
        """(n, 2) north, east at the times `t_unix` (n,)."""
        t = np.atleast_1d(np.asarray(t_unix, dtype=float))
        if self.track is not None:
            tr = self.track
            return np.stack([np.interp(t, tr[:, 0], tr[:, 1]), np.interp(t, tr[:, 0], tr[:, 2])], axis=1)
        t0, n, e, course, speed = self.state
        dt = t - t0
        return np.stack([n + speed * math.cos(course) * dt, e + speed * math.sin(course) * dt], axis=1)

    def velocity(self, t_unix) -> np.ndarray:
        """(n, 2) north, east velocity [m/s] (a track's: of the segment at each time, 0 off its ends)."""
        t = np.atleast_1d(np.asarray(t_unix, dtype=float))
        if self.track is not None:
            tr = self.track
            if len(tr) < 2:
                return np.zeros((len(t), 2))
            seg = np.diff(tr, axis=0)
            rates = seg[:, 1:] / seg[:, :1]
            k = np.searchsorted(tr[:, 0], t, side="right") - 1
            inside = (k >= 0) & (k < len(seg))
            return np.where(inside[:, None], rates[np.clip(k, 0, len(seg) - 1)], 0.0)
        _, _, _, course, speed = self.state
        return np.tile([speed * math.cos(course), speed * math.sin(course)], (len(t), 1))

    def course(self, t_unix) -> np.ndarray:
        """(n,) course over ground [rad]; a stopped vessel keeps the course it last had."""
        t = np.atleast_1d(np.asarray(t_unix, dtype=float))
        if self.state is not None:
            return np.full(len(t), self.state[3])
        tr = self.track
        if self.track_course is not None:
            return np.interp(t, tr[:, 0], np.unwrap(self.track_course))
        if len(tr) < 2:
            return np.zeros(len(t))
        seg = np.diff(tr[:, 1:], axis=0)
        moving = np.hypot(seg[:, 0], seg[:, 1]) > 1e-6
        # a stopped segment keeps the course of the last moving one before it (or the first after)
        last = np.maximum.accumulate(np.where(moving, np.arange(len(seg)), -1))
        last = np.where(last < 0, int(np.argmax(moving)), last)
        k = np.clip(np.searchsorted(tr[:, 0], t, side="right") - 1, 0, len(seg) - 1)
        return np.arctan2(seg[:, 1], seg[:, 0])[last[k]]

    def sigma(self, t_unix) -> np.ndarray:
        """(n,) the position uncertainty [m] (1 sigma) at the times."""
        t = np.atleast_1d(np.asarray(t_unix, dtype=float))
        t0 = self.state[0] if self.state is not None else self.track[0, 0]
        return self.sigma0_m + self.sigma_growth_mps * np.maximum(t - t0, 0.0)

    def to_json(self) -> dict:
        out: dict = {"id": self.id, "length_m": self.length_m, "beam_m": self.beam_m}
        if self.mmsi is not None:
            out["mmsi"] = self.mmsi
        if self.track is not None:
            out["track"] = self.track.tolist()
        else:
            t0, n, e, course, speed = self.state
            out["state"] = {"t_unix": t0, "north": n, "east": e, "course_deg": math.degrees(course),
                            "speed_mps": speed}  # fmt: skip
            out["prediction"] = "constant_velocity"
        out.update(sigma0_m=self.sigma0_m, sigma_growth_mps=self.sigma_growth_mps, ais_class=self.ais_class)
        out.update({k: getattr(self, k) for k in ("nav_status", "ship_type") if getattr(self, k) is not None})
        return out


@dataclass(frozen=True)
class Traffic:
    """The vessels of a traffic file or an AIS log, with where they came from."""

    vessels: tuple[TrafficVessel, ...]
    sha256: str = ""
    source: str = TRAFFIC_FORMAT  # or "ais"
    frame: str = "piren"
    notes: tuple[str, ...] = ()  # what reading it dropped or assumed (stale tracks, skipped sentences)
    sentences: int = 0  # an AIS log's sentences read ...
    skipped: int = 0  # ... and skipped (bad checksum, truncated, unknown type)
    skipped_reasons: dict = field(default_factory=dict)
    time_sources: dict = field(default_factory=dict)  # an AIS log's receive times: {source: sentences}

    def latest_t_unix(self) -> float:
        """The latest time any vessel is known at (its last report or track point); 0 without vessels."""
        times = [v.state[0] if v.state is not None else v.track[-1, 0] for v in self.vessels]
        return max(times, default=0.0)

    def reference_t_unix(self) -> float:
        """A plan's default departure: the latest time a vessel's state was reported, or a track began."""
        times = [v.state[0] if v.state is not None else v.track[0, 0] for v in self.vessels]
        return max(times, default=0.0)

    def span_unix(self) -> tuple[float, float]:
        starts = [v.state[0] if v.state is not None else v.track[0, 0] for v in self.vessels]
        return min(starts, default=0.0), self.latest_t_unix()

    def record(self) -> dict:
        """What a trajectory file records of the traffic it was planned against (docs/design.md §9)."""
        return {"sha256": self.sha256, "source": self.source, "vessels": [v.to_json() for v in self.vessels]}


def _number(doc: dict, key: str, where: str, lo: float, hi: float, default=None) -> float:
    value = doc.get(key, default)
    if value is None:
        raise InputError(f"{where}: missing {key}")
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{where}: {key} = {value!r} is not a finite number")
    if not lo <= value <= hi:
        raise InputError(f"{where}: {key} = {value:g} is unphysical (must be in [{lo:g}, {hi:g}])")
    return float(value)


def _track(raw, where: str) -> np.ndarray:
    if not isinstance(raw, list) or not raw:
        raise InputError(f"{where}: track must be a non-empty list of [t_unix, north, east]")
    try:
        track = np.array(raw, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{where}: track must be a list of [t_unix, north, east] numbers") from None
    if track.ndim != 2 or track.shape[1] != 3 or not np.isfinite(track).all():
        raise InputError(f"{where}: track must be a list of finite [t_unix, north, east] triples")
    if np.abs(track[:, 1:]).max() > 1e6 or not (0 <= track[:, 0]).all():
        raise InputError(f"{where}: track positions must be within 1000 km and times >= 0 (unix seconds)")
    dt = np.diff(track[:, 0])
    if (dt <= 0).any():
        k = int(np.argmax(dt <= 0)) + 1
        raise InputError(
            f"{where}: track time {track[k, 0]:.3f} at point {k} does not come after {track[k - 1, 0]:.3f}"
        )
    speed = np.hypot(*np.diff(track[:, 1:], axis=0).T) / dt if len(dt) else np.zeros(0)
    if len(speed) and speed.max() > MAX_SPEED_MPS:
        k = int(speed.argmax())
        raise InputError(
            f"{where}: track moves at {speed[k]:.1f} m/s between points {k} and {k + 1} "
            f"(unphysical: > {MAX_SPEED_MPS:g} m/s)"
        )
    return track


def _state(raw, where: str) -> tuple:
    if not isinstance(raw, dict):
        raise InputError(f"{where}: state must be an object with t_unix, north, east, course_deg, speed_mps")
    return (
        _number(raw, "t_unix", where + ".state", 0.0, 1e11),
        _number(raw, "north", where + ".state", -1e6, 1e6),
        _number(raw, "east", where + ".state", -1e6, 1e6),
        math.radians(_number(raw, "course_deg", where + ".state", -720.0, 720.0)),
        _number(raw, "speed_mps", where + ".state", 0.0, MAX_SPEED_MPS),
    )


def parse_traffic_vessel(raw, where: str) -> TrafficVessel:
    """One vessel of a dock-traffic/1 file, checked (exit 2 naming it)."""
    if not isinstance(raw, dict) or not isinstance(raw.get("id"), str) or not raw["id"].strip():
        raise InputError(f"{where}: a vessel must be an object with a non-empty string id")
    where = f"{where} {raw['id']!r}"
    length = _number(raw, "length_m", where, 0.5, MAX_LENGTH_M)
    beam = _number(raw, "beam_m", where, 0.3, MAX_BEAM_M)
    if beam > length:
        raise InputError(f"{where}: beam_m {beam:g} is larger than length_m {length:g}")
    if ("track" in raw) == ("state" in raw):
        raise InputError(f"{where}: give either a track or a state with a prediction")
    if "state" in raw and raw.get("prediction", "constant_velocity") not in PREDICTIONS:
        raise InputError(
            f"{where}: prediction {raw.get('prediction')!r} must be one of {', '.join(PREDICTIONS)}"
        )
    mmsi = raw.get("mmsi")
    if mmsi is not None and (isinstance(mmsi, bool) or not isinstance(mmsi, int) or not 0 < mmsi < 10**9):
        raise InputError(f"{where}: mmsi {mmsi!r} must be a 9-digit integer")
    ais_class = raw.get("ais_class", "A")
    if ais_class not in AIS_CLASSES:
        raise InputError(f"{where}: ais_class {ais_class!r} must be A or B")
    codes = {key: ais_code(raw.get(key), top) for key, top in (("nav_status", 15), ("ship_type", 99))}
    return TrafficVessel(
        id=raw["id"],
        length_m=length,
        beam_m=beam,
        track=_track(raw["track"], where) if "track" in raw else None,
        state=_state(raw["state"], where) if "state" in raw else None,
        sigma0_m=_number(raw, "sigma0_m", where, 0.0, MAX_SIGMA_M, 0.0),
        sigma_growth_mps=_number(raw, "sigma_growth_mps", where, 0.0, MAX_SIGMA_GROWTH_MPS, 0.0),
        mmsi=mmsi,
        ais_class=ais_class,
        **codes,
    )


def ais_code(value, top: int) -> int | None:
    """An AIS navigational status (0-15) or ship type (0-99); anything else is unknown (None): the
    vessel is kept, its status shown as unknown (sim.traffic.colregs)."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= top:
        return None
    return value


def parse_traffic(doc, where: str, sha256: str = "") -> Traffic:
    """A dock-traffic/1 document, checked: a vessel of unphysical size or speed, or a track whose
    times run backwards, is an InputError naming the vessel."""
    if not isinstance(doc, dict) or doc.get("format") != TRAFFIC_FORMAT:
        raise InputError(f"{where}: not a {TRAFFIC_FORMAT} file (its 'format' must be {TRAFFIC_FORMAT!r})")
    vessels = doc.get("vessels")
    if not isinstance(vessels, list) or len(vessels) > MAX_VESSELS:
        raise InputError(f"{where}: vessels must be a list of at most {MAX_VESSELS} vessels")
    parsed = tuple(parse_traffic_vessel(v, f"{where}: vessel {i}") for i, v in enumerate(vessels))
    ids = [v.id for v in parsed]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise InputError(f"{where}: vessel id {dup[0]!r} is used twice")
    frame = doc.get("frame", "piren")
    notes = tuple(
        f"vessel {raw.get('id')!r}: {key} {raw[key]!r} is not an AIS code (0-{top}): shown as unknown"
        for raw in vessels for key, top in (("nav_status", 15), ("ship_type", 99))
        if key in raw and ais_code(raw[key], top) is None
    )  # fmt: skip
    return Traffic(parsed, sha256=sha256, frame=str(frame), notes=notes)


def load_traffic(path, origin: tuple[float, float] | None = None, stale_s: float | None = None,
                 at_unix: float | None = None, ais_time: float | None = None) -> Traffic:  # fmt: skip
    """A traffic file: dock-traffic/1 JSON, or an AIS receiver log (one NMEA sentence a line, its
    receive time from a tag block, a leading time, $PGHP, type 4 or `ais_time`: sim.traffic.ais) converted
    at the map's `origin` (lat, lon) with stale tracks dropped."""
    from sim.provenance import sha256_bytes

    text = read_text(path, "traffic file")
    digest = sha256_bytes(text.encode())
    if text.lstrip().startswith("{"):
        return parse_traffic(parse_json(text, str(path)), str(path), digest)
    from sim.traffic.ais import read_ais_text

    return read_ais_text(text, str(path), origin, digest, stale_s=stale_s, at_unix=at_unix, ais_time=ais_time)
