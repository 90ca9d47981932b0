"""The docking metrics of thesis §5.2 (docs/design.md §7) as pure functions on numpy arrays.

Every metric is a cumulative time series over t (seconds from the start of the run); its end value
is the last sample. Normalising constants are those of thesis Tables 5.1-5.3.
"""

from __future__ import annotations

import numpy as np

from planner_service.obstacles import rect_corners
from sim.electrical import mech_power_index

VOLTAGE_RANGE = (20.0, 30.0)  # thesis Table A.1
CURRENT_RANGE = (-100.0, 100.0)
P_E_MAX_M = 3.0  # Table 5.1
PSI_E_MAX_RAD = np.radians(30.0)
U_DOT_LIM, V_DOT_LIM, R_DOT_LIM = 1.1, 1.1, 0.2  # Table 5.2 [m/s^2, m/s^2, rad/s^2]
N_DOT_MAX, ALPHA_DOT_MAX = 650.0, np.radians(55.0)  # Table 5.3 [rpm/s, rad/s]


def app_a_filter(values: np.ndarray, valid_range: tuple[float, float]) -> tuple[np.ndarray | None, int]:
    """Thesis App. A: samples outside the range, or NaN, are replaced by linear interpolation of their
    valid neighbours (the nearest valid value at the ends). Returns (filtered, number replaced), or
    (None, n) when no sample is valid."""
    v = np.asarray(values, dtype=float)
    ok = np.isfinite(v) & (v >= valid_range[0]) & (v <= valid_range[1])
    bad = int((~ok).sum())
    if not ok.any():
        return None, bad
    if bad == 0:
        return v.copy(), 0
    idx = np.arange(len(v))
    out = v.copy()
    out[~ok] = np.interp(idx[~ok], idx[ok], v[ok])
    return out, bad


def cumulative(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Cumulative trapezoidal integral of y(t), starting at 0."""
    if len(t) < 2:
        return np.zeros(len(t))
    seg = np.add(y[1:], y[:-1], dtype=float)  # in place below: an 80-hour run's arrays are 5 MB each
    seg *= 0.5
    seg *= np.diff(t)
    out = np.empty(len(t))
    out[0] = 0.0
    np.cumsum(seg, out=out[1:])
    return out


def e_elec(t: np.ndarray, volts: list[np.ndarray], amps: list[np.ndarray]) -> np.ndarray:
    """E_elec(t) = int sum_i V_i I_i dt (thesis 5.5-5.6) [J]."""
    return cumulative(t, sum(v * i for v, i in zip(volts, amps)))


def e_mech(t: np.ndarray, rpm: np.ndarray, max_rpm: np.ndarray) -> np.ndarray:
    """E_mech(t) = int sum_i (|n_i| / n_max)^3 dt (thesis 5.7-5.9, speeds as fractions of full speed)."""
    return cumulative(t, mech_power_index(rpm, max_rpm))


def tracking_error(north, east, heading, ref_north, ref_east, ref_heading) -> tuple[np.ndarray, np.ndarray]:
    """Planar distance to the reference [m] and absolute wrapped heading error [rad] (thesis 5.10-5.11)."""
    p_e = np.hypot(north - ref_north, east - ref_east)
    psi_e = np.abs(np.remainder(heading - ref_heading + np.pi, 2 * np.pi) - np.pi)
    return p_e, psi_e


def iae(t: np.ndarray, p_e: np.ndarray, psi_e: np.ndarray) -> np.ndarray:
    """IAE(t) = int (p_e / 3 m + |psi_e| / 30 deg) dt (thesis 5.12-5.13)."""
    return cumulative(t, p_e / P_E_MAX_M + psi_e / PSI_E_MAX_RAD)


def comfort(t: np.ndarray, u: np.ndarray, v: np.ndarray, r: np.ndarray) -> np.ndarray:
    """C(t) = int (|u_dot|/1.1 + |v_dot|/1.1 + |r_dot|/0.2) dt (thesis 5.17), derivatives by differences."""
    if len(t) < 3:
        return np.zeros(len(t))
    rate = np.zeros(len(t))
    for x, limit in ((u, U_DOT_LIM), (v, V_DOT_LIM), (r, R_DOT_LIM)):  # one derivative alive at a time
        d = np.abs(np.gradient(x, t))
        d /= limit
        rate += d
    return cumulative(t, rate)


def wear_and_tear(t: np.ndarray, rpm: np.ndarray, azimuth: np.ndarray) -> np.ndarray:
    """AWT(t) = int sum_i (|n_dot_i|/650 rpm/s + |alpha_dot_i|/55 deg/s) dt (thesis 5.18); rpm and
    azimuth [rad] are (m, K) arrays or lists of m arrays on the time base t; azimuths are unwrapped
    before differencing."""
    if len(t) < 3:
        return np.zeros(len(t))
    rate = np.zeros(len(t))
    for n_i, a_i in zip(rpm, azimuth):  # thruster by thruster: one derivative alive at a time
        d = np.abs(np.gradient(n_i, t))
        d /= N_DOT_MAX
        rate += d
        d = np.abs(np.gradient(np.unwrap(a_i), t))
        d /= ALPHA_DOT_MAX
        rate += d
    return cumulative(t, rate)


def obstacle_points(rects: np.ndarray, spacing: float = 0.1) -> np.ndarray:
    """Points every `spacing` m along the perimeters of the rectangles (thesis 5.16), (P, 2)."""
    corners = rect_corners(rects)
    pts = []
    for c in corners:
        ring = np.vstack([c, c[:1]])
        for a, b in zip(ring[:-1], ring[1:]):
            n = max(int(np.ceil(np.hypot(*(b - a)) / spacing)), 1)
            s = np.arange(n)[:, None] / n
            pts.append(a + s * (b - a))
    return np.vstack(pts) if pts else np.zeros((0, 2))


def dno(north: np.ndarray, east: np.ndarray, points: np.ndarray) -> np.ndarray:
    """DNO(t): distance from the vessel position to the nearest obstacle point (thesis 5.15)."""
    if len(points) == 0:
        return np.full(len(north), np.inf)
    import shapely  # loaded with the map already; scipy's KD-tree cost ~0.5 s of import for this one query

    tree = shapely.STRtree(shapely.points(np.asarray(points, dtype=float)))
    (which, _), d = tree.query_nearest(shapely.points(np.c_[north, east]), return_distance=True, all_matches=False)
    out = np.full(len(north), np.nan)  # a NaN position has no nearest point
    out[which] = d
    return out
