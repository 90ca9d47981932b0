"""The gRPC planning service against a real server on 127.0.0.1 with an OS-chosen port."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time

import grpc
import pytest
from grpc_health.v1 import health_pb2, health_pb2_grpc

from planner_service import MAPS_DIR
from planner_service.messages import plan_request_msg
from planner_service.planner import PlanOptions
from planner_service.proto import docking_pb2 as pb
from planner_service.proto import docking_pb2_grpc as pb_grpc
from planner_service.server import start_server


@pytest.fixture(scope="module")
def server():
    running = start_server("127.0.0.1", 0, MAPS_DIR, workers=2, queue_size=2)
    yield running
    running.stop(2.0)


@pytest.fixture
def stub(server):
    with grpc.insecure_channel(f"127.0.0.1:{server.port}") as ch:
        yield pb_grpc.DockingPlannerStub(ch)


def request_for(scenarios, harbour, name, **options):
    sc = scenarios[name]
    opts = PlanOptions(max_time_s=sc.max_time_s, docking=sc.docking, **options)
    return plan_request_msg(harbour, sc.start, sc.goal, opts, name)


def test_unary_plan(stub, scenarios, harbour):
    resp = stub.Plan(request_for(scenarios, harbour, "s1"), timeout=120)
    assert resp.ok, resp.reason
    assert resp.trajectory.verification.safe and resp.trajectory.solver.converged
    assert json.loads(resp.summary_json)["n_steps"] == len(resp.trajectory.inputs)
    assert resp.request_id


def test_forecast_aware_plan_over_grpc(stub, scenarios, harbour):
    """The optional forecast of a request reaches the planner and is recorded in the trajectory."""
    req = request_for(scenarios, harbour, "s1")
    req.forecast.CopyFrom(pb.Forecast(wind_speed_mps=6.0, wind_from_deg=315.0))
    resp = stub.Plan(req, timeout=120)
    assert resp.ok, resp.reason
    assert resp.trajectory.forecast.wind_speed_mps == 6.0
    calm = stub.Plan(request_for(scenarios, harbour, "s1"), timeout=120)
    assert resp.trajectory.energy > calm.trajectory.energy  # the wind costs energy the calm plan does not see


def test_a_request_plans_for_its_own_inline_vessel_file(stub, scenarios, harbour):
    from pathlib import Path

    from analytics.identify import apply_factors
    from sim.vessel import load_vessel, parse_vessel, vessel_toml

    heavy = vessel_toml(apply_factors(load_vessel(), {"added_m11": 2.0, "added_m22": 2.0, "added_m33": 2.0}))
    req = request_for(scenarios, harbour, "s1")
    req.vessel_toml = heavy
    resp = stub.Plan(req, timeout=120)
    assert resp.ok, resp.reason
    assert resp.trajectory.vessel_sha256 == parse_vessel(heavy, "x").sha256
    default = stub.Plan(request_for(scenarios, harbour, "s1"), timeout=120)
    assert default.trajectory.vessel_sha256 == load_vessel().sha256 == default.trajectory.vessel.config_sha256
    assert resp.trajectory.energy != pytest.approx(default.trajectory.energy, rel=1e-3)
    assert Path(load_vessel().source).is_file()


def test_streamed_plan_reports_progress(stub, scenarios, harbour):
    kinds = [
        ev.WhichOneof("event") for ev in stub.PlanStream(request_for(scenarios, harbour, "s2"), timeout=120)
    ]
    assert kinds[0] == "queued" and kinds[1] == "accepted" and kinds[2] == "astar"
    assert "progress" in kinds and kinds[-1] == "result"
    assert kinds.index("astar") < kinds.index("progress")


def test_concurrent_requests(server, scenarios, harbour):
    results = []

    def one():
        with grpc.insecure_channel(f"127.0.0.1:{server.port}") as ch:
            results.append(
                pb_grpc.DockingPlannerStub(ch).Plan(request_for(scenarios, harbour, "s1"), timeout=120).ok
            )

    threads = [threading.Thread(target=one) for _ in range(4)]  # 2 run, 2 wait in the queue
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results == [True] * 4


def slow_request(scenarios, harbour):
    """Slow by construction, on any machine: 0.1 s steps at 0.05 m/s make ~6400 nodes for S1."""
    req = request_for(scenarios, harbour, "s1", time_step_s=0.1, average_speed_mps=0.05)
    req.options.max_time_s = 0.0  # no cap on N
    return req


@pytest.mark.slow
def test_deadline_mid_solve_frees_the_worker(server, stub, scenarios, harbour):
    before = server.pool.stats["cancelled"]
    with pytest.raises(grpc.RpcError) as err:
        stub.Plan(slow_request(scenarios, harbour), timeout=2.0)
    assert err.value.code() == grpc.StatusCode.DEADLINE_EXCEEDED
    resp = stub.Plan(request_for(scenarios, harbour, "s1"), timeout=120)  # served right after
    assert resp.ok
    deadline = time.monotonic() + 30
    while server.pool.stats["cancelled"] == before and time.monotonic() < deadline:
        time.sleep(0.05)
    assert server.pool.stats["cancelled"] > before  # the S3 solve was stopped, not left to finish


@pytest.mark.slow
def test_cancellation_stops_the_solve(server, stub, scenarios, harbour):
    before = server.pool.stats["cancelled"]
    call = stub.PlanStream(slow_request(scenarios, harbour), timeout=120)
    for ev in call:
        if ev.WhichOneof("event") == "progress":
            call.cancel()
            break
    deadline = time.monotonic() + 30
    while server.pool.stats["cancelled"] == before and time.monotonic() < deadline:
        time.sleep(0.05)
    assert server.pool.stats["cancelled"] == before + 1
    assert stub.Plan(request_for(scenarios, harbour, "s1"), timeout=120).ok
    assert not server.pool.live


@pytest.mark.parametrize(
    "edit, code, message",
    [
        (
            lambda r: setattr(r.start, "north", math.nan),
            grpc.StatusCode.INVALID_ARGUMENT,
            "start.north: must be finite",
        ),
        (
            lambda r: setattr(r.goal, "east", math.inf),
            grpc.StatusCode.INVALID_ARGUMENT,
            "goal.east: must be finite",
        ),
        (
            lambda r: setattr(r.options, "time_step_s", 0.0),
            grpc.StatusCode.INVALID_ARGUMENT,
            "option time_step_s",
        ),
        (lambda r: setattr(r.options, "method", "magic"), grpc.StatusCode.INVALID_ARGUMENT, "option method"),
        (
            lambda r: setattr(r, "map_id", "atlantis"),
            grpc.StatusCode.NOT_FOUND,
            "map_id 'atlantis' is not registered",
        ),
        (lambda r: r.ClearField("map_id"), grpc.StatusCode.INVALID_ARGUMENT, "give map_id or map_json"),
        (
            lambda r: setattr(r, "map_json", "{not json"),
            grpc.StatusCode.INVALID_ARGUMENT,
            "map_json: not valid JSON",
        ),
        (
            lambda r: setattr(r.start, "east", -368.0),
            grpc.StatusCode.INVALID_ARGUMENT,
            "inside land polygon 26",
        ),
        (lambda r: setattr(r, "map_json", " " * (9 * 1024 * 1024)), grpc.StatusCode.RESOURCE_EXHAUSTED, ""),
        (lambda r: setattr(r.start, "heading", 1e300), grpc.StatusCode.INVALID_ARGUMENT, "start.heading"),
        (  # the planner's work bounds apply in the service too
            lambda r: setattr(r.goal, "north", 1e6),
            grpc.StatusCode.INVALID_ARGUMENT,
            "outside map trondheim's extent",
        ),
        (
            lambda r: setattr(r, "map_json", json.dumps({"frame": "x", "polygons": [1]})),
            grpc.StatusCode.INVALID_ARGUMENT,
            "frame must be an object",
        ),
        (
            lambda r: setattr(r, "map_json", json.dumps({"type": "FeatureCollection", "features": 5})),
            grpc.StatusCode.INVALID_ARGUMENT,
            "'features' must be a list",
        ),
        (
            lambda r: setattr(r.forecast, "wind_speed_mps", 25.0),
            grpc.StatusCode.INVALID_ARGUMENT,
            "outside the wind model's validity (0..20 m/s)",
        ),
        (
            lambda r: setattr(r.forecast, "current_towards_deg", math.nan),
            grpc.StatusCode.INVALID_ARGUMENT,
            "current direction nan must be finite",
        ),
        (
            lambda r: setattr(r, "vessel_id", "nobody"),
            grpc.StatusCode.NOT_FOUND,
            "vessel_id 'nobody' is not registered",
        ),
        (
            lambda r: setattr(r, "vessel_toml", "[vessel]\nname = 'x'\n"),
            grpc.StatusCode.INVALID_ARGUMENT,
            "vessel_toml: [limits] lacks max_surge_mps",
        ),
          (  # the library's field, not `dock plan`'s flag (--safety-radius)
            lambda r: _far_boat(r, safety_radius_m=300.0),
            grpc.StatusCode.INVALID_ARGUMENT,
            "safety_radius_m 300: must be in [0, 200] m",
        ),
    ],
)
def test_bad_requests(stub, scenarios, harbour, edit, code, message):
    req = request_for(scenarios, harbour, "s1")
    req.start.north, req.start.east = -452.0, -334.0
    edit(req)
    with pytest.raises(grpc.RpcError) as err:
        stub.Plan(req, timeout=30)
    assert err.value.code() == code
    assert message in err.value.details()
    assert "Traceback" not in (err.value.details() or "")
    assert "--" not in (err.value.details() or "")  # a gRPC client set fields, not command-line flags


def _far_boat(req, safety_radius_m: float) -> None:
    req.traffic.safety_radius_m = safety_radius_m
    boat = req.traffic.vessels.add(id="boat", length_m=6.0, beam_m=2.0, ais_class="A")
    boat.state.t_unix, boat.state.north, boat.state.east = 1.8e9, 0.0, 0.0


def test_planner_errors_reach_the_client_as_invalid_argument(stub, scenarios, harbour):
    req = request_for(scenarios, harbour, "s1")
    req.start.north, req.start.east = -426.13, -345.15  # in water, inside the quay's obstacle band
    with pytest.raises(grpc.RpcError) as err:
        stub.Plan(req, timeout=30)
    assert err.value.code() == grpc.StatusCode.INVALID_ARGUMENT
    assert "obstacle band of polygon 26" in err.value.details()


def test_health_and_maps(server, stub):
    with grpc.insecure_channel(f"127.0.0.1:{server.port}") as ch:
        health = health_pb2_grpc.HealthStub(ch)
        for service in ("", "docking.v1.DockingPlanner"):
            resp = health.Check(health_pb2.HealthCheckRequest(service=service), timeout=5)
            assert resp.status == health_pb2.HealthCheckResponse.SERVING
    maps = stub.ListMaps(pb.ListMapsRequest(), timeout=5).maps
    assert [m.id for m in maps] == ["trondheim"] and maps[0].frame == "piren"


@pytest.mark.slow
def test_full_queue_answers_resource_exhausted(scenarios, harbour):
    running = start_server("127.0.0.1", 0, MAPS_DIR, workers=1, queue_size=0)
    try:
        with grpc.insecure_channel(f"127.0.0.1:{running.port}") as ch:
            stub = pb_grpc.DockingPlannerStub(ch)
            busy = stub.PlanStream(request_for(scenarios, harbour, "s3"), timeout=120)
            next(busy)  # queued: the only worker is taken
            with pytest.raises(grpc.RpcError) as err:
                stub.Plan(request_for(scenarios, harbour, "s1"), timeout=30)
            assert err.value.code() == grpc.StatusCode.RESOURCE_EXHAUSTED
            assert [ev.WhichOneof("event") for ev in busy][-1] == "result"
    finally:
        running.stop(2.0)


@pytest.mark.slow
def test_sigterm_drains_in_flight_requests(scenarios, harbour):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "dock", "serve", "--port", "0", "--workers", "1"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        line = proc.stdout.readline()
        assert "listening on 127.0.0.1:" in line, line + proc.stderr.read()
        port = int(line.split("127.0.0.1:")[1].split()[0])
        with grpc.insecure_channel(f"127.0.0.1:{port}") as ch:
            call = pb_grpc.DockingPlannerStub(ch).PlanStream(
                request_for(scenarios, harbour, "s3"), timeout=120
            )
            for ev in call:
                if ev.WhichOneof("event") == "accepted":
                    proc.send_signal(signal.SIGTERM)
                    break
            kinds = [ev.WhichOneof("event") for ev in call]
            assert kinds[-1] == "result"
        assert proc.wait(timeout=60) == 0
        assert "stopped" in proc.stdout.read()
    finally:
        if proc.poll() is None:
            proc.kill()


@pytest.mark.slow
def test_cli_plan_via_server_writes_the_same_file(server, run_cli, tmp_path):
    from planner_service import SCENARIOS_DIR

    remote, local = tmp_path / "remote.traj.json", tmp_path / "local.traj.json"
    depart = "1800000000"  # the same departure for both: it is part of the file (default: now)
    code, _, err = run_cli(
        "plan", "--server", f"127.0.0.1:{server.port}", "--scenario", SCENARIOS_DIR / "s2.toml", "-o", remote,
        "--depart", depart,
    )  # fmt: skip
    assert code == 0, err
    code, _, err = run_cli("plan", "--scenario", SCENARIOS_DIR / "s2.toml", "-o", local, "--depart", depart)
    assert code == 0, err
    assert json.loads(remote.read_text())["departure_unix"] == float(depart)

    def without_timing(path):
        d = json.loads(path.read_text())
        d["provenance"].pop("created_utc")
        for k in ("solve_time_s", "build_time_s", "astar_time_s", "total_time_s"):
            d["solver"].pop(k)
        return d

    assert without_timing(remote) == without_timing(local)
    code, _, err = run_cli(
        "plan",
        "--server",
        f"127.0.0.1:{server.port}",
        "--scenario",
        SCENARIOS_DIR / "s1.toml",
        "--start=-452,-368,0",
        "-o",
        tmp_path / "x.json",
    )
    assert code == 2 and "inside land polygon 26" in err


@pytest.mark.slow
def test_a_killed_worker_is_noticed_answered_and_replaced(scenarios, harbour):
    running = start_server("127.0.0.1", 0, MAPS_DIR, workers=2, queue_size=2)
    try:
        with grpc.insecure_channel(f"127.0.0.1:{running.port}") as ch:
            stub = pb_grpc.DockingPlannerStub(ch)
            health_stub = health_pb2_grpc.HealthStub(ch)
            call = stub.PlanStream(slow_request(scenarios, harbour), timeout=60)
            worker = None
            with pytest.raises(grpc.RpcError) as err:
                for ev in call:
                    if ev.WhichOneof("event") == "accepted" and worker is None:
                        worker = int(ev.accepted.worker.split("-")[1])
                        os.kill(running.pool.workers[worker].pid, signal.SIGKILL)
            # answered by the supervisor, long before the call's 60 s deadline
            assert err.value.code() == grpc.StatusCode.UNAVAILABLE
            assert "worker died" in err.value.details() and "request id" in err.value.details()
            assert running.pool.wait_ready(60)  # a replacement took its place ...
            assert stub.Plan(request_for(scenarios, harbour, "s1"), timeout=120).ok  # ... and serves
            # with every worker dead, health says NOT_SERVING until a replacement is ready
            seen = set()
            for p in list(running.pool.workers):
                os.kill(p.pid, signal.SIGKILL)
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline:
                status = health_stub.Check(health_pb2.HealthCheckRequest(service=""), timeout=5).status
                seen.add(status)
                if (
                    health_pb2.HealthCheckResponse.NOT_SERVING in seen
                    and status == health_pb2.HealthCheckResponse.SERVING
                ):
                    break
                time.sleep(0.02)
            assert health_pb2.HealthCheckResponse.NOT_SERVING in seen
            assert status == health_pb2.HealthCheckResponse.SERVING
            assert running.pool.stats["workers_replaced"] == 3
    finally:
        running.stop(2.0)


def test_the_typed_plan_summary_round_trips_every_field_of_dock_plan_json(stub, scenarios, harbour):
    from planner_service.messages import summary_dict, summary_msg

    resp = stub.Plan(request_for(scenarios, harbour, "s1"), timeout=120)
    typed = summary_dict(resp.summary)
    assert typed == pytest.approx(json.loads(resp.summary_json))  # the deprecated string says the same
    keys = {"status", "converged", "safe", "duration_s", "n_steps", "energy", "min_clearance_m", "astar_time_s",
            "solve_time_s", "build_time_s", "total_time_s", "iterations", "rounds", "attempts", "ok", "reason"}  # fmt: skip
    assert set(typed) == keys and isinstance(typed["n_steps"], int)
    assert summary_dict(summary_msg(typed)) == typed
    assert summary_dict(summary_msg({**typed, "min_clearance_m": None}))["min_clearance_m"] is None
    unit = pb.State.DESCRIPTOR.fields_by_name["heading"].GetOptions().Extensions[pb.unit]
    assert unit.startswith("rad")  # the unit a reflection client sees


def _reflection(port: int, version: str, request) -> list:
    """One reflection request on the v1 or v1alpha protocol (the v1 protocol is v1alpha's messages)."""
    from grpc_reflection.v1alpha import reflection_pb2 as rpb

    method = f"/grpc.reflection.{version}.ServerReflection/ServerReflectionInfo"
    with grpc.insecure_channel(f"127.0.0.1:{port}") as ch:
        call = ch.stream_stream(
            method,
            request_serializer=rpb.ServerReflectionRequest.SerializeToString,
            response_deserializer=rpb.ServerReflectionResponse.FromString,
        )
        return list(call(iter([rpb.ServerReflectionRequest(**request)]), timeout=10))


def _reflection_services(port: int, version: str) -> list[str]:
    """What a grpcurl-like client lists through reflection."""
    responses = _reflection(port, version, {"list_services": ""})
    return sorted(s.name for s in responses[0].list_services_response.service)


def _describe(port: int, version: str, symbol: str):
    """The packages of a file_containing_symbol answer: what `grpcurl describe` asks for each service."""
    from google.protobuf import descriptor_pb2

    (resp,) = _reflection(port, version, {"file_containing_symbol": symbol})
    assert not resp.HasField("error_response"), (version, symbol, resp.error_response.error_message)
    protos = resp.file_descriptor_response.file_descriptor_proto
    return {descriptor_pb2.FileDescriptorProto.FromString(b).package for b in protos}


def test_reflection_answers_v1_and_v1alpha_and_health_lists_the_services(server):
    for version in ("v1", "v1alpha"):
        names = _reflection_services(server.port, version)
        assert "docking.v1.DockingPlanner" in names and "grpc.reflection.v1.ServerReflection" in names, (
            version
        )
        for symbol in names:  # grpcurl describe (no symbol): every listed service describes itself
            assert symbol.rsplit(".", 1)[0] in _describe(server.port, version, symbol), symbol
    with grpc.insecure_channel(f"127.0.0.1:{server.port}") as ch:
        listed = health_pb2_grpc.HealthStub(ch).List(health_pb2.HealthListRequest(), timeout=10)
    assert listed.statuses["docking.v1.DockingPlanner"].status == health_pb2.HealthCheckResponse.SERVING


def test_every_request_logs_one_line_when_it_ends(stub, scenarios, harbour, caplog):
    import logging

    with caplog.at_level(logging.INFO, logger="dock.serve"):
        resp = stub.Plan(request_for(scenarios, harbour, "s1"), timeout=120)
        bad = request_for(scenarios, harbour, "s1")
        bad.map_id = "nowhere"
        with pytest.raises(grpc.RpcError):
            stub.Plan(bad, timeout=30)
    done = [r.getMessage() for r in caplog.records if ": done: " in r.getMessage()]
    assert any(resp.request_id in m and "OK" in m for m in done), done
    assert any("NOT_FOUND" in m for m in done), done


@pytest.mark.slow
def test_a_crossing_planned_on_the_server_equals_the_in_process_one(server, run_cli, tmp_path):
    remote, local = tmp_path / "remote.traj.json", tmp_path / "local.traj.json"
    args = ("--from-berth", "ravnkloa", "--to-berth", "canal-north", "--depart", "1800000000")
    code, _, err = run_cli("plan", "--server", f"127.0.0.1:{server.port}", *args, "-o", remote)
    assert code == 0, err
    code, _, err = run_cli("plan", *args, "-o", local)
    assert code == 0, err
    r, loc = json.loads(remote.read_text()), json.loads(local.read_text())
    assert r["from_berth"] == "ravnkloa" and r["to_berth"] == "canal-north"
    assert r["phases"] == loc["phases"] and r["states"] == loc["states"]
    code, _, err = run_cli("plan", "--server", f"127.0.0.1:{server.port}", "--from-berth", "nowhere",
                           "--to-berth", "ravnkloa", "-o", tmp_path / "x.json")  # fmt: skip
    assert code == 2 and "no such berth" in err


def test_a_plan_around_traffic_on_the_server_equals_the_in_process_one(server, run_cli, tmp_path):
    """The request carries the vessels (docking.v1.Traffic) and the departure; the file records them."""
    remote, local = tmp_path / "remote.traj.json", tmp_path / "local.traj.json"
    args = ("--scenario", "s3-crossing-boat", "--json")
    code, out, err = run_cli("plan", "--server", f"127.0.0.1:{server.port}", *args, "-o", remote)
    assert code == 0, err
    summary = json.loads(out)
    assert summary["min_vessel_distance_m"] >= 5.0
    code, _, err = run_cli("plan", *args, "-o", local)
    assert code == 0, err
    r, loc = json.loads(remote.read_text()), json.loads(local.read_text())
    assert r["states"] == loc["states"] and r["traffic"] == loc["traffic"]
    assert r["traffic"]["vessels"][0]["id"] == "crosser" and r["departure_unix"] == 1798761600.0
    assert r["verification"]["min_vessel_distance_m"] == summary["min_vessel_distance_m"]
    bad = tmp_path / "bad.traffic.json"
    bad.write_text(json.dumps({"format": "dock-traffic/1", "vessels": [
        {"id": "huge", "length_m": 900.0, "beam_m": 3.0, "track": [[1798761600, -430, -260]]}]}))  # fmt: skip
    code, _, err = run_cli("plan", "--server", f"127.0.0.1:{server.port}", "--scenario", "s3", "--traffic", bad,
                           "-o", tmp_path / "x.json")  # fmt: skip
    assert code == 2 and "'huge'" in err
