"""The shared vessel model: parameters, dynamics on numpy and CasADi, configuration matrix."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from sim.errors import InputError
from sim.vessel import (
    configuration_matrix,
    dynamics,
    hull_outline,
    kinetic_energy,
    load_vessel,
    make_abs,
    rk4_step,
    tau_from_forces,
)


def simulate(params, x0, forces, t_end, h=0.05):
    tau = tau_from_forces(params, forces)
    x = np.array(x0, dtype=float)
    out = [x]
    for _ in range(int(round(t_end / h))):
        x = rk4_step(lambda s, t: dynamics(params, s, t), x, np.asarray(tau), h)
        out.append(x)
    return np.array(out).T


def test_parameters_match_design(params):
    assert params.M[1, 2] == pytest.approx(62.386) and params.M[2, 1] == pytest.approx(28.141)
    assert params.n_thrusters == 2
    assert [t.x_m for t in params.thrusters] == [1.8, -1.8]
    from dataclasses import FrozenInstanceError

    with pytest.raises(FrozenInstanceError):
        params.name = "other"  # immutable


def test_steady_surge_under_full_forward_thrust(params):
    x = simulate(params, np.zeros(6), [500.0, 0.0, 500.0, 0.0], t_end=200.0)
    assert x[3, -1] == pytest.approx(2.5, rel=0.05)
    assert abs(x[3, -1] - x[3, -201]) < 1e-3  # steady
    assert abs(x[4, -1]) < 1e-6 and abs(x[5, -1]) < 1e-6


def test_numpy_and_casadi_dynamics_agree(params):
    rng = np.random.default_rng(1)
    X, T = ca.SX.sym("x", 6), ca.SX.sym("t", 3)
    for smoothing in (0.0, 0.01):
        abs_fn = make_abs(smoothing)
        f = ca.Function("f", [X, T], [dynamics(params, X, T, abs_fn)])
        for _ in range(50):
            x = np.r_[
                rng.uniform(-500, 500, 2),
                rng.uniform(-np.pi, np.pi),
                rng.uniform(-2, 2, 2),
                rng.uniform(-0.3, 0.3),
            ]
            tau = rng.uniform(-1000, 1000, 3)
            np.testing.assert_allclose(
                np.asarray(f(x, tau)).ravel(), dynamics(params, x, tau, abs_fn), rtol=0, atol=1e-9
            )


def test_batch_evaluation_matches_single(params):
    rng = np.random.default_rng(2)
    xs = rng.uniform(-1, 1, (6, 7))
    taus = rng.uniform(-500, 500, (3, 7))
    batch = dynamics(params, xs, taus)
    for k in range(7):
        np.testing.assert_allclose(batch[:, k], dynamics(params, xs[:, k], taus[:, k]), atol=1e-12)


@pytest.mark.slow
def test_kinetic_energy_never_increases_without_thrust(params):
    rng = np.random.default_rng(3)
    for _ in range(20):
        nu0 = np.r_[rng.uniform(-2, 2), rng.uniform(-1, 1), rng.uniform(-0.3, 0.3)]
        x = simulate(params, np.r_[0, 0, 0, nu0], [0, 0, 0, 0], t_end=60.0, h=0.05)
        ke = kinetic_energy(params, x[3:])
        assert np.all(np.diff(ke) <= 1e-9), "kinetic energy grew with zero thrust"
        assert ke[-1] < ke[0]


def test_configuration_matrix_is_thesis_3_5(params):
    lx = 1.8
    expected = np.array([[1, 0, 1, 0], [0, 1, 0, 1], [0, lx, 0, -lx]], dtype=float)
    np.testing.assert_array_equal(configuration_matrix(params), expected)
    f = np.array([10.0, 20.0, 30.0, -5.0])
    np.testing.assert_allclose(tau_from_forces(params, f), expected @ f)


def test_any_number_of_thrusters(tmp_path):
    from sim.vessel import default_vessel_path

    text = default_vessel_path().read_text()
    extra = """
[[thrusters]]
name = "bow"
x_m = 2.2
y_m = 0.5
max_thrust_n = 200.0
max_rpm = 1000.0
max_rpm_rate = 650.0
max_azimuth_rate_dps = 35.0
rpm_time_constant_s = 0.3
azimuth_time_constant_s = 0.2
k_forward = 2.0e-4
k_reverse = 2.0e-4
k_power = 1.0e-6
"""
    path = tmp_path / "three.toml"
    path.write_text(text + extra + "\n")
    p3 = load_vessel(path)
    assert p3.n_thrusters == 3
    T = configuration_matrix(p3)
    assert T.shape == (3, 6)
    assert T[2, 4] == pytest.approx(-0.5) and T[2, 5] == pytest.approx(2.2)


def test_hull_outline_is_5_by_2_8_octagon(params):
    hull = hull_outline(params)
    assert hull.shape == (8, 2)
    assert np.ptp(hull[:, 0]) == pytest.approx(5.0) and np.ptp(hull[:, 1]) == pytest.approx(2.8)


def test_bad_vessel_files_are_input_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[vessel\n")
    with pytest.raises(InputError, match="not valid TOML"):
        load_vessel(bad)
    bad.write_text("[vessel]\nname='x'\n")
    with pytest.raises(InputError, match=r"\[limits\] lacks"):
        load_vessel(bad)
    with pytest.raises(InputError, match="not found"):
        load_vessel(tmp_path / "missing.toml")
