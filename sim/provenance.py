"""Provenance: the one builder of what every artifact records about how it was made.

Trajectory files (their Provenance message), simulated logs (MCAP metadata and /dock/provenance),
the study's and the sweep's run records all take their tool version, library versions, input
hashes, parameters and seed from here, so they list the same libraries and hash the same way.
It lives in sim/, the bottom layer, because every package writes artifacts.
"""

from __future__ import annotations

import functools
import hashlib
import json
from pathlib import Path

import sim

# the libraries whose versions change an artifact's numbers or its encoding
LIBRARIES = (
    "casadi",
    "numpy",
    "scipy",
    "shapely",
    "pillow",
    "protobuf",
    "pymap3d",
    "rosbags",
    "mcap",
    "foxglove-sdk",
    "duckdb",
)


@functools.cache
def library_versions() -> dict[str, str]:
    """{distribution: version} for LIBRARIES ("not installed" for a missing one): from the
    installed distributions' `<name>-<version>.dist-info` folder names on sys.path (one listing per
    folder; importlib.metadata's per-name search cost ~50 ms a plan), importlib.metadata for any
    not found that way."""
    found = _dist_info_versions()
    out = {}
    for name in LIBRARIES:
        key = _normalized(name)
        if key in found:
            out[name] = found[key]
            continue
        from importlib import metadata  # ~15 ms to import: only for what the listing did not find

        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _normalized(name: str) -> str:
    import re

    return re.sub(r"[-_.]+", "_", name).lower()


def _dist_info_versions() -> dict[str, str]:
    """{normalized name: version} of the `*.dist-info` folders on sys.path, the first of a name
    winning (as the import system's order does)."""
    import os
    import sys

    out: dict[str, str] = {}
    for folder in sys.path:
        try:
            entries = os.listdir(folder or ".")
        except OSError:
            continue
        for entry in entries:
            stem = entry[: -len(".dist-info")] if entry.endswith(".dist-info") else ""
            if stem.count("-") == 1:  # name-version (both escaped to be free of '-')
                name, version = stem.split("-")
                out.setdefault(_normalized(name), version)
    return out


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def sha256_files(paths) -> str:
    """SHA-256 over the bytes of `paths` in order, streamed (a 1 GB log is not read into memory).
    One file gives the same digest as `sha256sum`."""
    h = hashlib.sha256()
    for path in paths:
        with open(path, "rb") as fh:
            for block in iter(lambda fh=fh: fh.read(1 << 20), b""):
                h.update(block)
    return h.hexdigest()


def sha256_file(path: str | Path) -> str:
    return sha256_files([path])


def provenance_record(
    tool: str,
    *,
    seed: int | None = None,
    inputs: dict[str, str | Path] | None = None,
    parameters: dict | None = None,
) -> dict[str, str]:
    """A flat string record (log metadata wants strings): tool, tool_version, seed, for every input
    NAME both NAME_file and NAME_sha256, the parameters (non-strings as JSON) and version_LIB for
    every library in LIBRARIES."""
    record = {"tool": tool, "tool_version": sim.__version__}
    if seed is not None:
        record["seed"] = str(seed)
    for name, path in (inputs or {}).items():
        record[f"{name}_file"] = str(path)
        record[f"{name}_sha256"] = sha256_file(path)
    for key, value in (parameters or {}).items():
        record[key] = value if isinstance(value, str) else json.dumps(value, sort_keys=True)
    record.update({f"version_{lib}": v for lib, v in library_versions().items()})
    return record
