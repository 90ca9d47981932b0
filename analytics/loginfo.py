"""What is in a log, without ingesting it (`dock log info`): format, duration, start and end, and per
topic its type, message count and rate, plus the metadata records.

Reads what the formats index, as `mcap info` and `ros2 bag info` do: an MCAP's summary section
(statistics, channels, schemas, metadata index), a ROS 1 bag's index (connections and chunk infos,
through rosbags), a sqlite3 storage's tables (one aggregate query). An MCAP without a summary is
scanned record by record (said so in `source`).
"""

from __future__ import annotations

import datetime as dt
import sqlite3
from dataclasses import asdict, dataclass, field
from pathlib import Path

from analytics.reader import locate
from sim.errors import InputError


@dataclass
class TopicInfo:
    topic: str
    msgtype: str
    count: int
    rate_hz: float | None  # count / the log's duration; None for a log shorter than a stamp


@dataclass
class LogInfo:
    path: str
    format: str
    size_bytes: int
    files: int
    start_ns: int | None
    end_ns: int | None
    messages: int
    topics: list[TopicInfo] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    source: str = ""  # where the numbers came from (summary, index, scan)

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / 1e9 if self.start_ns is not None else 0.0

    def to_json(self) -> dict:
        doc = asdict(self)
        doc["duration_s"] = self.duration_s
        for key in ("start", "end"):
            ns = doc[f"{key}_ns"]
            doc[f"{key}_utc"] = _utc(ns)
        return doc


def _utc(ns: int | None) -> str | None:
    if ns is None:
        return None
    return dt.datetime.fromtimestamp(ns / 1e9, dt.UTC).isoformat(timespec="milliseconds")


def log_info(path: str | Path) -> LogInfo:
    path = Path(path)
    fmt, files = locate(path)
    counts: dict[tuple[str, str], int] = {}
    metadata: dict[str, dict[str, str]] = {}
    start = end = None
    sources = []
    for f in files:
        if fmt in ("mcap", "rosbag2-mcap"):
            part = _mcap(f, counts, metadata)
        elif fmt == "ros1-bag":
            part = _ros1(f, counts)
        else:
            part = _sqlite(f, counts)
        s, e, how = part
        sources.append(how)
        if s is not None:
            start = s if start is None else min(start, s)
            end = e if end is None else max(end, e)
    info = LogInfo(
        str(path),
        fmt,
        sum(f.stat().st_size for f in files),
        len(files),
        start,
        end,
        sum(counts.values()),
        metadata=metadata,
        source=", ".join(sorted(set(sources))),
    )
    duration = info.duration_s
    info.topics = [
        TopicInfo(t, m, n, n / duration if duration > 0 else None) for (t, m), n in sorted(counts.items())
    ]
    return info


def _add(counts, topic: str, msgtype: str, n: int) -> None:
    counts[(topic, msgtype)] = counts.get((topic, msgtype), 0) + n


def _mcap(path: Path, counts, metadata):
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        try:
            reader = make_reader(fh)
            summary = reader.get_summary()
        except Exception:  # noqa: BLE001 - no usable summary: scan
            summary = None
        if summary is not None and summary.statistics is not None and summary.channels:
            st = summary.statistics
            for cid, ch in summary.channels.items():
                schema = summary.schemas.get(ch.schema_id)
                _add(counts, ch.topic, schema.name if schema else "", st.channel_message_counts.get(cid, 0))
            try:
                for m in reader.iter_metadata():
                    metadata[m.name] = dict(m.metadata)
            except Exception:  # noqa: BLE001 - a broken metadata index: the records are optional
                pass
            if st.message_count == 0:
                return None, None, "summary"
            return st.message_start_time, st.message_end_time, "summary"
    return _mcap_scan(path, counts, metadata)


def _mcap_scan(path: Path, counts, metadata):
    """Count an MCAP without a summary (or with a broken one) record by record."""
    from analytics.reader import LogReader

    reader = LogReader(path, salvage=True, hashed=False)  # counts what is readable, says where it breaks
    start = end = None
    for conn, t, _ in reader.messages():
        _add(counts, conn.topic, conn.msgtype, 1)
        start = t if start is None or t < start else start
        end = t if end is None or t > end else end
    metadata.update(reader.contents.metadata)
    how = "scan (no summary)" + (f"; {reader.contents.partial_reason}" if reader.contents.partial else "")
    return start, end, how


def _ros1(path: Path, counts):
    from rosbags.rosbag1 import Reader, ReaderError

    from analytics.reader import with_suffix

    with with_suffix(path, ".bag") as target:
        try:
            with Reader(target) as reader:
                for c in reader.connections:
                    _add(counts, c.topic, c.msgtype, c.msgcount)
                if not reader.message_count:
                    return None, None, "bag index"
                return reader.start_time, reader.end_time - 1, "bag index"  # rosbags: end is exclusive
        except (ReaderError, OSError, ValueError, KeyError) as exc:
            raise InputError(
                f"{path}: unreadable ROS 1 bag index ({type(exc).__name__}: {exc}); "
                "`analyze --salvage` reads its intact chunks"
            ) from None


def _sqlite(path: Path, counts):
    try:
        con = sqlite3.connect(f"file:{path.resolve()}?mode=ro", uri=True)
        try:
            rows = con.execute(
                "SELECT t.name, t.type, count(m.id), min(m.timestamp), max(m.timestamp) FROM topics t "
                "LEFT JOIN messages m ON m.topic_id = t.id GROUP BY t.id"
            ).fetchall()
        finally:
            con.close()
    except sqlite3.Error as exc:
        raise InputError(f"{path}: not a readable rosbag2 sqlite3 storage ({exc})") from None
    starts = [r[3] for r in rows if r[3] is not None]
    for name, msgtype, n, _, _ in rows:
        _add(counts, name, msgtype, n)
    if not starts:
        return None, None, "sqlite3 tables"
    return min(starts), max(r[4] for r in rows if r[4] is not None), "sqlite3 tables"
