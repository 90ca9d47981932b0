"""The ferry as it sails today: milliAmpere's four azimuths in sectors, with slow actuators, planned
(sector constraints in the OCP, checked by the verification), allocated and flown."""

from __future__ import annotations

import numpy as np
import pytest

from sim.allocation import SectorAllocator, make_allocator
from sim.errors import InputError
from sim.physics import CommandDelay
from sim.vessel import configuration_matrix, load_vessel, parse_vessel, vessel_toml


@pytest.fixture(scope="module")
def four():
    return load_vessel("milliampere-4az")


@pytest.fixture(scope="module")
def s1_four(four, harbour, scenarios):
    from planner_service.planner import PlanOptions, plan

    sc = scenarios["s1"]
    return plan(four, harbour, sc.start, sc.goal, PlanOptions(max_time_s=sc.max_time_s, docking=sc.docking))


def test_the_bundled_four_azimuth_vessel_is_taken_by_name_and_round_trips(four):
    assert four.n_thrusters == 4 and four.name == "milliAmpere-4az"
    assert [t.sector_deg for t in four.thrusters] == [(85, 185), (-185, -85), (-95, 5), (-5, 95)]
    assert [(t.x_m, t.y_m) for t in four.thrusters] == [(1.8, -0.8), (1.8, 0.8), (-1.8, 0.8), (-1.8, -0.8)]
    assert all(t.rpm_dead_time_s > 1 and t.azimuth_dead_time_s > 1 for t in four.thrusters)
    assert parse_vessel(vessel_toml(four), "again").thrusters == four.thrusters
    assert load_vessel().n_thrusters == 2  # the thesis's vessel stays the default


@pytest.mark.parametrize(
    "line, key",
    [
        ("sector_deg = [85.0, 85.0]", "empty"),
        ("sector_deg = [0.0, 400.0]", "more than 360"),
        ("sector_deg = [0.0, 200.0]", "overlaps"),
        ("sector_deg = [85.0]", "sector_deg"),
        ("rpm_dead_time_s = -0.5", "rpm_dead_time_s"),
        ("azimuth_dead_time_s = -1.0", "azimuth_dead_time_s"),
    ],
)
def test_bad_sectors_and_dead_times_are_refused_naming_the_key(four, tmp_path, run_cli, line, key):
    text = vessel_toml(four)
    field = line.split(" = ")[0]
    lines = [ln for ln in text.splitlines() if not ln.startswith(field + " =")]
    at = lines.index("[[thrusters]]") + 1
    lines.insert(at, line)
    with pytest.raises(InputError, match=key):
        parse_vessel("\n".join(lines), "bad.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("\n".join(lines))
    code, out, err = run_cli("plan", "--scenario", "s1", "--vessel", bad, "-o", tmp_path / "p.json")
    assert code == 2 and key in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "p.json").exists()


def test_the_ocp_keeps_every_thrusters_force_inside_its_sector(four, s1_four):
    assert s1_four.ok, s1_four.reason
    u = s1_four.u
    for i, t in enumerate(four.thrusters):
        mag = np.hypot(u[2 * i], u[2 * i + 1])
        angle = np.arctan2(u[2 * i + 1], u[2 * i])
        pushing = mag > 1e-3 * t.max_thrust_n
        assert t.in_sector(angle[pushing], np.radians(0.5)).all(), t.name  # every node


def test_the_verification_flags_a_force_outside_its_sector(four, harbour, s1_four):
    from planner_service.verify import verify_plan

    t, x, u = s1_four.t, s1_four.x, s1_four.u.copy()
    assert verify_plan(four, harbour, t, x, u, x[:, -1]).bounds_ok
    k = len(t) // 2
    u[0:2, k] = 100.0 * np.array([1.0, 0.0])  # the bow-port thruster pushing straight ahead (its sector: 85-185)
    report = verify_plan(four, harbour, t, x, u, x[:, -1])
    assert not report.bounds_ok and any("outside its sector" in v.detail for v in report.violations)


def test_the_allocator_never_commands_an_azimuth_outside_its_sector_nor_faster_than_its_slew(four):
    alloc = make_allocator(four, period_s=0.1)
    assert isinstance(alloc, SectorAllocator)
    rng = np.random.default_rng(3)
    previous = alloc.previous.copy()
    worst = 0.0
    for k in range(600):
        if k % 20 == 0:
            tau = rng.normal(0.0, [300.0, 250.0, 500.0])
        a = alloc.allocate(tau)
        for i, t in enumerate(four.thrusters):
            assert t.in_sector(a.azimuth[i], 1e-6), (k, t.name, np.degrees(a.azimuth[i]))
            turn = abs(np.angle(np.exp(1j * (a.azimuth[i] - previous[i]))))
            assert turn <= np.radians(t.max_azimuth_rate_dps) * 0.1 + 1e-9
        forces = a.forces.reshape(-1)
        assert np.allclose(configuration_matrix(four) @ forces, a.tau_achieved, atol=1e-6)
        if k % 20 == 19:  # settled: what the thrusters can give is given
            worst = max(worst, np.abs(a.tau_achieved - tau).max() if not a.saturated else 0.0)
        previous = a.azimuth.copy()
    assert worst < 5.0


def test_a_demand_inside_the_sectors_is_met_once_the_azimuths_have_turned(four):
    alloc = SectorAllocator(four, 0.1)
    for tau in ([300.0, 0.0, 0.0], [0.0, 300.0, 0.0], [0.0, 0.0, 1500.0], [-400.0, 100.0, -300.0]):
        for _ in range(60):
            a = alloc.allocate(tau)
        assert np.allclose(a.tau_achieved, tau, atol=2.0) and not a.saturated, tau


def test_the_actuators_act_a_dead_time_late(four):
    delay = CommandDelay(four, 0.1, np.zeros(8))
    out = [delay(np.full(8, 1.0))[[0, 4]] for _ in range(30)]
    rpm_start = next(k for k, o in enumerate(out) if o[0] == 1.0)
    az_start = next(k for k, o in enumerate(out) if o[1] == 1.0)
    assert rpm_start == round(four.thrusters[0].rpm_dead_time_s / 0.1)
    assert az_start == round(four.thrusters[0].azimuth_dead_time_s / 0.1)


def test_s1_plans_and_flies_on_the_four_azimuth_vessel(four, harbour, s1_four):
    from sim.loop import SimConfig, simulate

    log = simulate(four, s1_four.t, s1_four.x, SimConfig(extra_time_s=20.0))
    final = np.hypot(*(log.state[:2, -1] - s1_four.x[:2, -1]))
    assert final < 0.1
    # the measured speed settles at rpm_gain of its reference, after the dead time
    assert np.all(np.abs(log.rpm) <= 0.7 * 1000.0 + 1e-6)
    for i, t in enumerate(four.thrusters):
        assert t.in_sector(log.azimuth_cmd[i], 1e-6).all()


@pytest.mark.slow
def test_a_crossing_plans_and_berths_on_the_four_azimuth_vessel(four, harbour, tmp_path, run_cli):
    """Quay to quay with the slow actuators: the feed-forward flies the plan a dead time ahead and the
    berth's speed loops are no faster than the dead time allows (at the thesis's gains the ferry hit
    the fenders at 0.45 m/s)."""
    import json

    plan_file = tmp_path / "crossing.traj.json"
    code, out, err = run_cli(
        "plan", "--from-berth", "ravnkloa", "--to-berth", "canal-north", "--vessel", "milliampere-4az",
        "-o", plan_file, "--json",
    )  # fmt: skip
    assert code == 0, err
    code, out, err = run_cli("simulate", plan_file, "-o", tmp_path / "c.mcap", "--json")  # the plan's vessel
    assert code == 0, err
    sim = json.loads(out)
    assert sim["contacts_outside_berth"] == 0
    assert sim["berth_impact_speed_mps"] < 0.1 and sim["hold_slide_m"] < 0.2


@pytest.mark.parametrize("name", ["s2", "s3"])
def test_s2_and_s3_plan_verified_on_the_four_azimuth_vessel(four, harbour, scenarios, name):
    from planner_service.planner import PlanOptions, plan

    sc = scenarios[name]
    result = plan(four, harbour, sc.start, sc.goal, PlanOptions(max_time_s=sc.max_time_s, docking=sc.docking))
    assert result.ok and result.verification.safe and result.verification.bounds_ok, result.reason
