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

import io
import os
import re
import sqlite3
import struct
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

from sim.errors import InputError, check_regular, special_kind
from sim.provenance import sha256_files

MCAP_MAGIC = b"\x89MCAP0\r\n"
BAG_MAGIC = b"#ROSBAG V2.0\n"
SQLITE_MAGIC = b"SQLite format 3\x00"


# what rosbags (and lz4, bz2, sqlite3 under it) raise on a damaged file: bit flips in a chunk give
# lz4's RuntimeError and rosbags' own assertions, besides its ReaderError
DAMAGED_STORAGE = (OSError, ValueError, KeyError, IndexError, RuntimeError, AssertionError, EOFError,
                   struct.error, sqlite3.Error)  # fmt: skip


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
    """'mcap', 'bag', 'sqlite' or 'unknown' from the first bytes of a file (InputError for a named
    pipe or a device: it is refused at once, never waited on)."""
    check_regular(path, "log")
    with open(path, "rb") as fh:
        head = fh.read(16)
    if head.startswith(MCAP_MAGIC):
        return "mcap"
    if head.startswith(BAG_MAGIC):
        return "bag"
    if head.startswith(SQLITE_MAGIC):
        return "sqlite"
    return "unknown"


@contextmanager
def with_suffix(path: Path, suffix: str):
    """`path`, or a symlink to it named with `suffix` while the block runs: rosbags picks its
    storage plugin by the file's suffix, and logs are often renamed."""
    if path.suffix == suffix:
        yield path
        return
    with tempfile.TemporaryDirectory() as tmp:
        target = Path(tmp) / f"storage{suffix}"
        target.symlink_to(path.resolve())
        yield target


SPLIT_PART = re.compile(r"^(?P<stem>.+)_(?P<n>\d+)\.(mcap|db3)$")  # rosbag2's split files: <bag>_<n>.<ext>


def _storage_files(folder: Path) -> list[Path]:
    return [p for p in sorted(folder.iterdir()) if p.is_file() and sniff(p) in ("mcap", "sqlite")]


def is_recording(folder: Path) -> bool:
    """A folder is one rosbag2 recording when it has its metadata.yaml; never guessed otherwise (a
    folder of log files holds that many recordings, and its subfolders may hold more)."""
    return (folder / "metadata.yaml").is_file()


def expand_logs(paths: list[Path], recursive: bool = False, skipped: list | None = None) -> list[Path]:
    """The recordings behind command-line paths: a file is one log; a folder that is one recording
    (is_recording) is one log; any other folder contributes each log file and each recording folder
    in it (and, with `recursive`, those of its subfolders, at any depth). Order: as given, then by
    name. A folder that yields none is an InputError ("no logs found"). Files in folders that are
    not logs are appended to `skipped` as (path, reason)."""
    out: list[Path] = []
    for path in paths:
        if not path.is_dir() or is_recording(path):
            out.append(path)
            continue
        found = _logs_in(path, recursive, skipped if skipped is not None else [])
        if not found:
            raise InputError(
                f"{path}: no logs found"
                + (" in it or its subfolders" if recursive else " (--recursive looks in its subfolders)")
            )
        out += found
    return out


def _logs_in(folder: Path, recursive: bool, skipped: list, seen: set | None = None) -> list[Path]:
    """The logs in `folder` (and its subfolders with `recursive`), each real folder visited once: a
    symlink loop, or two links to one folder, never yields a log twice."""
    seen = set() if seen is None else seen
    seen.add(folder.resolve())
    found = []
    for p in sorted(folder.iterdir()):
        if special_kind(p):
            skipped.append((p, f"{special_kind(p)}, not a log file"))
        elif p.is_file():
            if sniff(p) != "unknown":
                found.append(p)
            elif p.name != "metadata.yaml":
                skipped.append((p, "not a log (neither MCAP, ROS 1 bag, nor sqlite3 rosbag2 storage)"))
        elif p.is_dir() and is_recording(p):
            found.append(p)
        elif p.is_dir() and recursive and p.resolve() in seen:
            skipped.append((p, f"already visited as {p.resolve()} (a symlink)"))
        elif p.is_dir() and recursive:
            found += _logs_in(p, True, skipped, seen)
        elif p.is_dir():
            skipped.append((p, "a subfolder (--recursive looks in it)"))
    unique = {}
    for p in found:  # two names (symlinks) for one log file: read once
        unique.setdefault(p.resolve(), p)
    for p in found:
        if unique[p.resolve()] is not p:
            skipped.append((p, f"the same file as {unique[p.resolve()]}"))
    return sorted(unique.values())


def locate(path: Path) -> tuple[str, list[Path]]:
    """A log's format (mcap | rosbag2-mcap | rosbag2-sqlite3 | ros1-bag) and storage files, found by
    content; an `InputError` for anything else."""
    if not path.exists():
        raise InputError(f"{path}: no such file or directory")
    if path.is_dir():
        files = _storage_files(path)
        if not files:
            raise InputError(f"{path}: a directory without any MCAP or sqlite3 storage file (not a rosbag2)")
        if not is_recording(path):
            raise InputError(
                f"{path}: holds {len(files)} separate logs ({', '.join(p.name for p in files[:3])}"
                f"{', ...' if len(files) > 3 else ''}), not one rosbag2 recording (no metadata.yaml, "
                "not the split files of one bag); `analyze FOLDER` analyses each"
            )
        kinds = {sniff(p) for p in files}
        if len(kinds) > 1:
            raise InputError(f"{path}: mixes MCAP and sqlite3 storage files")
        return ("rosbag2-mcap" if kinds == {"mcap"} else "rosbag2-sqlite3"), files
    kind = sniff(path)
    if kind == "unknown":
        raise InputError(f"{path}: not a log (neither MCAP, ROS 1 bag, nor sqlite3 rosbag2 storage)")
    return {"mcap": "mcap", "bag": "ros1-bag", "sqlite": "rosbag2-sqlite3"}[kind], [path]


class LogReader:
    """Open a log by content. `messages()` yields (connection, log_time_ns, raw bytes)."""

    def __init__(self, path: str | Path, salvage: bool = False, hashed: bool = True):
        self.path = Path(path)
        self.salvage = salvage
        fmt, files = locate(self.path)
        self.contents = LogContents(self.path, fmt, files, sha256_files(sorted(files)) if hashed else "")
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
        """Streamed record by record with the `mcap` library's StreamReader: it reads every valid
        variant (with or without summary, chunked or not), says where a broken file breaks, and
        holds one chunk at a time (the indexed readers, rosbags' and mcap's, held ~the whole file:
        980 MB for a 1 GB log, and were slower). Chunk and data-section CRCs are checked on the way."""
        yield from self._mcap_stream(path, id_offset)

    def _broken_after(self, path: Path, count: int, where: str) -> None:
        """A log that breaks after `count` messages: exit 2, or under --salvage a partial run."""
        reason = f"{path}: truncated or corrupt after {count} messages at {where}"
        if not self.salvage:
            raise TruncatedLog(reason + "; --salvage ingests the readable part", count, where)
        self.contents.partial, self.contents.partial_reason = True, reason

    def _mcap_channel(self, path, ch, id_offset: int) -> None:
        schema = self._schemas.get((path, ch.schema_id))
        name = schema.name if schema else ch.topic
        enc = (schema.encoding if schema else "") or ""
        text = schema.data.decode(errors="replace") if schema else ""
        fmt = {"ros2msg": "msg", "ros2idl": "idl", "ros1msg": "msg"}.get(enc, "")
        self._add_connection(
            Connection(
                ch.id + id_offset,
                ch.topic,
                _norm_type(name),
                text,
                fmt,
                "ros1" if ch.message_encoding == "ros1" else "cdr",
            )
        )

    def _mcap_stream(self, path: Path, id_offset: int):
        from mcap import records
        from mcap.stream_reader import CRCValidationError, StreamReader

        count, corrupt = 0, []
        with open(path, "rb") as fh:
            at = 8  # where the record being read starts (after the magic)
            try:
                for rec in StreamReader(fh, skip_magic=False, emit_chunks=True, validate_crcs=True).records:
                    start, at = at, fh.tell()
                    inner = [rec]
                    if isinstance(rec, records.Chunk):
                        try:
                            inner = chunk_records(rec)
                        except Exception as exc:  # noqa: BLE001 - CRC mismatch, a zstd/lz4 error, garbled records
                            detail = (
                                f"CRC {exc.actual:#010x}, expected {exc.expected:#010x}"
                                if isinstance(exc, CRCValidationError)
                                else f"{type(exc).__name__}: {exc}"
                            )
                            what = f"chunk at byte {start} ({' '.join(detail.split())})"
                            if not self.salvage:
                                raise InputError(
                                    f"{path}: corrupt data, CRC check failed: {what}; "
                                    "salvage skips corrupt chunks",
                                    ("salvage",),
                                ) from None
                            corrupt.append(what)
                            continue
                    for r in inner:
                        if isinstance(r, records.Schema):
                            self._schemas[(path, r.id)] = r
                        elif isinstance(r, records.Channel):
                            if r.id + id_offset not in self.contents.connections:
                                self._mcap_channel(path, r, id_offset)
                        elif isinstance(r, records.Message):
                            conn = self.contents.connections.get(r.channel_id + id_offset)
                            if conn is None:
                                raise ValueError(f"message on unknown channel {r.channel_id}")
                            count += 1
                            yield conn, r.log_time, r.data
                        elif isinstance(r, records.Metadata):
                            self.contents.metadata[r.name] = dict(r.metadata)
            except InputError:
                raise
            except CRCValidationError as exc:  # the data section's CRC (at its DataEnd record)
                what = f"data section (CRC {exc.actual:#010x}, expected {exc.expected:#010x})"
                if not self.salvage:
                    raise InputError(
                        f"{path}: corrupt data, CRC check failed: {what}; --salvage reads it anyway"
                    ) from None
                corrupt.append(what)
            except Exception as exc:  # noqa: BLE001 - any decoding failure means the file is broken
                self._broken_after(
                    path, count, f"byte {fh.tell()} of {os.path.getsize(path)} ({type(exc).__name__}: {exc})"
                )
        if corrupt:
            listed = "; ".join(corrupt[:3]) + (f"; {len(corrupt) - 3} more" if len(corrupt) > 3 else "")
            self.contents.partial = True
            self.contents.partial_reason = (
                f"{path}: {len(corrupt)} CRC error(s), corrupt chunks skipped: {listed}"
                + (f"; {self.contents.partial_reason}" if self.contents.partial_reason else "")
            )

    def _rosbags_messages(self, path: Path, ros1: bool, id_offset: int):
        """Messages of a ROS 1 bag or a rosbag2 sqlite3 file, read by rosbags; a damaged file (any
        of DAMAGED_STORAGE inside rosbags, lz4 or sqlite3) is an InputError, or salvaged."""
        from rosbags.rosbag1 import Reader as Reader1
        from rosbags.rosbag1 import ReaderError as ReaderError1
        from rosbags.rosbag2 import Reader as Reader2
        from rosbags.rosbag2 import ReaderError as ReaderError2

        count = 0
        with with_suffix(path, ".bag" if ros1 else ".db3") as target:
            try:
                reader = Reader1(target) if ros1 else Reader2(target)
                with reader:
                    ids = {}
                    for k, c in enumerate(reader.connections):
                        fmt = c.msgdef.format.name.lower() if hasattr(c.msgdef, "format") else "msg"
                        text = c.msgdef.data if hasattr(c.msgdef, "data") else str(c.msgdef)
                        conn = Connection(
                            k + id_offset,
                            c.topic,
                            c.msgtype,
                            text,
                            "" if fmt == "none" else fmt,
                            "ros1" if ros1 else "cdr",
                        )
                        self._add_connection(conn)
                        ids[id(c)] = conn
                    by_key = {(c.topic, c.msgtype, c.id): ids[id(c)] for c in reader.connections}
                    for c, t, raw in reader.messages():
                        count += 1
                        yield by_key[(c.topic, c.msgtype, c.id)], t, bytes(raw)
            except (*DAMAGED_STORAGE, ReaderError1, ReaderError2) as exc:
                kind = "ROS 1 bag" if ros1 else "sqlite3 storage"
                why = f"{path}: unreadable {kind} ({type(exc).__name__}: {exc})"
                if not (ros1 and self.salvage and count == 0):
                    raise InputError(why + ("; --salvage reads its intact chunks" if ros1 else "")) from None
                for cid in [k for k in self.contents.connections if id_offset <= k < id_offset + 100_000]:
                    del self.contents.connections[cid]
                yield from self._ros1_chunks(path, id_offset, why)

    def _ros1_chunks(self, path: Path, id_offset: int, why: str):
        """--salvage for a ROS 1 bag whose index is damaged or missing (a recording cut short): scan
        its records from the start and read every chunk that is whole (bag format 2.0: records of
        header fields and data; chunks hold connection and message records, none/bz2/lz4)."""
        import bz2
        import struct

        from lz4.frame import decompress as lz4_decompress

        def fields(header: bytes) -> dict[str, bytes]:
            out, i = {}, 0
            while i + 4 <= len(header):
                (n,) = struct.unpack_from("<I", header, i)
                name, _, value = header[i + 4 : i + 4 + n].partition(b"=")
                out[name.decode(errors="replace")] = value
                i += 4 + n
            return out

        def records(buf: bytes, start: int = 0):
            i = start
            while i + 4 <= len(buf):
                (hl,) = struct.unpack_from("<I", buf, i)
                if i + 8 + hl > len(buf):
                    return
                head = fields(buf[i + 4 : i + 4 + hl])
                (dl,) = struct.unpack_from("<I", buf, i + 4 + hl)
                end = i + 8 + hl + dl
                if end > len(buf):
                    return
                yield head, buf[i + 8 + hl : end], end
                i = end

        data = path.read_bytes()
        count, chunks, reached = 0, 0, len(BAG_MAGIC)
        for head, body, end in records(data, len(BAG_MAGIC)):
            op = head.get("op", b"\x00")[:1]
            if op != b"\x05":  # a chunk; bag header, index and chunk-info records carry no messages
                reached = end
                continue
            compression = head.get("compression", b"none").decode(errors="replace")
            try:
                raw = {"none": lambda b: b, "bz2": bz2.decompress, "lz4": lz4_decompress}[compression](body)
            except Exception:  # noqa: BLE001 - a damaged chunk: the ones before it are kept
                break
            chunks, reached = chunks + 1, end
            for h, payload, _ in records(raw):
                kind = h.get("op", b"\x00")[:1]
                if kind == b"\x07":  # connection: its data is the connection header
                    (cid,) = struct.unpack("<I", h["conn"])
                    if cid + id_offset not in self.contents.connections:
                        info = fields(payload)
                        pkg, _, name = info.get("type", b"").decode().partition("/")
                        self._add_connection(
                            Connection(
                                cid + id_offset,
                                h["topic"].decode(errors="replace"),
                                f"{pkg}/msg/{name}",
                                info.get("message_definition", b"").decode(errors="replace"),
                                "msg",
                                "ros1",
                            )
                        )
                elif kind == b"\x02":  # message data
                    (cid,) = struct.unpack("<I", h["conn"])
                    sec, nsec = struct.unpack("<II", h["time"])
                    conn = self.contents.connections.get(cid + id_offset)
                    if conn is not None:
                        count += 1
                        yield conn, sec * 1_000_000_000 + nsec, payload
        self.contents.partial = True
        self.contents.partial_reason = (
            f"{why}; salvaged {count} messages from {chunks} intact chunk(s), "
            f"up to byte {reached} of {len(data)}"
        )

    # --- decoding ----------------------------------------------------------------------------

    @property
    def typestore(self):
        """A typestore of the ROS 2 defaults overridden by the log's own definitions; a definition
        that does not parse or does not resolve is left out (its topic is then skipped, with the
        reason in `broken`), so one bad definition never stops the rest of the log."""
        if self._typestore is None:
            self._typestore = self._typestore_of_the_log() or self._typestore_checked()
        return self._typestore

    def _typestore_of_the_log(self):
        """The quick path: every definition parses and resolves together (a log that carries its
        schemas, as MCAP does, needs nothing of rosbags' ROS 2 store: its ~250 message classes cost
        0.2-0.3 s to make); None when one does not, for `_typestore_checked` to find which."""
        own: dict = {}
        try:
            for c in self.contents.connections.values():
                if c.msgdef and c.msgtype not in own:
                    own.update(get_types_from_idl(c.msgdef) if c.msgdef_format == "idl"
                               else get_types_from_msg(c.msgdef, c.msgtype))  # fmt: skip
            wanted = {c.msgtype for c in self.contents.connections.values()}
            missing = (wanted | _referenced(own)) - set(own)
            if missing:  # a log without (some of) its definitions: ROS 2's defaults for those
                known = get_typestore(Stores.ROS2_HUMBLE).fielddefs
                own.update(_closure(known, {m for m in missing if m in known}))
            store = get_typestore(Stores.EMPTY)
            store.register(own)
        except Exception:  # noqa: BLE001 - some definition is broken: the checked path names it
            return None
        self.broken = {}
        return store

    def _typestore_checked(self):
        """Each definition on its own, a broken one left out with its reason in `broken`."""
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
                get_typestore(Stores.EMPTY).register(types)  # generates code? (per type: alone is enough)
            except Exception as exc:  # noqa: BLE001 - a broken definition: skip it, say why
                self.broken[c.msgtype] = (
                    f"its message definition does not parse ({type(exc).__name__}: {exc})"
                )
                continue
            own.update(types)
        store.register({**known, **own})
        return store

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


def _referenced(fielddefs: dict) -> set[str]:
    """The message types the definitions' fields name (nested, arrays and sequences included)."""
    out = set()
    for _, fields in fielddefs.values():
        for _, (node, desc) in fields:
            while node in (3, 4):  # ARRAY, SEQUENCE: (element, length)
                (node, desc), _ = desc
            if node == 2:  # NAME
                out.add(desc)
    return out


def _closure(fielddefs: dict, names: set[str]) -> dict:
    """The definitions of `names` and of every type they use, from `fielddefs`."""
    out: dict = {}
    todo = set(names)
    while todo:
        name = todo.pop()
        if name in out or name not in fielddefs:
            continue
        out[name] = fielddefs[name]
        todo |= _referenced({name: fielddefs[name]}) - set(out)
    return out


def chunk_records(chunk):
    """The records of an MCAP chunk, CRC-checked (mcap's own decompression and check), with Message
    records parsed by one struct call each: mcap's breakup_chunk reads every field through a Python
    stream and was 60 % of an ingest. Schema and Channel records go through mcap's parsers."""
    import struct

    from mcap import records
    from mcap.data_stream import ReadDataStream
    from mcap.opcode import Opcode
    from mcap.stream_reader import get_chunk_data_stream

    stream, size = get_chunk_data_stream(chunk, validate_crc=True)
    data = stream.read(size)
    view = memoryview(data)
    out, i, head = [], 0, struct.Struct("<BQ")
    message = struct.Struct("<HIQQ")
    while i + 9 <= size:
        opcode, length = head.unpack_from(data, i)
        start, i = i + 9, i + 9 + length
        if i > size:
            raise ValueError(f"a record runs past its chunk's end ({i} > {size} bytes)")
        if opcode == Opcode.MESSAGE:
            channel_id, sequence, log_time, publish_time = message.unpack_from(data, start)
            out.append(
                records.Message(
                    channel_id=channel_id,
                    sequence=sequence,
                    log_time=log_time,
                    publish_time=publish_time,
                    data=bytes(view[start + 22 : i]),
                )
            )
        elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
            sub = ReadDataStream(io.BytesIO(data[start:i]))
            out.append(records.Schema.read(sub) if opcode == Opcode.SCHEMA else records.Channel.read(sub))
    return out


def _norm_type(name: str) -> str:
    """'pkg/Type' -> 'pkg/msg/Type' (ROS 1 and some MCAP writers omit the 'msg' level)."""
    parts = name.split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else name
