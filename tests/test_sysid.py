"""Sim-to-real: replay logs against the model, identify the vessel from logs (issue 32).

The logs are simulated by the project (sim.excitation's manoeuvres flown by the DP) with a
perturbed vessel as the plant, milliAmpere's navigation rate (3.7 Hz) and noise, so the truth is
known; they are written as real MCAP files and read back through the analytics readers."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from analytics.identify import apply_factors, identify, parse_fit, with_thrust_gain
from analytics.replay import load_trial, replay
from dock.pipeline import fly_excitation, write_log
from sim.loop import SimConfig
from sim.navigation import MILLIAMPERE
from sim.vessel import load_vessel

TRUTH = {
    "damping_surge": 1.5,
    "damping_sway": 1.5,
    "damping_yaw": 1.5,
    "damping_cross": 1.5,
    "added_m11": 1.2,
}
TRUE_GAIN = 0.6


def _log(path: Path, model, plant, seed: int, duration_s: float, dofs=None, navigation=MILLIAMPERE) -> Path:
    flight = fly_excitation(model, duration_s, SimConfig(seed=seed, extra_time_s=0.0), plant=plant, dofs=dofs,
                            navigation=navigation)  # fmt: skip
    write_log(flight, path, {"test": "sysid"}, mode="excitation")
    return path


@pytest.fixture(scope="module")
def perturbed_logs(tmp_path_factory):
    """A 10-minute training log and a differently excited validation log (another seed's steps)."""
    base = load_vessel()
    truth = with_thrust_gain(apply_factors(base, TRUTH), TRUE_GAIN)
    d = tmp_path_factory.mktemp("sysid")
    return (
        base,
        _log(d / "train.mcap", base, truth, 11, 600.0),
        _log(d / "validate.mcap", base, truth, 12, 300.0),
    )


def test_identify_recovers_every_excited_parameter_within_10_percent(perturbed_logs):
    base, train, validate = perturbed_logs
    result = identify(base, [load_trial(train)], parse_fit("damping,thrust,added_mass"), "thrusters", 10.0,
                      [load_trial(validate)])  # fmt: skip
    truth = TRUTH | {"thrust_gain": TRUE_GAIN}
    for name, entry in result.parameters.items():
        assert entry["fitted"], name
        expected = truth.get(name, 1.0)
        assert entry["value"] == pytest.approx(expected, rel=0.10), (name, entry)
        assert 0 < entry["stderr"] < 0.5 * expected, (name, entry)
    # the identified vessel predicts the held-out log at least 3x better than the base vessel
    errors = result.errors["validate"]
    for dof in ("u", "v", "r", "north", "east", "heading"):
        assert 3 * errors["model"][dof]["median"] < errors["base"][dof]["median"], dof


def test_replay_of_a_noise_free_log_flown_by_the_same_vessel_is_integration_error_only(tmp_path):
    base = load_vessel()
    log = _log(tmp_path / "clean.mcap", base, None, 3, 120.0, navigation=None)
    result = replay([log], base, "thrusters")
    e = result.errors["model"]
    assert e["u"]["p90"] < 2e-3 and e["v"]["p90"] < 2e-3 and e["r"]["p90"] < 0.02  # m/s, m/s, deg/s
    assert e["north"]["p90"] < 5e-3 and e["heading"]["p90"] < 0.1  # m, deg
    cv = result.errors["constant_velocity"]
    assert cv["u"]["median"] > 20 * e["u"]["median"]  # the reference is far off on the same windows
    assert result.windows == 23 and result.skipped == 0  # every 5 s over 120 s, 10 s long


def test_a_log_without_sway_excitation_keeps_the_sway_parameters_and_says_so(tmp_path):
    base = load_vessel()
    log = _log(tmp_path / "nosway.mcap", base, None, 5, 300.0, dofs=("surge",))
    result = identify(base, [load_trial(log)], parse_fit("damping,added_mass"), "thrusters", 10.0)
    for name in ("damping_sway", "damping_cross", "added_m22"):
        assert not result.parameters[name]["fitted"] and result.parameters[name]["value"] == 1.0
        assert any(w.startswith(name) and "RMS v" in w for w in result.warnings), result.warnings
    assert result.parameters["damping_surge"]["fitted"]


def _without_topics(src: Path, dst: Path, prefixes: tuple[str, ...]) -> Path:
    """A copy of an MCAP log without the topics that start with `prefixes`."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    with src.open("rb") as fin, dst.open("wb") as fout:
        reader = make_reader(fin)
        w = Writer(fout)
        w.start(profile="ros2", library="test")
        schemas, channels = {}, {}
        for schema, channel, message in reader.iter_messages():
            if channel.topic.startswith(prefixes):
                continue
            if schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = w.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id]
                )
            w.add_message(channels[channel.id], message.log_time, message.data, message.publish_time)
        w.finish()
    return dst


def test_a_log_without_the_control_action_and_the_thrusters_exits_2_naming_them(tmp_path, run_cli):
    log = _log(tmp_path / "full.mcap", load_vessel(), None, 7, 60.0)
    bare = _without_topics(log, tmp_path / "bare.mcap", ("/dynamic_positioning", "/actuators", "/actuator_ref"))
    code, out, err = run_cli("replay", str(bare), "--input", "commanded")
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "/dynamic_positioning/control_action" in err and "neither input is in the log" in err
    code, out, err = run_cli("identify", str(bare), "-o", str(tmp_path / "v.toml"), "--input", "thrusters")
    assert code == 2 and "/actuators/actuator_<i>" in err and not (tmp_path / "v.toml").exists()
    # one input present: the message names the other that would work
    no_dp = _without_topics(log, tmp_path / "nodp.mcap", ("/dynamic_positioning",))
    code, out, err = run_cli("replay", str(no_dp), "--input", "commanded")
    assert code == 2 and "--input thrusters would work" in err
    code, out, err = run_cli("replay", str(no_dp), "--json")  # auto: the thrusters, which it has
    assert code == 0 and set(json.loads(out)["inputs"].values()) == {"thrusters"}, err


def test_too_little_data_exits_2_with_the_counts(tmp_path, run_cli):
    log = _log(tmp_path / "short.mcap", load_vessel(), None, 8, 40.0)
    code, out, err = run_cli("identify", str(log), "-o", str(tmp_path / "v.toml"), "--input", "thrusters")
    assert code == 2 and "too little data: 4 window(s) of 10 s" in err and "parameter(s)" in err, err
    assert not (tmp_path / "v.toml").exists()


def test_dock_identify_writes_a_complete_vessel_file_with_provenance_and_replay_reads_it(
    perturbed_logs, tmp_path, run_cli
):
    import tomllib

    _, train, validate = perturbed_logs
    out = tmp_path / "identified.toml"
    code, stdout, err = run_cli("identify", str(train), "-o", str(out), "--input", "thrusters", "--fit", "damping,thrust",
                                "--json")  # fmt: skip
    assert code == 0, err
    report = json.loads(stdout)
    assert report["output"] == str(out) and set(report["parameters"]) == {
        "damping_surge", "damping_sway", "damping_yaw", "damping_cross", "thrust_gain"}  # fmt: skip
    assert set(report["errors"]["train"]) == {"model", "base", "constant_velocity"}
    doc = tomllib.loads(out.read_text())
    assert doc["provenance"]["logs"][0]["sha256"] == load_trial(train).sha256
    assert doc["stderr"]["thrust_gain"] > 0
    identified = load_vessel(out)  # a complete vessel file
    assert identified.thrusters[0].k_forward == pytest.approx(
        load_vessel().thrusters[0].k_forward * report["parameters"]["thrust_gain"]["value"]
    )
    code, stdout, err = run_cli("replay", str(validate), "--vessel", str(out), "--compare", str(load_vessel().source),
                                "--input", "thrusters", "--json")  # fmt: skip
    assert code == 0, err
    replayed = json.loads(stdout)
    assert set(replayed) == {"windows", "skipped", "skipped_for", "horizon_s", "inputs", "errors", "notes"}
    assert set(replayed["errors"]) == {"model", "constant_velocity", "compare"}
    assert set(replayed["errors"]["model"]) == {"u", "v", "r", "north", "east", "heading"}
    assert replayed["errors"]["model"]["u"]["median"] < replayed["errors"]["compare"]["u"]["median"]


@pytest.mark.parametrize(
    "key, value, message",
    [
        ("X_u = -27.632", "X_u = 27.632", "[damping] X_u = 27.632: must be <= 0 (dissipative)"),
        ("m22 = 2533.911", "m22 = -1.0", "[inertia] m11, m22, m23, m32, m33: M must be positive definite"),
        (
            "k_reverse = 4.0e-4            # reverse",
            "k_reverse = 0.0 # reverse",
            "k_reverse = 0: must be > 0",
        ),
        ("m33 = 5068.910\n", "", "[inertia] lacks m33"),
    ],
)
def test_an_unphysical_vessel_file_exits_2_naming_the_key(tmp_path, run_cli, key, value, message):
    text = Path(load_vessel().source).read_text()
    assert key in text
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace(key, value, 1))
    code, out, err = run_cli("replay", str(bad), "--vessel", str(bad))
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err


def test_a_fit_that_does_not_converge_exits_3_and_writes_nothing(tmp_path, run_cli, monkeypatch):
    import analytics.identify as ident

    log = _log(tmp_path / "trial.mcap", load_vessel(), None, 9, 120.0)
    real = ident.fit_factors
    monkeypatch.setattr(ident, "fit_factors", lambda base, data, names, **kw: real(base, data, names, max_iter=1))
    out = tmp_path / "v.toml"
    code, stdout, err = run_cli(
        "identify", str(log), "-o", str(out), "--input", "thrusters", "--fit", "damping"
    )
    assert code == 3 and "did not converge" in err and "nothing written" in err, err
    assert not out.exists()
