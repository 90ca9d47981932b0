"""Near-quay speed zones (planner_service.crossing): one row of numbers per zone, shared by the OCP
(planner_service.ocp's C_speed), the drift guess and the verification.

A row is [a (2), tangent (2), water normal (2), edge length, depth D, speed limit, half beam]: the
hull (its side, ~ the centre's distance less half the beam) within D of the quay edge a + s t,
-D <= s <= length + D, keeps its speed at or below the limit.
"""

from __future__ import annotations

import numpy as np

ZONE_WIDTH = 10


def speed_zone_row(a, tangent, normal, length_m, depth_m, limit_mps, half_beam_m) -> np.ndarray:
    return np.r_[a, tangent, normal, length_m, depth_m, limit_mps, half_beam_m].astype(float)


def in_zone(zone: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Which positions ((K, 2) [north, east], or states (6, K)) lie in the zone's box."""
    p = np.asarray(points, dtype=float)
    p = p[:2].T if p.shape[0] == 6 and p.ndim == 2 and p.shape[1] != 2 else p
    rel = p - zone[0:2]
    along, off = rel @ zone[2:4], rel @ zone[4:6] - zone[9]
    depth, length = zone[7], zone[6]
    return (off <= depth) & (along >= -depth) & (along <= length + depth)


def in_any_zone(zones, points: np.ndarray) -> np.ndarray:
    mask = np.zeros(len(points), dtype=bool)
    for zone in zones:
        mask |= in_zone(zone, points)
    return mask
