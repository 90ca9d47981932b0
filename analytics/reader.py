"""One reader for every common log container, detected by content, never by extension.

- ROS 2 MCAP files, any valid variant: read with the `mcap` library's indexed reader when the summary
  and indexes can be used, else streamed record by record (chunked or not, any compression, with or
  without summary). A file that breaks part-way raises `TruncatedLog` with what was read and where.
- rosbag2 directories: the storage files themselves (sqlite3 or MCAP, found by content) are read;
  metadata.yaml is never trusted alone (its QoS text can differ from the storage's, which makes
  readers that match on it yield nothing).
- ROS 1 bags (uncompressed, bz2, lz4, chunks in any time order), read with rosbags.

Messages are deserialised by a rosbags typestore built from the definitions inside the log (as
rosbags' AnyReader does); connections without definitions fall back to the ROS 2 Humble types.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

from sim.errors import InputError

MCAP_MAGIC = b"\x89MCAP0\r\n"
BAG_MAGIC = b"#ROSBAG V2.0\n"
SQLITE_MAGIC = b"SQLite format 3\x00"


class TruncatedLog(InputError):
    """The log breaks part-way; `messages_read` were readable before `where`."""

    def __init__(self, message: str, messages_read: int, where: str):
        super().__init__(message)
        self.messages_read = messages_read
        self.where = where


@dataclass
class Connection:
    id: int
    topic: str
    msgtype: str
    msgdef: str  # message definition text ("" when the log has none)
    msgdef_format: str  # "msg", "idl" or ""
    encoding: str  # "cdr" or "ros1"


@dataclass
class LogContents:
    """What a reader found: the files, their format, connections, metadata and messages."""

    path: Path
    format: str  # mcap | rosbag2-mcap | rosbag2-sqlite3 | ros1-bag
    storage_files: list[Path]
    sha256: str
    connections: dict[int, Connection] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    partial: bool = False
    partial_reason: str = ""


def sniff(path: Path) -> str:
    """'mcap', 'bag', 'sqlite' or 'unknown' from the first bytes of a file."""
    with open(path, "rb") as fh:
        head = fh.read(16)
    if head.startswith(MCAP_MAGIC):
        return "mcap"
    if head.startswith(BAG_MAGIC):
        return "bag"
    if head.startswith(SQLITE_MAGIC):
        return "sqlite"
    return "unknown"


def sha256_of(paths: list[Path]) -> str:
    h = hashlib.sha256()
    for p in sorted(paths):
        with open(p, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
    return h.hexdigest()


class LogReader:
    """Open a log by content. `messages()` yields (connection, log_time_ns, raw bytes)."""

    def __init__(self, path: str | Path, salvage: bool = False):
        self.path = Path(path)
        self.salvage = salvage
        if not self.path.exists():
            raise InputError(f"{self.path}: no such file or directory")
        if self.path.is_dir():
            files = [p for p in sorted(self.path.iterdir()) if p.is_file() and sniff(p) in ("mcap", "sqlite")]
            if not files:
                raise InputError(
                    f"{self.path}: a directory without any MCAP or sqlite3 storage file (not a rosbag2)"
                )
            kinds = {sniff(p) for p in files}
            if len(kinds) > 1:
                raise InputError(f"{self.path}: mixes MCAP and sqlite3 storage files")
            fmt = "rosbag2-mcap" if kinds == {"mcap"} else "rosbag2-sqlite3"
        else:
            kind = sniff(self.path)
            if kind == "unknown":
                raise InputError(
                    f"{self.path}: not a log (neither MCAP, ROS 1 bag, nor sqlite3 rosbag2 storage)"
                )
            files = [self.path]
            fmt = {"mcap": "mcap", "bag": "ros1-bag", "sqlite": "rosbag2-sqlite3"}[kind]
        self.contents = LogContents(self.path, fmt, files, sha256_of(files))
        self._typestore = None
        self.broken: dict[str, str] = {}
        self._schemas: dict = {}  # (file, schema id) -> MCAP schema record

    # --- messages ----------------------------------------------------------------------------

    def messages(self) -> Iterator[tuple[Connection, int, bytes]]:
        fmt = self.contents.format
        if fmt in ("mcap", "rosbag2-mcap"):
            for offset, f in enumerate(self.contents.storage_files):
                yield from self._mcap_messages(f, id_offset=offset * 100_000)
        else:
            for offset, f in enumerate(self.contents.storage_files):
                yield from self._rosbags_messages(f, ros1=(fmt == "ros1-bag"), id_offset=offset * 100_000)

    def _add_connection(self, conn: Connection) -> None:
        self.contents.connections[conn.id] = conn
        self._typestore = None

    def _mcap_messages(self, path: Path, id_offset: int):
        """Three ways, fastest first: rosbags' MCAP storage reader (needs a summary and chunk
        indexes), the `mcap` library's indexed reader, and streaming record by record, which reads
        every valid variant and says where a broken file breaks. Chunk and data-section CRCs are
        checked first (none of those readers does): a corrupt chunk is exit 2 naming its offset, or,
        with --salvage, skipped and counted (the run is then partial)."""
        from mcap.reader import make_reader

        bad = mcap_crc_errors(path)
        if bad:
            listed = "; ".join(bad[:3]) + (f"; {len(bad) - 3} more" if len(bad) > 3 else "")
            if not self.salvage:
                raise InputError(
                    f"{path}: corrupt data, CRC check failed: {listed}; --salvage skips corrupt chunks"
                )
            self.contents.partial = True
            self.contents.partial_reason = (
                f"{path}: {len(bad)} CRC error(s), corrupt chunks skipped: {listed}"
            )
            yield from self._mcap_stream(path, id_offset, skip_corrupt=True)
            return
        fast = self._rosbags_mcap(path, id_offset)
        if fast is not None:
            yield from fast
            return
        with open(path, "rb") as fh:
            try:
                reader = make_reader(fh)
                summary = reader.get_summary()
                usable = summary is not None and summary.chunk_indexes and summary.channels
                if usable:
                    for schema in summary.schemas.values():
                        self._schemas[(path, schema.id)] = schema
                    for ch in summary.channels.values():
                        self._mcap_channel(path, ch, id_offset)
                    messages = []
                    for _, ch, msg in reader.iter_messages(log_time_order=False):
                        messages.append(
                            (self.contents.connections[ch.id + id_offset], msg.log_time, msg.data)
                        )
                    self._mcap_metadata(reader)
                    yield from messages
                    return
            except Exception:  # noqa: BLE001 - McapError, a zstd/lz4 error, a bad index: stream instead
                pass  # fall through to streaming
        yield from self._mcap_stream(path, id_offset)

    def _rosbags_mcap(self, path: Path, id_offset: int):
        """All messages via rosbags, or None when rosbags cannot read this variant."""
        from mcap.reader import make_reader
        from rosbags.rosbag2 import Reader as Reader2

        try:
            with open(path, "rb") as fh:  # rosbags needs a summary: check before trusting it
                summary = make_reader(fh).get_summary()
                if summary is None or not summary.chunk_indexes or not summary.statistics:
                    return None
                if summary.statistics.message_count != sum(
                    summary.statistics.channel_message_counts.values()
                ):
                    return None
                expected = summary.statistics.message_count
                self._mcap_metadata(make_reader(fh))
            with tempfile.TemporaryDirectory() as tmp:
                target = path
                if path.suffix != ".mcap":  # rosbags picks its storage plugin by suffix
                    target = Path(tmp) / "storage.mcap"
                    target.symlink_to(path.resolve())
                with Reader2(target) as reader:
                    conns = {}
                    for c in reader.connections:
                        conn = Connection(c.id + id_offset, c.topic, c.msgtype, c.msgdef.data,
                                          c.msgdef.format.name.lower().replace("none", ""), "cdr")  # fmt: skip
                        self._add_connection(conn)
                        conns[c.id] = conn
                    out = [(conns[c.id], t, bytes(raw)) for c, t, raw in reader.messages()]
            if len(out) != expected:
                return None
            return out
        except Exception:  # noqa: BLE001 - any failure here only means: use the other readers
            for cid in [k for k in self.contents.connections if id_offset <= k < id_offset + 100_000]:
                del self.contents.connections[cid]
            return None

    def _mcap_channel(self, path, ch, id_offset: int) -> None:
        schema = self._schemas.get((path, ch.schema_id))
        name = schema.name if schema else ch.topic
        enc = (schema.encoding if schema else "") or ""
        text = schema.data.decode(errors="replace") if schema else ""
        fmt = {"ros2msg": "msg", "ros2idl": "idl", "ros1msg": "msg"}.get(enc, "")
        self._add_connection(
            Connection(ch.id + id_offset, ch.topic, _norm_type(name), text, fmt,
                       "ros1" if ch.message_encoding == "ros1" else "cdr")
        )  # fmt: skip

    def _mcap_metadata(self, reader) -> None:
        try:
            for m in reader.iter_metadata():
                self.contents.metadata[m.name] = dict(m.metadata)
        except Exception:  # noqa: BLE001 - metadata is optional; a broken index must not stop the read
            pass

    def _mcap_stream(self, path: Path, id_offset: int, skip_corrupt: bool = False):
        from mcap import records
        from mcap.stream_reader import StreamReader

        count = 0
        with open(path, "rb") as fh:
            try:
                stream = StreamReader(fh, skip_magic=False, emit_chunks=skip_corrupt).records
                for rec in _chunks_broken_up(stream) if skip_corrupt else stream:
                    if isinstance(rec, records.Schema):
                        self._schemas[(path, rec.id)] = rec
                    elif isinstance(rec, records.Channel):
                        if rec.id + id_offset not in self.contents.connections:
                            self._mcap_channel(path, rec, id_offset)
                    elif isinstance(rec, records.Message):
                        conn = self.contents.connections.get(rec.channel_id + id_offset)
                        if conn is None:
                            raise ValueError(f"message on unknown channel {rec.channel_id}")
                        count += 1
                        yield conn, rec.log_time, rec.data
                    elif isinstance(rec, records.Metadata):
                        self.contents.metadata[rec.name] = dict(rec.metadata)
            except Exception as exc:  # noqa: BLE001 - any decoding failure means the file is broken
                where = f"byte {fh.tell()} of {os.path.getsize(path)}"
                reason = f"{path}: truncated or corrupt after {count} messages at {where} ({type(exc).__name__}: {exc})"
                if not self.salvage:
                    raise TruncatedLog(
                        reason + "; --salvage ingests the readable part", count, where
                    ) from None
                self.contents.partial, self.contents.partial_reason = True, reason

    def _rosbags_messages(self, path: Path, ros1: bool, id_offset: int):
        from rosbags.rosbag1 import Reader as Reader1
        from rosbags.rosbag1 import ReaderError as ReaderError1
        from rosbags.rosbag2 import Reader as Reader2
        from rosbags.rosbag2 import ReaderError as ReaderError2

        suffix = ".bag" if ros1 else ".db3"
        with tempfile.TemporaryDirectory() as tmp:
            target = path
            if path.suffix != suffix:  # rosbags picks its storage plugin by suffix: give it one
                target = Path(tmp) / f"storage{suffix}"
                target.symlink_to(path.resolve())
            try:
                reader = Reader1(target) if ros1 else Reader2(target)
                with reader:
                    ids = {}
                    for k, c in enumerate(reader.connections):
                        fmt = c.msgdef.format.name.lower() if hasattr(c.msgdef, "format") else "msg"
                        text = c.msgdef.data if hasattr(c.msgdef, "data") else str(c.msgdef)
                        conn = Connection(k + id_offset, c.topic, c.msgtype, text, "" if fmt == "none" else fmt,
                                          "ros1" if ros1 else "cdr")  # fmt: skip
                        self._add_connection(conn)
                        ids[id(c)] = conn
                    by_key = {(c.topic, c.msgtype, c.id): ids[id(c)] for c in reader.connections}
                    count = 0
                    for c, t, raw in reader.messages():
                        count += 1
                        yield by_key[(c.topic, c.msgtype, c.id)], t, bytes(raw)
            except (ReaderError1, ReaderError2, OSError, ValueError, KeyError) as exc:
                kind = "ROS 1 bag" if ros1 else "sqlite3 storage"
                raise InputError(f"{path}: unreadable {kind} ({type(exc).__name__}: {exc})") from None

    # --- decoding ----------------------------------------------------------------------------

    @property
    def typestore(self):
        """A typestore of the ROS 2 defaults overridden by the log's own definitions; a definition
        that does not parse or does not resolve is left out (its topic is then skipped, with the
        reason in `broken`), so one bad definition never stops the rest of the log."""
        if self._typestore is None:
            store = get_typestore(Stores.EMPTY)  # the log's own definitions win over the defaults
            known = dict(get_typestore(Stores.ROS2_HUMBLE).fielddefs)
            own: dict = {}
            self.broken: dict[str, str] = {}
            for c in self.contents.connections.values():
                if not c.msgdef or c.msgtype in own:
                    continue
                try:
                    types = (
                        get_types_from_idl(c.msgdef)
                        if c.msgdef_format == "idl"
                        else get_types_from_msg(c.msgdef, c.msgtype)
                    )
                    get_typestore(Stores.EMPTY).register({**known, **own, **types})  # resolves?
                except Exception as exc:  # noqa: BLE001 - a broken definition: skip it, say why
                    self.broken[c.msgtype] = (
                        f"its message definition does not parse ({type(exc).__name__}: {exc})"
                    )
                    continue
                own.update(types)
            store.register({**known, **own})
            self._typestore = store
        return self._typestore

    def decoder(self, conn: Connection):
        """A function raw bytes -> message object for this connection."""
        store = self.typestore
        if conn.msgtype in self.broken:
            raise InputError(f"{conn.msgtype}: {self.broken[conn.msgtype]}")
        if conn.msgtype not in store.fielddefs:
            raise InputError(
                f"no definition for message type {conn.msgtype} (encoding {conn.encoding or 'none'})"
            )
        if conn.encoding == "ros1":
            return lambda raw: store.deserialize_ros1(raw, conn.msgtype)
        return lambda raw: store.deserialize_cdr(raw, conn.msgtype)


def _chunks_broken_up(stream):
    """The records of a stream read with emit_chunks=True, each chunk broken up into its records;
    a chunk whose CRC or compression is corrupt is left out (mcap_crc_errors has named it)."""
    from mcap import records
    from mcap.stream_reader import breakup_chunk

    for rec in stream:
        if isinstance(rec, records.Chunk):
            try:
                yield from breakup_chunk(rec, validate_crc=True)
            except Exception:  # noqa: BLE001 - CRC mismatch, zstd/lz4 error, garbled records
                continue
        else:
            yield rec


def mcap_crc_errors(path: Path) -> list[str]:
    """Where an MCAP file's chunk CRCs (or its data-section CRC) do not match, as "chunk at byte N
    (...)" strings; empty when every CRC present matches. A CRC of 0 means none was written. A file
    that breaks part-way is not judged here (the readers report truncation)."""
    from mcap import records
    from mcap.stream_reader import CRCValidationError, StreamReader, get_chunk_data_stream

    errors = []
    with open(path, "rb") as fh:
        reader = StreamReader(fh, skip_magic=False, emit_chunks=True, validate_crcs=True)
        at = 8  # after the magic
        try:
            for rec in reader.records:
                end = fh.tell()  # the library keeps no record offsets: track them
                if isinstance(rec, records.Chunk):
                    try:
                        if rec.uncompressed_crc:
                            get_chunk_data_stream(rec, validate_crc=True)
                    except CRCValidationError as exc:
                        errors.append(
                            f"chunk at byte {at} (CRC {exc.actual:#010x}, expected {exc.expected:#010x})"
                        )
                    except Exception as exc:  # noqa: BLE001 - corrupt zstd/lz4 data
                        errors.append(
                            f"chunk at byte {at} ({type(exc).__name__}: {' '.join(str(exc).split())})"
                        )
                at = end
        except CRCValidationError as exc:
            if isinstance(exc.record, records.DataEnd):
                errors.append(f"data section (CRC {exc.actual:#010x}, expected {exc.expected:#010x})")
        except Exception:  # noqa: BLE001 - truncated or garbled: the readers say where
            pass
    return errors


def _norm_type(name: str) -> str:
    """'pkg/Type' -> 'pkg/msg/Type' (ROS 1 and some MCAP writers omit the 'msg' level)."""
    parts = name.split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else name
