"""Generic ingestion of any log into DuckDB: one table per topic, flattened typed columns.

Every message type is flattened by walking its first message: nested fields become columns named
`a.b.c`, primitive arrays become LIST columns, sequences of messages a JSON text column; each row
carries `run_id` and `log_time_ns`. Catalog tables:

  runs    run_id, file, sha256 (unique), format, start/end [ns], message_count, topic_counts (JSON),
          metadata (JSON: MCAP metadata records and /dock/provenance), scenario, method, partial, ...
  topics  run_id, topic, msgtype, table_name, message_count, first_ns, last_ns

A log already in the database (same SHA-256) is not ingested again. Each run is written in one
transaction: a failure leaves the database as it was.
"""

from __future__ import annotations

import datetime as dt
import json
import operator
import re
import uuid
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import duckdb
import numpy as np
import pyarrow as pa

import sim
from analytics.reader import LogReader
from analytics.sql import ident, literal
from sim.errors import InputError, check_regular, parse_json
from sim.fixedlayout import FixedLayout

CATALOG = """
CREATE SEQUENCE IF NOT EXISTS run_ids START 1;
CREATE TABLE IF NOT EXISTS runs (
    run_id INTEGER PRIMARY KEY, file VARCHAR, sha256 VARCHAR UNIQUE, format VARCHAR,
    start_ns BIGINT, end_ns BIGINT, message_count BIGINT, topic_counts VARCHAR, metadata VARCHAR,
    scenario VARCHAR, method VARCHAR, partial BOOLEAN, partial_reason VARCHAR,
    ingested_utc VARCHAR, tool_version VARCHAR, run_uuid VARCHAR);
ALTER TABLE runs ADD COLUMN IF NOT EXISTS run_uuid VARCHAR;
UPDATE runs SET run_uuid = replace(CAST(uuid() AS VARCHAR), '-', '') WHERE run_uuid IS NULL;
CREATE TABLE IF NOT EXISTS topics (
    run_id INTEGER, topic VARCHAR, msgtype VARCHAR, table_name VARCHAR, message_count BIGINT,
    first_ns BIGINT, last_ns BIGINT);
CREATE TABLE IF NOT EXISTS tables (table_name VARCHAR PRIMARY KEY, topic VARCHAR, msgtype VARCHAR);
CREATE TABLE IF NOT EXISTS metrics (
    run_id INTEGER, name VARCHAR, value DOUBLE, unit VARCHAR, unavailable VARCHAR, computed_utc VARCHAR);
CREATE TABLE IF NOT EXISTS signal_sources (run_id INTEGER, thruster VARCHAR, source VARCHAR);
"""


def run_sql(con, sql: str, params=None) -> list:
    """Execute and fetch everything: DuckDB 2 refuses new work while a result is unread."""
    return con.execute(sql, params).fetchall() if params is not None else con.execute(sql).fetchall()


# the pool while a log is stored: batches are committed as they go, so a larger pool only caches
# (1 GB of small messages: peak 457 MB with 256 MB, 335 MB with this, equally fast)
DUCKDB_MEMORY_LIMIT = "128MB"
# once a log is stored, the metrics only read columns: a small pool hands back the pages the ingest
# cached (an 80-hour run's analyze peaked at 731 MB with 256 MB, at 570 MB with this, no slower)
DUCKDB_READ_MEMORY_LIMIT = "32MB"
DUCKDB_MAGIC = b"DUCK"  # at offset 8 of every DuckDB database file
STORAGE_COMPATIBILITY = "v1.0.0"  # the DuckDB release whose file format new databases are written in


def connect(db: str | Path, read_only: bool = False) -> duckdb.DuckDBPyConnection:
    """Open (or create) a database. A file that is not DuckDB is refused at once: DuckDB would
    otherwise try to download a reader extension for it (e.g. SQLite) from the network."""
    path = Path(db)
    stored = ""
    check_regular(path, "DuckDB database")
    if path.is_file() and path.stat().st_size > 0:
        with path.open("rb") as f:
            head = f.read(20)
        if head[8:12] != DUCKDB_MAGIC:
            raise InputError(f"{db}: not a DuckDB database (give a new file name or an existing DuckDB file)")
        stored = f", the file's storage version {int.from_bytes(head[12:20], 'little')}"
    # a new database file is written in the storage format of DuckDB 1.0 (storage version 64), which
    # every DuckDB this project allows (>= 1.1) reads, and 1.x command lines and libraries too: DuckDB
    # 2's own format cannot be opened by 1.x
    config = {
        "autoinstall_known_extensions": False,
        "autoload_known_extensions": False,
        "storage_compatibility_version": STORAGE_COMPATIBILITY,
    }
    try:
        con = duckdb.connect(str(db), read_only=read_only, config=config)
    except duckdb.Error as exc:
        raise InputError(
            f"{db}: cannot open the DuckDB database with DuckDB {duckdb.__version__}{stored} "
            f"({' '.join(str(exc).split())})"
        ) from None
    run_sql(con, "SET SESSION enable_progress_bar = false")  # its bar would go to stdout, into --json output
    # DuckDB's buffer pool would otherwise grow towards 80 % of RAM while a big log is read; it
    # spills to a temporary folder beside the database above this
    run_sql(con, f"SET memory_limit = '{DUCKDB_MEMORY_LIMIT}'")
    if not read_only:
        for stmt in filter(str.strip, CATALOG.split(";")):
            run_sql(con, stmt)
        discard_orphans(con)
    return con


def shrink_buffer_pool(con) -> None:
    """Lower the buffer pool to DUCKDB_READ_MEMORY_LIMIT (after an ingest, before the metrics)."""
    run_sql(con, f"SET memory_limit = '{DUCKDB_READ_MEMORY_LIMIT}'")


def _existing_tables(con) -> set[str]:
    return {r[0] for r in run_sql(con, "SELECT table_name FROM information_schema.tables")}


def table_names(con) -> list[str]:
    """Every topic table of the catalog."""
    return [r[0] for r in run_sql(con, "SELECT table_name FROM tables")]


def discard_orphans(con) -> None:
    """Delete topic rows of runs that never got their `runs` row (an ingest killed part-way: topic
    rows are committed batch by batch, a run exists only once its catalog row is committed)."""
    have = _existing_tables(con)
    for table in table_names(con):
        if table in have:
            run_sql(con, f"DELETE FROM {ident(table)} WHERE run_id NOT IN (SELECT run_id FROM runs)")


@contextmanager
def completing(con, result: IngestResult):
    """Finish what `ingest(..., transaction=False)` left open: commit the run's catalog rows with
    whatever the block stores (its metrics), or roll back and delete the run's topic rows."""
    try:
        yield
        con.commit()
    except BaseException:
        try:
            con.rollback()
        except duckdb.TransactionException:  # the block's own transaction already ended: keep its error
            pass
        if result.new:
            discard_run(con, result.run_id, table_names(con))
        raise


def discard_run(con, run_id: int, tables) -> None:
    """Undo a failed ingest's committed topic rows; tables it left empty are dropped."""
    have = _existing_tables(con)
    for table in sorted(set(tables) & have):
        run_sql(con, f"DELETE FROM {ident(table)} WHERE run_id = ?", [run_id])
        if not run_sql(con, f"SELECT count(*) FROM {ident(table)}")[0][0]:
            run_sql(con, f"DROP TABLE {ident(table)}")
            run_sql(con, "DELETE FROM tables WHERE table_name = ?", [table])


# --- flattening ------------------------------------------------------------------------------


def _is_msg(v) -> bool:
    return hasattr(v, "__dataclass_fields__")


def _to_plain(v):
    if _is_msg(v):
        return {k: _to_plain(getattr(v, k)) for k in v.__dataclass_fields__ if k != "__msgtype__"}
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (list, tuple)):
        return [_to_plain(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


def _json(v) -> str:
    return json.dumps(_to_plain(v))


def make_flattener(sample) -> tuple[list[str], Callable]:
    """Column names and a function message -> tuple of column values, from one sample message.
    Nested messages become dotted columns; lists of messages become one JSON text column; numeric
    arrays stay numpy (one typed list column, see _arrow_column). Reads with operator.attrgetter,
    which does the attribute walk in C (ingest calls this once per message)."""
    names, as_json = [], []

    def walk(obj, path: list[str]):
        for key in obj.__dataclass_fields__:
            if key == "__msgtype__":
                continue
            val = getattr(obj, key)
            if _is_msg(val):
                walk(val, path + [key])
                continue
            if isinstance(val, (list, tuple)) and (len(val) == 0 or _is_msg(val[0])):
                as_json.append(len(names))
            names.append(".".join(path + [key]))

    walk(sample, [])
    if not names:
        return names, lambda m: ()
    get = operator.attrgetter(*names)
    if len(names) == 1:
        plain = lambda m: (get(m),)  # noqa: E731 - attrgetter of one name returns the value itself
    else:
        plain = get
    if not as_json:
        return names, plain

    def flatten(m):
        values = list(plain(m))
        for i in as_json:
            values[i] = _json(values[i])
        return tuple(values)

    return names, flatten


def table_name_for(con, topic: str, msgtype: str) -> str:
    """A table per (topic, message type); the plain topic name when it is free."""
    base = "t_" + (re.sub(r"[^0-9A-Za-z]+", "_", topic).strip("_") or "root")
    for name in (base, f"{base}__{re.sub(r'[^0-9A-Za-z]+', '_', msgtype)}"):
        found = run_sql(con, "SELECT msgtype FROM tables WHERE table_name = ?", [name])
        row = found[0] if found else None
        if row is None:
            run_sql(con, "INSERT INTO tables VALUES (?, ?, ?)", [name, topic, msgtype])
            return name
        if row[0] == msgtype:
            return name
    raise InputError(f"topic {topic}: cannot find a table name for type {msgtype}")


@dataclass
class IngestResult:
    run_id: int
    new: bool
    message_count: int
    topic_counts: dict[str, int]
    partial: bool
    partial_reason: str
    format: str
    sha256: str
    metadata: dict

    @property
    def skipped_topics(self) -> dict[str, str]:
        """Topics that could not be decoded, with the reason (they are not in the database)."""
        return dict(self.metadata.get("skipped_topics") or {})

    @property
    def time_anomalies(self) -> dict[str, dict]:
        """Per topic: samples stamped earlier than one already received, duplicated stamps."""
        return dict(self.metadata.get("time_anomalies") or {})


class TimeOrder:
    """Stamps in arrival order that go back (below the running maximum) or repeat one, counted batch
    by batch (8 bytes per message would otherwise be held for the whole log). The signals drop the
    former and keep the last of the latter (topicmap)."""

    def __init__(self) -> None:
        self.latest: int | None = None  # the running maximum so far
        self.backwards = self.duplicates = 0
        self.max_step_back_ns = 0

    def add(self, t_ns: np.ndarray) -> None:
        if len(t_ns) == 0:
            return
        running = np.maximum.accumulate(t_ns if self.latest is None else np.r_[self.latest, t_ns])
        before = running[:-1]
        later = t_ns[1:] if self.latest is None else t_ns
        back, dup = later < before, later == before
        self.backwards += int(back.sum())
        self.duplicates += int(dup.sum())
        if back.any():
            self.max_step_back_ns = max(self.max_step_back_ns, int((before - later)[back].max()))
        self.latest = int(running[-1])

    def anomalies(self) -> dict | None:
        """None when there are none."""
        if not self.backwards and not self.duplicates:
            return None
        return {
            "backwards": self.backwards,
            "duplicates": self.duplicates,
            "max_step_back_s": self.max_step_back_ns / 1e9,
        }


def time_anomalies(t_ns: np.ndarray) -> dict | None:
    """TimeOrder's verdict on one array of stamps (arrival order)."""
    order = TimeOrder()
    order.add(np.asarray(t_ns, dtype=np.int64))
    return order.anomalies()


def _arrow_column(values, order: np.ndarray):
    """An Arrow column in time order: numpy columns as they are, Python lists typed by Arrow."""
    if isinstance(values, np.ndarray):
        return pa.array(values[order])
    values = [values[i] for i in order]
    if values and all(isinstance(v, np.ndarray) and v.ndim == 1 for v in values):
        dtypes = {v.dtype for v in values}
        if len(dtypes) == 1 and next(iter(dtypes)).kind in "biuf":  # numeric arrays: one buffer
            offsets = np.r_[0, np.cumsum([len(v) for v in values])].astype(np.int64)
            return pa.LargeListArray.from_arrays(pa.array(offsets), pa.array(np.concatenate(values)))
        values = [v.tolist() if isinstance(v, np.ndarray) else v for v in values]
    try:
        return pa.array(values)
    except (pa.ArrowInvalid, pa.ArrowTypeError, OverflowError):
        return pa.array([None if v is None else json.dumps(_to_plain(v)) for v in values], type=pa.string())


def decode_columns(reader, conn, messages: list[bytes]) -> dict[str, object]:
    """Flattened columns of one connection's messages: numpy arrays through the fixed byte layout
    when every message fits it (sim.fixedlayout), else per message through rosbags."""
    decode = reader.decoder(conn)
    sample = decode(messages[0])
    names, flatten = make_flattener(sample)
    store = reader.typestore
    try:
        serialize = store.serialize_ros1 if conn.encoding == "ros1" else store.serialize_cdr
        layout = FixedLayout(store, serialize, conn.msgtype, sample)
        fixed = layout.decode(messages)
    except (ValueError, KeyError, TypeError):
        fixed = None
    if fixed is not None:
        first = flatten(sample)
        return {
            name: fixed[name] if name in fixed else np.full(len(messages), first[k], dtype=object)
            for k, name in enumerate(names)
        }
    rows = [flatten(decode(m)) for m in messages]
    return {name: list(col) for name, col in zip(names, zip(*rows))} if names else {}


# what ingest leaves out unless asked (--include-heavy): image, point-cloud and scan types, and any
# topic whose first message is larger than HEAVY_MESSAGE_BYTES (pixels as BIGINT[] help no metric)
HEAVY_TYPES = (
    "sensor_msgs/Image",
    "sensor_msgs/CompressedImage",
    "sensor_msgs/PointCloud2",
    "sensor_msgs/PointCloud",
    "sensor_msgs/LaserScan",
    "nav_msgs/OccupancyGrid",
    "theora_image_transport/Packet",
    "foxglove_msgs/CompressedVideo",
)
HEAVY_MESSAGE_BYTES = 64 * 1024
# byte arrays above this (pixels, point-cloud data) are stored in PIECE_BYTES pieces in a side table
# <table>_bytes (run_id, arrival, field, piece, data BLOB), their length in <field>_bytes: DuckDB
# checkpoints a column a vector (2048 rows) at a time, and 2048 frames of 230 KB (470 MB) inline
# made every checkpoint of a 1 GB camera log fail under the buffer pool's limit
PIECE_BYTES = 16 * 1024
BATCH_BYTES = 8 * 1024 * 1024  # a topic's messages are decoded and stored in batches of this size ...
BATCH_MESSAGES = 20_000  # ... or of this many messages (small messages cost more as Python objects)


def is_heavy(msgtype: str, first_size: int) -> bool:
    return msgtype.replace("/msg/", "/") in HEAVY_TYPES or first_size > HEAVY_MESSAGE_BYTES


@dataclass(frozen=True)
class TopicFilter:
    """Which topics ingest keeps: --include-topic / --exclude-topic globs and --include-heavy."""

    include: tuple[str, ...] = ()  # none: every topic
    exclude: tuple[str, ...] = ()
    include_heavy: bool = False

    def reason_to_skip(self, topic: str, msgtype: str, first_size: int) -> str:
        from fnmatch import fnmatchcase

        if self.include and not any(fnmatchcase(topic, g) for g in self.include):
            return "not selected by --include-topic"
        if any(fnmatchcase(topic, g) for g in self.exclude):
            return "excluded by --exclude-topic"
        if not self.include_heavy and is_heavy(msgtype, first_size):
            return f"{msgtype}: a heavy type (images, point clouds, scans or > 64 KiB messages), skipped; --include-heavy stores it"
        return ""


class _TopicBatches:
    """One connection's messages on their way into its table: raw bytes held up to BATCH_BYTES,
    then decoded and appended (so ingest memory is bounded by a batch, not by the log)."""

    def __init__(self, conn):
        self.conn, self.raws, self.times, self.size = conn, [], [], 0
        self.count, self.t_min, self.t_max, self.table, self.pieces_table = 0, None, None, "", ""
        self.time_order = TimeOrder()

    def add(self, t: int, raw: bytes) -> bool:
        self.raws.append(raw)
        self.times.append(t)
        self.size += len(raw)
        return self.size >= BATCH_BYTES or len(self.raws) >= BATCH_MESSAGES


def ingest(
    con,
    path: str | Path,
    salvage: bool = False,
    labels: dict | None = None,
    progress=None,
    transaction: bool = True,
    topics: TopicFilter = TopicFilter(),
) -> IngestResult:
    """Ingest one log into the database (once per SHA-256), streaming: each topic is decoded and
    stored batch by batch, each batch committed (a transaction holding a whole log grew with it:
    1.8 GB for 580 MB of small messages). The run becomes visible only with its `runs` row, written
    in one transaction at the end; a failure deletes the rows already stored (and a killed process
    leaves rows that `connect` deletes). `transaction=False`: return with that transaction open
    (analyze stores the run and its metrics in it, or neither); on rollback, call discard_run."""
    reader = LogReader(path, salvage=salvage)
    c = reader.contents
    known = _known_run(con, c, transaction)
    if known is not None:
        return known

    run_id = run_sql(con, "SELECT nextval('run_ids')")[0][0]
    st = _Stream()
    began = False
    try:
        _store_topics(con, reader, run_id, topics, st, progress)
        stored = _stored_batches(path, c, st)
        metadata = _run_metadata(con, run_id, c.metadata, stored, st.skipped)
        counts, topic_counts = _message_counts(c, st)
        con.begin()
        began = True
        _write_run_rows(con, path, c, run_id, st, stored, counts, topic_counts, metadata, labels or {})
        if transaction:
            con.commit()
    except BaseException:
        if began:
            con.rollback()
        discard_run(con, run_id, {b.table for b in st.batches.values() if b.table})
        raise
    return IngestResult(
        run_id, True, st.count, topic_counts, c.partial, c.partial_reason, c.format, c.sha256, metadata
    )


def _known_run(con, c, transaction: bool) -> IngestResult | None:
    """The run already ingested from a log with this SHA-256, if any (with the transaction that
    `transaction=False` promises begun)."""
    found = run_sql(
        con,
        "SELECT run_id, message_count, topic_counts, partial, partial_reason, metadata FROM runs WHERE sha256 = ?",
        [c.sha256],
    )
    if not found:
        return None
    row = found[0]
    if not transaction:
        con.begin()
    return IngestResult(
        row[0],
        False,
        row[1],
        json.loads(row[2]),
        row[3],
        row[4] or "",
        c.format,
        c.sha256,
        json.loads(row[5]),
    )


def _stored_batches(path, c, st: _Stream) -> dict:
    """The topics stored (InputError when the log had no message, or no topic could be decoded)."""
    if st.count == 0:
        names = ", ".join(sorted({x.topic for x in c.connections.values()})) or "none"
        raise InputError(f"{path}: no messages (topics: {names})")
    stored = {cid: b for cid, b in st.batches.items() if cid not in st.dropped}
    if not stored:
        raise InputError(
            f"{path}: no topic could be decoded ({'; '.join(f'{t}: {r}' for t, r in st.skipped.items())})"
        )
    return stored


def _message_counts(c, st: _Stream) -> tuple[dict[int, int], dict[str, int]]:
    """Messages per connection (stored or dropped) and per topic name."""
    counts = {cid: st.dropped.get(cid, b.count) for cid, b in st.batches.items()} | {
        cid: n for cid, n in st.dropped.items() if cid not in st.batches
    }
    topic_counts = {conn.topic: 0 for conn in c.connections.values()}
    for cid, n in counts.items():
        topic_counts[c.connections[cid].topic] += n
    return counts, topic_counts


def _write_run_rows(con, path, c, run_id, st, stored, counts, topic_counts, metadata, labels) -> None:
    """The run's `topics` rows and its `runs` row (inside the caller's transaction)."""
    dock_meta = metadata.get("dock") or metadata.get("dock_provenance") or {}
    scenario = labels.get("scenario") or dock_meta.get("scenario") or ""
    method = labels.get("method") or dock_meta.get("method") or ""
    for cid, conn in sorted(c.connections.items()):
        b = stored.get(cid)
        table = b.table if b else ""
        run_sql(
            con,
            "INSERT INTO topics VALUES (?, ?, ?, ?, ?, ?, ?)",
            [
                run_id,
                conn.topic,
                conn.msgtype,
                table,
                counts.get(cid, 0),
                b.t_min if b else None,
                b.t_max if b else None,
            ],
        )
    run_sql(
        con,
        "INSERT INTO runs (run_id, file, sha256, format, start_ns, end_ns, message_count, topic_counts, metadata, "
        "scenario, method, partial, partial_reason, ingested_utc, tool_version, run_uuid) "
        "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
        [
            run_id,
            str(Path(path).resolve()),
            c.sha256,
            c.format,
            int(st.start_ns),
            int(st.end_ns),
            st.count,
            json.dumps(topic_counts),
            json.dumps(metadata, default=str),
            scenario,
            method,
            c.partial,
            c.partial_reason,
            dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
            sim.__version__,
            uuid.uuid4().hex,  # the run's id outside this database (Parquet partitions, CSV names)
        ],
    )


@dataclass
class _Stream:
    """What one pass over a log's messages leaves: per connection its batches (stored topics) or
    its count of dropped messages (skipped topics, with the reason), and the log's span."""

    batches: dict[int, _TopicBatches] = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)  # topic -> why it is not stored
    dropped: dict[int, int] = field(default_factory=dict)  # connection id -> messages not stored
    count: int = 0
    start_ns: int | None = None
    end_ns: int | None = None


def _store_topics(con, reader, run_id: int, topics: TopicFilter, st: _Stream, progress) -> None:
    """Stream the log's messages into their topic tables, batch by batch (committed as they go)."""
    for conn, t, raw in reader.messages():
        st.count += 1
        st.start_ns = t if st.start_ns is None or t < st.start_ns else st.start_ns
        st.end_ns = t if st.end_ns is None or t > st.end_ns else st.end_ns
        if progress and st.count % 50000 == 0:
            progress(st.count)
        if conn.id in st.dropped:
            st.dropped[conn.id] += 1
            continue
        b = st.batches.get(conn.id)
        if b is None:
            why = topics.reason_to_skip(conn.topic, conn.msgtype, len(raw))
            if why:
                st.skipped[conn.topic], st.dropped[conn.id] = why, 1
                continue
            b = st.batches[conn.id] = _TopicBatches(conn)
        if b.add(t, raw):
            _flush(con, reader, run_id, b, st.skipped, st.dropped)
    for b in list(st.batches.values()):
        if b.conn.id not in st.dropped:
            _flush(con, reader, run_id, b, st.skipped, st.dropped)


def _run_metadata(con, run_id: int, log_metadata: dict, stored: dict, skipped: dict) -> dict:
    """The run's metadata: the log's records, the skipped topics, the time anomalies per topic and
    the /dock/provenance record (ROS 1 bags have no metadata records)."""
    metadata = dict(log_metadata)
    if skipped:
        metadata["skipped_topics"] = skipped
    anomalies = {}
    for b in stored.values():
        found = b.time_order.anomalies()
        if found:
            anomalies[b.conn.topic] = found
    if anomalies:
        metadata["time_anomalies"] = anomalies
    prov = next((b for b in stored.values() if b.conn.topic == "/dock/provenance"), None)
    if prov is not None and prov.table:
        try:
            text = run_sql(
                con,
                f"SELECT data FROM {ident(prov.table)} WHERE run_id = ? ORDER BY arrival LIMIT 1",
                [run_id],
            )[0][0]
            metadata["dock_provenance"] = parse_json(text, "/dock/provenance")
        except (InputError, IndexError, TypeError, duckdb.Error):
            pass  # a log's own provenance that does not parse is left out, the log is still read
    return metadata


def _flush(con, reader, run_id: int, b: _TopicBatches, skipped: dict, dropped: dict) -> None:
    """Decode a topic's held messages and append them to its table (a topic that cannot be
    decoded is skipped, with the reason, and whatever it had stored removed)."""
    if not b.raws:
        return
    conn = b.conn
    t_ns = np.asarray(b.times, dtype=np.int64)
    try:
        columns = decode_columns(reader, conn, b.raws)
        order = np.argsort(t_ns, kind="stable")
        arrays = {
            "run_id": pa.array(np.full(len(t_ns), run_id, dtype=np.int32)),
            "log_time_ns": pa.array(t_ns[order]),
            "arrival": pa.array(b.count + order.astype(np.int64)),  # the order the log holds them in
        }
        pieces = {}
        for name, col in columns.items():
            if _is_byte_column(col):
                pieces[name] = [col[i] for i in order]
                arrays[f"{name}_bytes"] = pa.array(np.array([len(v) for v in pieces[name]], dtype=np.int64))
            else:
                arrays[name] = _arrow_column(col, order)
        data = pa.table(arrays)
        piece_data = _byte_pieces(run_id, b.count + order, pieces) if pieces else None
    except Exception as exc:  # noqa: BLE001 - what cannot be decoded is skipped and listed, the rest analysed
        skipped[conn.topic] = (
            " ".join(str(exc).split())
            if isinstance(exc, InputError)
            else (f"{conn.msgtype}: cannot be decoded ({type(exc).__name__}: {' '.join(str(exc).split())})")
        )
        for table in filter(None, (b.table, b.pieces_table)):
            run_sql(con, f"DELETE FROM {ident(table)} WHERE run_id = ?", [run_id])
        dropped[conn.id] = b.count + len(t_ns)
    else:  # storing is not guarded: a database error aborts the ingest (and its transaction)
        if not b.table:
            b.table = table_name_for(con, conn.topic, conn.msgtype)
        _append(con, b.table, data)
        if piece_data is not None:
            if not b.pieces_table:
                b.pieces_table = table_name_for(con, f"{conn.topic}/bytes", conn.msgtype)
            _append(con, b.pieces_table, piece_data)
        b.time_order.add(t_ns)
        b.t_min = int(t_ns.min()) if b.t_min is None else min(b.t_min, int(t_ns.min()))
        b.t_max = int(t_ns.max()) if b.t_max is None else max(b.t_max, int(t_ns.max()))
    b.count += len(t_ns)
    b.raws, b.times, b.size = [], [], 0


def _is_byte_column(values) -> bool:
    """A column of uint8 arrays of which one exceeds PIECE_BYTES (frames, point-cloud data)."""
    return (
        isinstance(values, list)
        and bool(values)
        and all(isinstance(v, np.ndarray) and v.dtype == np.uint8 and v.ndim == 1 for v in values)
        and max(len(v) for v in values) > PIECE_BYTES
    )


def _byte_pieces(run_id: int, arrivals: np.ndarray, columns: dict[str, list[np.ndarray]]) -> pa.Table:
    """The side-table rows of byte columns (messages in time order, `arrivals` their arrival
    indices, as in the topic table): each message's bytes cut into PIECE_BYTES pieces, with the
    arrival index, the field name and the piece number."""
    parts = []
    for name, values in columns.items():
        sizes = np.array([len(v) for v in values], dtype=np.int64)
        n_pieces = np.maximum(-(-sizes // PIECE_BYTES), 1)  # an empty array keeps one empty piece
        message = np.repeat(np.arange(len(values)), n_pieces)
        piece = np.arange(n_pieces.sum()) - np.repeat(np.cumsum(n_pieces) - n_pieces, n_pieces)
        starts = np.r_[0, np.cumsum(sizes)[:-1]]
        lo = starts[message] + piece * PIECE_BYTES
        hi = np.minimum(lo + PIECE_BYTES, (starts + sizes)[message])
        offsets = np.r_[lo, hi[-1]] if len(lo) else np.zeros(1, dtype=np.int64)
        # pieces are consecutive slices of one buffer, so their offsets are the cut points
        blob = pa.LargeBinaryArray.from_buffers(
            pa.large_binary(),
            len(lo),
            [None, pa.py_buffer(offsets.astype(np.int64)), pa.py_buffer(np.concatenate(values))],
        )
        parts.append(
            pa.table(
                {
                    "run_id": pa.array(np.full(len(lo), run_id, dtype=np.int32)),
                    "arrival": pa.array(np.asarray(arrivals, dtype=np.int64)[message]),
                    "field": pa.array([name] * len(lo), type=pa.string()),
                    "piece": pa.array(piece.astype(np.int32)),
                    "data": blob,
                }
            )
        )
    return pa.concat_tables(parts)


def _append(con, table: str, data: pa.Table) -> None:
    con.register("incoming", data)
    try:
        exists = run_sql(con, "SELECT count(*) FROM information_schema.tables WHERE table_name = ?", [table])[
            0
        ][0]
        if not exists:
            run_sql(con, f"CREATE TABLE {ident(table)} AS SELECT * FROM incoming")
            return
        have = {
            r[0]
            for r in run_sql(
                con, "SELECT column_name FROM information_schema.columns WHERE table_name = ?", [table]
            )
        }
        for f in data.schema:
            if f.name not in have:
                typ = run_sql(con, f"SELECT typeof({ident(f.name)}) FROM incoming LIMIT 1")[0][0]
                run_sql(con, f"ALTER TABLE {ident(table)} ADD COLUMN {ident(f.name)} {typ}")
        run_sql(con, f"INSERT INTO {ident(table)} BY NAME SELECT * FROM incoming")
    finally:
        con.unregister("incoming")


def export_parquet(con, run_id: int, out_dir: str | Path, topic_map=None) -> list[Path]:
    """One Parquet file per topic of a run, partitioned by the run's globally unique id (Hive
    style), so the exports of many runs, from any number of databases, accumulate in one folder:
    DIR/<table>/run_uuid=<uuid>/data.parquet (read them all back with DuckDB's
    read_parquet('DIR/*/*/*.parquet', hive_partitioning = true)); a re-export of a run replaces
    only its own files. A field the topic map gives a unit is exported with it in its name
    (`data` of an azimuth topic as `data_deg`, `twist.linear.x` as `twist.linear.x_mps`)."""
    from analytics.topicmap import load_topic_map

    tmap = topic_map or load_topic_map()
    run_uuid = run_sql(con, "SELECT run_uuid FROM runs WHERE run_id = ?", [run_id])[0][0]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for topic, table in run_sql(
        con,
        "SELECT topic, table_name FROM topics WHERE run_id = ? AND message_count > 0 AND table_name <> '' ORDER BY topic",
        [run_id],
    ):
        pieces = run_sql(con, "SELECT table_name FROM tables WHERE topic = ?", [f"{topic}/bytes"])
        for name, order in [(table, "log_time_ns")] + [(p, "arrival, field, piece") for (p,) in pieces]:
            target = out / name[2:] / f"run_uuid={run_uuid}" / "data.parquet"
            target.parent.mkdir(parents=True, exist_ok=True)
            cols = [c for (c,) in run_sql(con, "SELECT column_name FROM information_schema.columns "
                                          "WHERE table_name = ? ORDER BY ordinal_position", [name]) if c != "run_id"]  # fmt: skip
            units = _field_units(tmap, topic, cols) if name == table else {}
            select = ", ".join(
                f"{ident(c)} AS {ident(c + '_' + units[c])}" if c in units else ident(c) for c in cols
            )
            run_sql(
                con,
                f"COPY (SELECT {select} FROM {ident(name)} WHERE run_id = {int(run_id)} "
                f"ORDER BY {order}) TO {literal(target.as_posix())} (FORMAT PARQUET)",
            )
            written.append(target)
    return written


UNIT_SLUGS = {"m": "m", "rad": "rad", "deg": "deg", "m/s": "mps", "rad/s": "radps", "N": "N", "N m": "Nm",
              "V": "V", "A": "A", "W": "W", "rpm": "rpm", "%": "pct"}  # fmt: skip
# the SI units of standard ROS message fields (REP 103), by the field path's ending, for the fields no
# topic map entry names: every linear and angular part of a twist, every force and torque of a wrench
STANDARD_FIELDS = (("twist.linear.", "mps"), ("twist.angular.", "radps"), ("force.", "N"), ("torque.", "Nm"),
                   ("pose.position.", "m"))  # fmt: skip
# the project's own NorthEastHeading topics (docs/design.md §6): north, east and heading per topic
NORTH_EAST_HEADING = {
    "/guidance/reference/velocity": ("mps", "radps"),
    "/guidance/reference/acceleration": ("mps2", "radps2"),
    "/guidance/reference/pose": ("m", "rad"),
    "/guidance/waypoint": ("m", "rad"),
}


def _field_units(tmap, topic: str, columns=()) -> dict[str, str]:
    """Field path -> unit slug of the topic's fields: those the topic map names with a unit (a
    transformed field, such as a quaternion, keeps its message name), then the standard ROS fields
    (STANDARD_FIELDS) and the project's north/east/heading topics among `columns`."""
    units = _mapped_units(tmap, topic)
    for c in columns:
        if c in units:
            continue
        for start, slug in STANDARD_FIELDS:
            if start in c and c.rsplit(".", 1)[-1] in ("x", "y", "z"):
                units[c] = slug
        if topic in NORTH_EAST_HEADING and c in ("north", "east", "heading"):
            units[c] = NORTH_EAST_HEADING[topic][1 if c == "heading" else 0]
    return units


def _mapped_units(tmap, topic: str) -> dict[str, str]:
    specs = list(tmap.signals.values())
    specs += [s.for_thruster(i) for s in tmap.thruster_signals.values() for i in range(17)]
    units = {}
    for spec in specs:
        if spec.topic == topic and spec.unit in UNIT_SLUGS and not spec.transform:
            for f in (spec.field, *spec.fallbacks):
                units[f] = UNIT_SLUGS[spec.unit]
    return units
