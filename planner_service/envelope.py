"""A crossing's measured operating envelope (`dock envelope` writes it as DIR/envelope.json, format
dock-envelope/1, docs/design.md §10), as the planner reads it: `dock plan --envelope FILE`."""

from __future__ import annotations

from pathlib import Path

from sim.errors import InputError

ENVELOPE_FORMAT = "dock-envelope/1"


def envelope_limit(path: Path, params, harbour, crossing):
    """An envelope file checked against the plan (its format, vessel, map and berths: InputError
    naming both hashes or ids), and a function wind (speed, from_deg) -> why it is outside, or ""."""
    from sim.errors import parse_json, read_text

    doc = parse_json(read_text(path, "envelope file"), str(path))
    if not isinstance(doc, dict) or doc.get("format") != ENVELOPE_FORMAT or not isinstance(doc.get("directions"), list):
        raise InputError(f"{path}: not a {ENVELOPE_FORMAT} file (dock envelope writes DIR/envelope.json)")
    for what, mine, theirs in (("vessel", params.sha256, doc.get("vessel_sha256")),
                               ("map", harbour.sha256, doc.get("map_sha256"))):  # fmt: skip
        if mine != theirs:
            raise InputError(f"{path}: the envelope of {what} sha256 {str(theirs)[:12]}, the plan's {what} is {mine[:12]}")
    ends = (crossing.start.id if crossing.start else None, crossing.goal.id if crossing.goal else None)
    if ends != (doc.get("from_berth"), doc.get("to_berth")):
        raise InputError(f"{path}: the envelope of {doc.get('from_berth')} -> {doc.get('to_berth')}, the plan is {ends[0]} -> {ends[1]}")
    dirs = [(float(d["wind_from_deg"]), d.get("max_wind_mps")) for d in doc["directions"]]

    def outside(speed: float, from_deg: float) -> str:
        """The two measured directions either side of `from_deg` (the nearer when one): the lower limit."""
        gaps = sorted(dirs, key=lambda d: abs((d[0] - from_deg + 180.0) % 360.0 - 180.0))[:2]
        limit = min((m if m is not None else -1.0) for _, m in gaps)
        if speed <= limit:
            return ""
        shown = " and ".join(f"{d:g} deg: {'none' if m is None else f'{m:g} m/s'}" for d, m in gaps)
        return f"the measured envelope ({path}) allows {max(limit, 0):g} m/s from there ({shown})"

    return doc, outside
