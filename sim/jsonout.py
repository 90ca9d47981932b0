"""JSON that every parser reads: what `--json` prints and what the service sends.

Python's json writes Infinity and NaN, which parsers outside Python reject. `dumps` replaces every
non-finite float (in dicts, lists and tuples, numpy scalars included) with null and refuses anything
else non-standard (allow_nan=False); where a value's absence needs a reason, the caller says it
(analyze's `unavailable`).
"""

from __future__ import annotations

import json
import math


def finite_or_none(obj):
    """`obj` with every non-finite float replaced by None (recursively)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_or_none(v) for v in obj]
    if hasattr(obj, "item") and hasattr(obj, "dtype") and getattr(obj, "ndim", 1) == 0:  # numpy scalar
        return finite_or_none(obj.item())
    return obj


def dumps(obj, **kwargs) -> str:
    """json.dumps of `obj` with non-finite floats as null (standard JSON, always)."""
    return json.dumps(finite_or_none(obj), allow_nan=False, **kwargs)
