"""The §5.2 metric functions (analytics/metrics.py) against results known in closed form.

These are the correctness tests of the metrics: each input is built so that the integral can be
done by hand. (The golden-log tests only detect change: their numbers came from this code.)
"""

from __future__ import annotations

import numpy as np
import pytest

from analytics import metrics as M

T = np.linspace(0.0, 60.0, 601)  # 60 s at 10 Hz


def test_app_a_filter_interpolates_wild_points_and_nans_and_counts_them():
    v = np.array([24.0, 24.0, 99.0, 26.0, np.nan, 28.0, -5.0])
    out, replaced = M.app_a_filter(v, M.VOLTAGE_RANGE)
    assert replaced == 3
    np.testing.assert_allclose(out, [24.0, 24.0, 25.0, 26.0, 27.0, 28.0, 28.0])  # the end holds its neighbour
    assert M.app_a_filter(np.full(5, np.nan), M.VOLTAGE_RANGE) == (None, 5)
    clean = np.array([21.0, 22.0])
    out, replaced = M.app_a_filter(clean, M.VOLTAGE_RANGE)
    assert replaced == 0 and out is not clean  # a copy, never the caller's array


def test_cumulative_is_the_trapezoid_rule_and_exact_for_a_line():
    np.testing.assert_allclose(M.cumulative(T, 2.0 * T), T**2, atol=1e-9)  # int 2t dt = t^2
    assert M.cumulative(np.array([0.0]), np.array([5.0])).tolist() == [0.0]


def test_e_elec_of_constant_voltage_and_current():
    e = M.e_elec(
        T, [np.full_like(T, 24.0), np.full_like(T, 24.0)], [np.full_like(T, 10.0), np.full_like(T, -2.0)]
    )
    assert e[-1] == pytest.approx(24.0 * 8.0 * 60.0)  # sum V I t, regeneration subtracts


def test_e_mech_counts_full_speed_seconds():
    rpm = np.vstack([np.full_like(T, 1000.0), np.full_like(T, -500.0)])
    e = M.e_mech(T, rpm, np.array([1000.0, 1000.0]))
    assert e[-1] == pytest.approx(60.0 * (1.0 + 0.125))  # (|n|/n_max)^3, reverse counts too


def test_tracking_error_wraps_the_heading():
    p_e, psi_e = M.tracking_error(
        np.array([3.0]),
        np.array([4.0]),
        np.array([np.radians(179.0)]),
        np.array([0.0]),
        np.array([0.0]),
        np.array([np.radians(-179.0)]),
    )
    assert p_e[0] == pytest.approx(5.0)
    assert psi_e[0] == pytest.approx(np.radians(2.0))  # not 358 degrees


def test_iae_normalises_by_3_m_and_30_degrees():
    iae = M.iae(T, np.full_like(T, 1.5), np.full_like(T, np.radians(15.0)))
    assert iae[-1] == pytest.approx(60.0 * (0.5 + 0.5))


def test_comfort_of_constant_accelerations():
    c = M.comfort(T, 0.011 * T, -0.022 * T, 0.002 * T)
    assert c[-1] == pytest.approx(60.0 * (0.01 + 0.02 + 0.01))


def test_wear_and_tear_of_ramping_speeds_and_an_azimuth_crossing_pi():
    rpm = np.vstack([6.5 * T, np.zeros_like(T)])  # 6.5 rpm/s = 1 % of 650
    azimuth = np.vstack([np.zeros_like(T), np.angle(np.exp(1j * (np.pi - 0.5 + np.radians(0.55) * T)))])
    awt = M.wear_and_tear(T, rpm, azimuth)
    assert awt[-1] == pytest.approx(60.0 * (0.01 + 0.01), rel=1e-6)  # the wrap at pi is no jump


def test_dno_is_the_distance_to_the_nearest_rectangle_edge():
    rect = np.array([[0.0, 0.0, 2.0, 1.0, 0.0]])  # 4 m along north, 2 m along east, centred at 0
    pts = M.obstacle_points(rect, spacing=0.01)
    d = M.dno(np.array([0.0, 5.0]), np.array([4.0, 0.0]), pts)
    np.testing.assert_allclose(d, [3.0, 3.0], atol=0.01)
    assert np.isinf(M.dno(np.array([0.0]), np.array([0.0]), np.zeros((0, 2)))).all()
