"""Rerun views: written .rrd files hold the expected entities and rows, and `rerun rrd verify` accepts them."""

from __future__ import annotations

import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
import rerun.chunk as rc

from helpers import META, synthetic_log
from sim.logwriter import write_mcap


@pytest.fixture(autouse=True)
def strict_rerun():
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(False)


def _style_only(chunk) -> bool:
    """A static chunk holding only a series' style (name and colour), not data."""
    names = [f.name for f in chunk.to_record_batch().schema if f.name != "rerun.controls.RowId"]
    return chunk.is_static and bool(names) and all(n.startswith("SeriesLines:") for n in names)


def rows_per_entity(path: Path) -> Counter:
    """Rows per entity; a series' static style row (name, colour) is not counted."""
    rows = Counter()
    for chunk in rc.RrdReader(path).store().stream():
        if not _style_only(chunk):
            rows[chunk.entity_path] += chunk.num_rows
    return rows


def series_styles(path: Path) -> dict[str, list[str]]:
    """entity -> the names its SeriesLines style gives it."""
    out = {}
    for chunk in rc.RrdReader(path).store().stream():
        if _style_only(chunk):
            batch = chunk.to_record_batch()
            out[chunk.entity_path] = [str(x) for x in batch.column("SeriesLines:names").to_pylist()[0]]
    return out


def verify(path: Path) -> None:
    exe = Path(sys.executable).with_name("rerun")
    out = subprocess.run([exe, "rrd", "verify", str(path)], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_view_of_a_trajectory_file(run_cli, s1_traj_file, tmp_path):
    rrd = tmp_path / "plan.rrd"
    code, out, err = run_cli("view", s1_traj_file, "--rrd", rrd)
    assert code == 0, err
    rows = rows_per_entity(rrd)
    for entity in (
        "/map/land",
        "/map/obstacles",
        "/map/astar",
        "/map/plan",
        "/map/goal",
        "/map/vessel",
        "/monitor/ned/vessel",
        "/monitor/body/force",
        "/power/percent_of_max",
        "/thrusters/1/rpm",
    ):
        assert rows[entity] > 0, entity
    n_nodes = 34  # S1: N = 33 steps
    assert rows["/thrusters/2/azimuth_deg"] == n_nodes and rows["/monitor/deviation/yaw_deg"] == n_nodes
    assert rows["/map/obstacles"] == 1  # static, one row holding every rectangle
    verify(rrd)
    assert "views without data" in err and "electrical power" in err


@pytest.mark.slow
def test_view_of_a_simulated_log(run_cli, plans, params, tmp_path):
    from sim.loop import SimConfig, simulate

    log = simulate(params, plans["s1"].t, plans["s1"].x, SimConfig(seed=2, extra_time_s=5.0))
    path = tmp_path / "s1.mcap"
    write_mcap(path, log, {"dock": {"scenario": "s1", "frame": "piren"}})
    rrd = tmp_path / "s1.rrd"
    code, _, err = run_cli("view", path, "--rrd", rrd)
    assert code == 0, err
    rows = rows_per_entity(rrd)
    K = len(log.t)
    for name in ("E_elec_kJ", "E_mech", "IAE", "IAEW", "DNO_m", "C", "AWT"):
        assert rows[f"/metrics/{name}"] == K, name
    assert rows["/power/percent_of_max"] == K and rows["/thrusters/1/rpm"] == K
    assert rows["/map/vessel"] == len(range(0, K, 10))  # spatial views at 1 Hz
    assert rows["/map/remaining"] == rows["/map/vessel"] and rows["/monitor/ned/force"] == rows["/map/vessel"]
    styles = series_styles(rrd)  # every series is named with its unit
    assert styles["/metrics/E_elec_kJ"] == ["E_elec_kJ [kJ]"] and styles["/thrusters/1/rpm"] == [
        "thruster 1 rpm [rpm]"
    ]
    assert styles["/monitor/deviation/yaw_deg"] == ["heading deviation [deg]"]
    verify(rrd)


@pytest.mark.slow
def test_a_log_with_missing_signals_still_gets_its_views(run_cli, tmp_path, monkeypatch):
    import sim.logwriter as lw

    keep = {tp: mt for tp, mt in lw.topics(2).items() if "motor_state" not in tp and "reference" not in tp}
    monkeypatch.setattr(lw, "topics", lambda n, **_: keep)
    original = lw.encoded_messages
    monkeypatch.setattr(
        lw, "encoded_messages", lambda *a, **k: [m for m in original(*a, **k) if m[1] in keep]
    )
    path = tmp_path / "partial.mcap"
    lw.write_mcap(path, synthetic_log(), META)
    rrd = tmp_path / "partial.rrd"
    code, _, err = run_cli("view", path, "--rrd", rrd)
    assert code == 0, err
    rows = rows_per_entity(rrd)
    assert rows["/map/vessel"] > 0 and rows["/map/track"] == 1 and rows["/metrics/C"] > 0
    assert "/map/reference" not in rows and "/power/percent_of_max" not in rows and "/metrics/IAE" not in rows
    assert "voltage_1" in err and "ref_north" in err  # says what is missing
    verify(rrd)


@pytest.mark.slow
def test_rrd_options_on_plan_simulate_and_analyze(run_cli, s1_traj_file, tmp_path):
    from planner_service import SCENARIOS_DIR

    code, _, err = run_cli(
        "plan",
        "--scenario",
        SCENARIOS_DIR / "s1.toml",
        "-o",
        tmp_path / "p.traj.json",
        "--rrd",
        tmp_path / "plan.rrd",
    )
    assert code == 0, err
    code, _, err = run_cli(
        "simulate",
        s1_traj_file,
        "-o",
        tmp_path / "s.mcap",
        "--extra-time",
        "2",
        "--rrd",
        tmp_path / "sim.rrd",
    )
    assert code == 0, err
    code, _, err = run_cli(
        "analyze", tmp_path / "s.mcap", "--db", tmp_path / "a.duckdb", "--rrd", tmp_path / "an.rrd"
    )
    assert code == 0, err
    for name in ("plan.rrd", "sim.rrd", "an.rrd"):
        assert rows_per_entity(tmp_path / name)["/map/vessel"] > 0
    code, _, err = run_cli("view", s1_traj_file)
    assert code == 2 and "--rrd" in err


def test_the_rrd_holds_the_map_view_on_tiles_and_one_recording_per_log(run_cli, tmp_path):
    """Track, plan land and goal as latitude/longitude (a MapView beside the local map), near the
    bundled map's geodetic origin; two logs of the same name in different folders get different
    recording ids (from the log's hash), so a viewer never merges them."""
    from planner_service import DEFAULT_MAP
    from planner_service.maps import load_map

    lat0, lon0 = load_map(DEFAULT_MAP).origin
    logs = []
    for folder, offset in (("a", 1.5), ("b", 0.5)):
        (tmp_path / folder).mkdir()
        logs.append(
            write_mcap(tmp_path / folder / "s2.mcap", synthetic_log(offset_m=offset), META)
            and tmp_path / folder / "s2.mcap"
        )
    rrds = []
    for k, log in enumerate(logs):
        rrds.append(tmp_path / f"v{k}.rrd")
        code, _, err = run_cli("view", log, "--rrd", rrds[-1])
        assert code == 0, err
    rows = rows_per_entity(rrds[0])
    assert {"/geo/land", "/geo/track", "/geo/goal", "/geo/vessel"} <= set(rows)
    track = next(ch for ch in rc.RrdReader(rrds[0]).store().stream() if ch.entity_path == "/geo/track")
    lat, lon = track.to_record_batch().column("GeoLineStrings:line_strings").to_pylist()[0][0][0]
    assert abs(lat - lat0) < 0.02 and abs(lon - lon0) < 0.05  # the harbour, not (0, 0)
    ids = [rc.RrdReader(p).recordings()[0].recording_id for p in rrds]
    assert ids[0] != ids[1] and all(i.startswith("s2.mcap-") for i in ids)


def test_a_long_series_is_drawn_as_its_envelope_with_every_extreme():
    """Figures of a long run draw each series' min and max per time bucket: the extremes (a spike
    of one sample included) and the time order survive; a short series is drawn as it is."""
    from analytics.plots import PLOT_POINTS, envelope

    rng = np.random.default_rng(2)
    t = np.arange(1_000_003) * 0.5
    y = np.cumsum(rng.normal(size=t.size))
    y[777_777] += 500.0  # one sample's spike
    te, ye = envelope(t, y)
    assert len(ye) <= PLOT_POINTS and (np.diff(te) >= 0).all()
    assert ye.max() == y.max() and ye.min() == y.min() and te[0] == t[0]
    short = np.arange(10.0)
    assert envelope(short, short)[1] is short


def test_the_view_draws_the_safety_domain_the_planner_keeps(monkeypatch):
    """The Rerun view's vessel domains are sim.traffic.clearance.domain_radius (hull circle + safety
    radius + 2 sigma, capped at 6 m): a predicted boat 10 min ahead is drawn capped, as planned."""
    import numpy as np

    from analytics import views
    from sim.traffic.clearance import UNCERTAINTY_CAP_M, domain_radius
    from sim.traffic.vessels import TrafficVessel

    drawn = {}
    monkeypatch.setattr(
        views, "_strips_over_time", lambda entity, d, strips, *a: drawn.setdefault(entity, strips)
    )
    monkeypatch.setattr(views.rr, "log", lambda *a, **k: None)
    boat = TrafficVessel(
        "boat", 6.0, 2.0, state=(1000.0, 50.0, 0.0, 0.0, 0.5), sigma0_m=1.0, sigma_growth_mps=0.2
    )
    t = np.arange(0.0, 600.0, 1.0)
    d = views.ViewData("plan", t, vessels=[boat], vessel_clock_s=1000.0, safety_radius_m=3.0)
    views._log_vessels(d, np.arange(0, len(t), 60))
    ring = np.asarray(drawn["traffic/vessel_0/domain"])  # (k, 33, 2) [east, -north]
    centre = boat.position(1000.0 + t[::60])
    radius = np.hypot(ring[:, 0, 0] - centre[:, 1], -ring[:, 0, 1] - centre[:, 0])
    np.testing.assert_allclose(radius, domain_radius(boat, 1000.0 + t[::60], 3.0), rtol=1e-9)
    assert radius.max() == pytest.approx(boat.radius_m + 3.0 + UNCERTAINTY_CAP_M)


def test_the_view_draws_each_encounter_at_its_cpa_with_its_type_and_passing_side(monkeypatch):
    """An encounter is a line from the ferry to the vessel at the CPA, labelled with its type, the
    ferry's duty, the side she passed on and the verdicts; red when a rule was broken."""
    import numpy as np

    from analytics import views
    from sim.traffic.vessels import TrafficVessel

    logged = {}
    monkeypatch.setattr(views, "_strips_over_time", lambda *a: None)
    monkeypatch.setattr(views.rr, "log", lambda entity, value, **k: logged.setdefault(entity, value))
    boat = TrafficVessel("boat", 6.0, 2.0, state=(0.0, 50.0, -40.0, np.pi / 2, 0.5))
    t = np.arange(0.0, 120.0, 1.0)
    pose = np.vstack([0.5 * t, np.zeros_like(t), np.zeros_like(t)])
    judged = {"vessel_id": "boat", "type": "crossing", "ferry_role": "stand-on", "rule": "17", "tcpa_s": 80.0,
              "passing_side": "port", "verdicts": {"8": "kept", "17": "broken: turned 25 deg to port"}}  # fmt: skip
    d = views.ViewData("log", t, pose=pose, vessels=[boat], encounters=[judged])
    views._log_vessels(d, np.arange(0, len(t), 10))
    line = logged["traffic/vessel_0/encounter"]
    label = line.labels.as_arrow_array().to_pylist()[0]  # rerun's component batch
    assert label.startswith("crossing: the ferry stand-on (rule 17), passed on the ferry's port")
    assert "rule 17 broken: turned 25 deg to port" in label
    ends = np.array(line.strips.as_arrow_array().to_pylist()[0])
    np.testing.assert_allclose(ends[0], [0.0, -40.0])  # the ferry at t = 80 s: north 40 m (view: east, -north)
    np.testing.assert_allclose(ends[1], boat.position(np.array([80.0]))[0][[1, 0]] * [1, -1])
    assert views.encounter_label({"type": "none"}).startswith("none")
