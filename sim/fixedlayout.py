"""Byte layouts of fixed-size ROS messages, for encoding and decoding many at once with numpy.

A log holds hundreds of thousands of messages of a few types whose serialised size never changes
(numbers, plus strings such as a header's frame_id that stay the same). rosbags serialises one
template message with a distinct sentinel in every numeric field; the sentinels' byte offsets give
a numpy structured dtype over the serialised bytes. Encoding writes columns into copies of the
template; decoding reads columns out of the joined messages and checks that every byte outside the
numeric fields equals the template's (else the caller falls back to rosbags per message). Works for
CDR (ROS 2) and ROS 1 serialisation alike; tests compare the bytes with rosbags' own.
"""

from __future__ import annotations

import dataclasses

import numpy as np

# primitive types whose sentinel can be found unambiguously (8-bit and 16-bit ones cannot)
_DTYPES = {
    "float64": "<f8",
    "float32": "<f4",
    "int32": "<i4",
    "uint32": "<u4",
    "int64": "<i8",
    "uint64": "<u8",
}


def numeric_fields(store, msgtype: str, prefix: str = "") -> list[tuple[str, str]] | None:
    """(dotted path, numpy dtype) of every numeric leaf, or None when the type is not fixed-size
    with findable fields (arrays, sequences, bools, 8/16-bit numbers)."""
    out = []
    for name, (kind, spec) in store.fielddefs[msgtype][1]:
        path = f"{prefix}{name}"
        if kind.name == "NAME":
            sub = numeric_fields(store, spec, path + ".")
            if sub is None:
                return None
            out += sub
        elif kind.name == "BASE":
            typ = spec[0]
            if typ == "string":
                continue  # must stay constant: checked byte for byte when decoding
            if typ not in _DTYPES:
                return None
            out.append((path, _DTYPES[typ]))
        else:
            return None
    return out


def _replace(msg, values: dict[str, object], prefix: str = ""):
    changes = {}
    for f in dataclasses.fields(msg):
        if f.name == "__msgtype__":
            continue
        path = f"{prefix}{f.name}"
        v = getattr(msg, f.name)
        if dataclasses.is_dataclass(v):
            changes[f.name] = _replace(v, values, path + ".")
        elif path in values:
            changes[f.name] = values[path]
    return dataclasses.replace(msg, **changes)


def _get(msg, path: str):
    for part in path.split("."):
        msg = getattr(msg, part)
    return msg


class FixedLayout:
    """The byte layout of one message type with the strings of a sample message."""

    def __init__(self, store, serialize, msgtype: str, sample):
        fields = numeric_fields(store, msgtype)
        if fields is None:
            raise ValueError(f"{msgtype} is not a fixed-size type")
        sentinels = {}
        for k, (path, dtype) in enumerate(fields):
            if dtype in ("<f8", "<f4"):
                sentinels[path] = (
                    -1.2345678901234e30 - k * 1.0e24 if dtype == "<f4" else -1.2345678901234e300 - k * 1e286
                )
            else:
                sentinels[path] = 0x5A5A0000 + k
        template = bytes(serialize(_replace(sample, sentinels), msgtype))
        offsets = []
        for path, dtype in fields:
            raw = np.array([sentinels[path]], dtype=dtype).tobytes()
            at = template.find(raw)
            if at < 0 or template.find(raw, at + 1) >= 0:
                raise ValueError(f"{msgtype}.{path}: sentinel not found exactly once")
            offsets.append(at)
        self.msgtype = msgtype
        self.fields = [p for p, _ in fields]
        self.template = np.frombuffer(template, dtype=np.uint8)
        self.dtype = np.dtype(
            {
                "names": self.fields,
                "formats": [d for _, d in fields],
                "offsets": offsets,
                "itemsize": len(template),
            }
        )
        self.sample_values = {p: _get(sample, p) for p in self.fields}
        mask = np.ones(len(template), dtype=bool)
        for at, (_, dtype) in zip(offsets, fields):
            mask[at : at + np.dtype(dtype).itemsize] = False
        self.constant = mask  # bytes every message must share with the template

    @property
    def size(self) -> int:
        return self.dtype.itemsize

    def encode(self, columns: dict[str, np.ndarray]) -> list[bytes]:
        """Serialised messages with the given field columns (same length); fields without a
        column keep the sample message's value."""
        n = len(next(iter(columns.values())))
        buf = np.tile(self.template, n)
        rec = buf.view(self.dtype)
        for name in self.fields:
            rec[name] = columns[name] if name in columns else self.sample_values[name]
        raw = buf.tobytes()
        size = self.size
        return [raw[i * size : (i + 1) * size] for i in range(n)]

    def decode(self, messages: list[bytes]) -> dict[str, np.ndarray] | None:
        """Field columns of serialised messages, or None if any message does not fit the layout."""
        size = self.size
        if any(len(m) != size for m in messages):
            return None
        buf = np.frombuffer(b"".join(messages), dtype=np.uint8).reshape(len(messages), size)
        if not (buf[:, self.constant] == self.template[self.constant]).all():
            return None
        rec = buf.reshape(-1).view(self.dtype)
        return {name: rec[name].copy() for name in self.fields}
