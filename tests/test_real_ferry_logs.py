"""Identification that holds on logs as the 2025 milliAmpere writes them (issue 42): four azimuths
with slow actuators (speed 1.2 s dead time + 0.7 s, gain 0.7; azimuth 1.5 s + 0.35 s, 45 deg/s),
the control mode switching between dp and direct actuator control every 30-90 s, navigation at
1 Hz and at 8.5 Hz with noise, dropouts and outages, noisy actuator measurements. The truth is a
perturbed four-azimuth vessel; the logs are real MCAP files read back through the analytics."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from analytics.identify import apply_factors, identify, parse_fit, with_thrust_gain
from analytics.replay import load_trial, make_windows
from dock.pipeline import fly_excitation, measure_actuators, write_log
from sim.loop import SimConfig
from sim.navigation import MILLIAMPERE_1HZ, MILLIAMPERE_8HZ
from sim.vessel import load_vessel

pytestmark = pytest.mark.slow  # end to end: real-like logs flown, written, read back and fitted

TRUTH = {"damping_surge": 1.3, "damping_sway": 1.3, "damping_yaw": 1.3, "damping_cross": 1.3}
TRUE_GAIN = 0.8


def _real_like_log(path: Path, plant, seed: int, duration_s: float, navigation) -> Path:
    base = load_vessel("milliampere-4az")
    flight = fly_excitation(base, duration_s, SimConfig(seed=seed, extra_time_s=0.0), plant=plant,
                            navigation=navigation, direct_every_s=(30.0, 90.0))  # fmt: skip
    measure_actuators(flight, rpm_sigma=5.0, azimuth_sigma_deg=0.3, seed=seed)
    write_log(flight, path, {"test": "real-like"}, mode="dp")
    return path


@pytest.fixture(scope="module")
def real_like(tmp_path_factory):
    """A 6-minute training log at 1 Hz navigation and a differently excited one at 8.5 Hz."""
    base = load_vessel("milliampere-4az")
    truth = with_thrust_gain(apply_factors(base, TRUTH), TRUE_GAIN)
    d = tmp_path_factory.mktemp("reallike")
    return (
        base,
        _real_like_log(d / "train.mcap", truth, 31, 360.0, MILLIAMPERE_1HZ),
        _real_like_log(d / "validate.mcap", truth, 32, 360.0, MILLIAMPERE_8HZ),
    )


def test_identify_recovers_the_actuators_damping_and_thrust_and_predicts_another_log(real_like):
    base, train, validate = real_like
    result = identify(base, [load_trial(train)], parse_fit("actuators,damping,thrust"), "auto", 10.0,
                      [load_trial(validate)])  # fmt: skip
    for fit, thr in zip(result.actuators, base.thrusters):  # the truth's actuators are the base's
        assert abs(fit.rpm_dead_time_s - thr.rpm_dead_time_s) <= 0.2, fit
        assert abs(fit.azimuth_dead_time_s - thr.azimuth_dead_time_s) <= 0.2, fit
        assert fit.rpm_gain == pytest.approx(thr.rpm_gain, rel=0.15)
    for name, entry in result.parameters.items():
        expected = TRUE_GAIN if name == "thrust_gain" else TRUTH[name]
        assert entry["value"] == pytest.approx(expected, rel=0.15), (name, entry)
        assert entry["at_bound"] is False
    v = result.errors["validate"]
    assert v["model"]["r"]["median"] <= 0.5 * v["constant_velocity"]["r"]["median"]
    assert result.vessel.thrusters[0].rpm_dead_time_s == result.actuators[0].rpm_dead_time_s


def test_a_window_in_direct_actuator_control_is_never_used_with_the_commanded_input(real_like):
    _, train, _ = real_like
    trial = load_trial(train)
    spans = trial.direct_spans()
    assert len(spans) >= 2  # the log switches modes
    win = make_windows(trial, "commanded", 10.0, 2.0)
    starts = trial.t_nav[win.start]
    for a, b in spans:
        assert not np.any((starts < b) & (starts + 10.0 > a)), (a, b)
    assert win.skipped_mode > 0
    assert make_windows(trial, "thrusters", 10.0, 2.0).skipped_mode == 0  # measured thrusters drive in any mode


def test_the_replay_says_how_many_windows_it_left_out_and_why(real_like, run_cli):
    _, train, _ = real_like
    code, out, err = run_cli("replay", train, "--vessel", "milliampere-4az", "--input", "commanded", "--json")
    assert code == 0, err
    got = json.loads(out)
    assert got["skipped_for"]["mode"] > 0 and got["skipped"] == got["skipped_for"]["mode"] + got["skipped_for"]["gaps"]
    code, out, err = run_cli("replay", train, "--vessel", "milliampere-4az", "--json")  # auto
    assert code == 0 and set(json.loads(out)["inputs"].values()) == {"thrusters"}


def test_a_log_without_a_mode_topic_uses_every_window_and_says_so(real_like, tmp_path, run_cli):
    from test_sysid import _without_topics

    _, train, _ = real_like
    bare = _without_topics(train, tmp_path / "nomode.mcap", ("/supervisor/mode",))
    code, out, err = run_cli("replay", bare, "--vessel", "milliampere-4az", "--input", "commanded", "--json")
    assert code == 0, err
    assert json.loads(out)["skipped_for"]["mode"] == 0
    assert "no control mode in the log" in err and "every window used" in err


def test_a_log_with_other_thrusters_than_the_vessel_exits_2_naming_both_and_the_match(real_like, run_cli):
    _, train, _ = real_like
    code, out, err = run_cli("replay", train, "--input", "thrusters")  # the default two-thruster vessel
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "the log has 4 thrusters, milliAmpere has 2" in err and "--vessel milliampere-4az" in err


def test_a_fit_on_a_bound_is_flagged(tmp_path):
    base = load_vessel("milliampere-4az")
    plant = apply_factors(base, {"damping_surge": 8.0})  # beyond the bound of 5
    log = _real_like_log(tmp_path / "heavy.mcap", plant, 41, 240.0, MILLIAMPERE_8HZ)
    result = identify(base, [load_trial(log)], parse_fit("damping_surge"), "thrusters", 10.0)
    assert result.parameters["damping_surge"]["at_bound"] is True
    assert any("damping_surge ended on its bound" in w for w in result.warnings)


def test_a_fit_worse_than_its_base_exits_3_writes_nothing_and_force_writes_it(real_like, tmp_path, run_cli, monkeypatch):
    import analytics.identify as ident

    _, train, _ = real_like
    real = ident.fit_factors

    def wrong(base, data, names, **kw):  # a converged fit that ended somewhere wrong
        fit = real(base, data, names, **kw)
        return ident.Fit({n: 3.0 for n in names}, True, fit.status, fit.iterations, fit.objective)

    monkeypatch.setattr(ident, "fit_factors", wrong)
    out = tmp_path / "v.toml"
    args = ("identify", train, "-o", out, "--vessel", "milliampere-4az", "--fit", "damping")
    code, stdout, err = run_cli(*args)
    assert code == 3 and "worse than the base vessel" in err and "nothing written" in err and "--force" in err
    assert not out.exists()
    code, stdout, err = run_cli(*args, "--force", "--json")
    assert code == 0 and out.exists() and json.loads(stdout)["worse_than_base"]


@pytest.mark.parametrize("command", ["identify", "replay"])
def test_json_stdout_is_one_object_even_on_a_first_ipopt_solve(real_like, tmp_path, command):
    """In a fresh process (IPOPT's banner comes from C, on file descriptor 1, on first use)."""
    _, train, _ = real_like
    args = [sys.executable, "-m", "dock", command, str(train), "--vessel", "milliampere-4az", "--json"]
    if command == "identify":
        args += ["-o", str(tmp_path / "v.toml"), "--fit", "damping"]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    json.loads(proc.stdout, strict=True)  # one object, nothing before or after it
