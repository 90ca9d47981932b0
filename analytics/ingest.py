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
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import duckdb
import numpy as np
import pyarrow as pa

import sim
from analytics.reader import LogReader
from analytics.sql import ident, literal
from sim.errors import InputError
from sim.fixedlayout import FixedLayout

CATALOG = """
CREATE SEQUENCE IF NOT EXISTS run_ids START 1;
CREATE TABLE IF NOT EXISTS runs (
    run_id INTEGER PRIMARY KEY, file VARCHAR, sha256 VARCHAR UNIQUE, format VARCHAR,
    start_ns BIGINT, end_ns BIGINT, message_count BIGINT, topic_counts VARCHAR, metadata VARCHAR,
    scenario VARCHAR, method VARCHAR, partial BOOLEAN, partial_reason VARCHAR,
    ingested_utc VARCHAR, tool_version VARCHAR);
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


DUCKDB_MAGIC = b"DUCK"  # at offset 8 of every DuckDB database file


def connect(db: str | Path, read_only: bool = False) -> duckdb.DuckDBPyConnection:
    """Open (or create) a database. A file that is not DuckDB is refused at once: DuckDB would
    otherwise try to download a reader extension for it (e.g. SQLite) from the network."""
    path = Path(db)
    if path.is_file() and path.stat().st_size > 0:
        with path.open("rb") as f:
            head = f.read(16)
        if head[8:12] != DUCKDB_MAGIC:
            raise InputError(f"{db}: not a DuckDB database (give a new file name or an existing DuckDB file)")
    config = {"autoinstall_known_extensions": False, "autoload_known_extensions": False}
    try:
        con = duckdb.connect(str(db), read_only=read_only, config=config)
    except duckdb.Error as exc:
        raise InputError(f"{db}: cannot open the DuckDB database ({' '.join(str(exc).split())})") from None
    if not read_only:
        for stmt in filter(str.strip, CATALOG.split(";")):
            run_sql(con, stmt)
    return con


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
    """Column names and a function message -> tuple of column values, from one sample message."""
    names, exprs = [], []

    def walk(obj, path: list[str]):
        for key in obj.__dataclass_fields__:
            if key == "__msgtype__":
                continue
            val = getattr(obj, key)
            p = path + [key]
            access = "m." + ".".join(p)
            if _is_msg(val):
                walk(val, p)
                continue
            names.append(".".join(p))
            if isinstance(val, np.ndarray):
                exprs.append(f"{access}.tolist()")
            elif isinstance(val, (list, tuple)) and (len(val) == 0 or _is_msg(val[0])):
                exprs.append(f"_json({access})")
            else:
                exprs.append(access)

    walk(sample, [])
    code = "lambda m: (" + "".join(e + ", " for e in exprs) + ")"
    return names, eval(code, {"_json": _json})  # noqa: S307 - generated from field names only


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


def time_anomalies(t_ns: np.ndarray) -> dict | None:
    """Stamps in arrival order that go back (below the running maximum) or repeat one; None when
    there are none. The signals drop the former and keep the last of the latter (topicmap)."""
    if len(t_ns) < 2:
        return None
    before = np.maximum.accumulate(t_ns)[:-1]
    later = t_ns[1:]
    back, dup = later < before, later == before
    if not back.any() and not dup.any():
        return None
    return {
        "backwards": int(back.sum()),
        "duplicates": int(dup.sum()),
        "max_step_back_s": float((before - later)[back].max() / 1e9) if back.any() else 0.0,
    }


def _arrow_column(values, order: np.ndarray):
    """An Arrow column in time order: numpy columns as they are, Python lists typed by Arrow."""
    if isinstance(values, np.ndarray):
        return pa.array(values[order])
    values = [values[i] for i in order]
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
        return {name: fixed[name] if name in fixed else np.full(len(messages), first[k], dtype=object)
                for k, name in enumerate(names)}  # fmt: skip
    rows = [flatten(decode(m)) for m in messages]
    return {name: list(col) for name, col in zip(names, zip(*rows))} if names else {}


def ingest(
    con,
    path: str | Path,
    salvage: bool = False,
    labels: dict | None = None,
    progress=None,
    transaction: bool = True,
) -> IngestResult:
    """Ingest one log into the database (once per SHA-256). `transaction=False`: the caller holds
    the transaction (analyze stores the run and its metrics in one, or neither)."""
    reader = LogReader(path, salvage=salvage)
    c = reader.contents
    found = run_sql(
        con,
        "SELECT run_id, message_count, topic_counts, partial, partial_reason, metadata FROM runs WHERE sha256 = ?",
        [c.sha256],
    )
    if found:
        row = found[0]
        return IngestResult(row[0], False, row[1], json.loads(row[2]), row[3], row[4] or "", c.format, c.sha256,
                            json.loads(row[5]))  # fmt: skip

    raws: dict[int, list[bytes]] = {}
    times: dict[int, list[int]] = {}
    count = 0
    for conn, t, raw in reader.messages():
        if conn.id not in raws:
            raws[conn.id], times[conn.id] = [], []
        raws[conn.id].append(raw)
        times[conn.id].append(t)
        count += 1
        if progress and count % 50000 == 0:
            progress(count)
    if count == 0:
        topics = ", ".join(sorted({x.topic for x in c.connections.values()})) or "none"
        raise InputError(f"{path}: no messages (topics: {topics})")
    columns, skipped = {}, {}
    for cid, msgs in raws.items():
        conn = c.connections[cid]
        try:
            columns[cid] = decode_columns(reader, conn, msgs)
        except Exception as exc:  # noqa: BLE001 - what cannot be decoded is skipped and listed, the rest analysed
            skipped[conn.topic] = " ".join(str(exc).split()) if isinstance(exc, InputError) else (
                f"{conn.msgtype}: cannot be decoded ({type(exc).__name__}: {' '.join(str(exc).split())})")  # fmt: skip
    raws.clear()
    if not columns:
        raise InputError(
            f"{path}: no topic could be decoded ({'; '.join(f'{t}: {r}' for t, r in skipped.items())})"
        )

    metadata = dict(c.metadata)
    if skipped:
        metadata["skipped_topics"] = skipped
    anomalies = {}
    for cid, ts in times.items():
        found_anomaly = time_anomalies(np.asarray(ts, dtype=np.int64))
        if found_anomaly:
            anomalies[c.connections[cid].topic] = found_anomaly
    if anomalies:
        metadata["time_anomalies"] = anomalies
    topic_counts = {conn.topic: 0 for conn in c.connections.values()}
    for cid, ts in times.items():
        topic_counts[c.connections[cid].topic] += len(ts)
    prov = next((cid for cid, conn in c.connections.items() if conn.topic == "/dock/provenance"), None)
    if prov is not None and columns.get(prov):
        try:
            metadata["dock_provenance"] = json.loads(columns[prov]["data"][0])
        except (json.JSONDecodeError, IndexError, TypeError):
            pass
    labels = labels or {}
    dock_meta = metadata.get("dock") or metadata.get("dock_provenance") or {}
    scenario = labels.get("scenario") or dock_meta.get("scenario") or ""
    method = labels.get("method") or dock_meta.get("method") or ""
    all_t = [ts for ts in times.values() if ts]
    start_ns, end_ns = min(min(ts) for ts in all_t), max(max(ts) for ts in all_t)

    if transaction:
        con.begin()
    try:
        run_id = run_sql(con, "SELECT nextval('run_ids')")[0][0]
        for cid, conn in sorted(c.connections.items()):
            n = len(times.get(cid, []))
            table = table_name_for(con, conn.topic, conn.msgtype) if n and cid in columns else ""
            if table:
                t_ns = np.asarray(times[cid], dtype=np.int64)
                order = np.argsort(t_ns, kind="stable")
                arrays = {
                    "run_id": pa.array(np.full(n, run_id, dtype=np.int32)),
                    "log_time_ns": pa.array(t_ns[order]),
                    "arrival": pa.array(order.astype(np.int64)),  # the order the log holds them in
                }
                for name, col in columns[cid].items():
                    arrays[name] = _arrow_column(col, order)
                _append(con, table, pa.table(arrays))
            run_sql(
                con,
                "INSERT INTO topics VALUES (?, ?, ?, ?, ?, ?, ?)",
                [run_id, conn.topic, conn.msgtype, table, n,
                 min(times[cid]) if n else None, max(times[cid]) if n else None],
            )  # fmt: skip
        run_sql(
            con,
            "INSERT INTO runs VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            [run_id, str(Path(path).resolve()), c.sha256, c.format, int(start_ns), int(end_ns), count,
             json.dumps(topic_counts), json.dumps(metadata, default=str), scenario, method, c.partial,
             c.partial_reason, dt.datetime.now(dt.UTC).isoformat(timespec="seconds"), sim.__version__],
        )  # fmt: skip
        if transaction:
            con.commit()
    except BaseException:
        if transaction:
            con.rollback()
        raise
    return IngestResult(
        run_id, True, count, topic_counts, c.partial, c.partial_reason, c.format, c.sha256, metadata
    )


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


def export_parquet(con, run_id: int, out_dir: str | Path) -> list[Path]:
    """One Parquet file per topic of a run."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for _topic, table in run_sql(
        con,
        "SELECT topic, table_name FROM topics WHERE run_id = ? AND message_count > 0 ORDER BY topic",
        [run_id],
    ):
        target = out / f"{table[2:]}.parquet"
        run_sql(con, f"COPY (SELECT * FROM {ident(table)} WHERE run_id = {int(run_id)} ORDER BY log_time_ns) "
                    f"TO {literal(target.as_posix())} (FORMAT PARQUET)")  # fmt: skip
        written.append(target)
    return written
