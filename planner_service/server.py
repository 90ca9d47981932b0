"""The gRPC planning service `docking.v1.DockingPlanner` (`dock serve`).

Solves are CPU-bound, so they run in worker processes (spawned before the server starts) fed from a
bounded queue; a request that finds the queue full gets RESOURCE_EXHAUSTED. A client's deadline or
cancellation stops its solve at the next IPOPT iteration (the worker checks a per-worker cancel slot
that holds the id of the job to stop), so the worker is free again at once. Every request is
validated before it is queued (INVALID_ARGUMENT naming the field, NOT_FOUND for an unknown map);
errors reach clients as one line, tracebacks only the server log, tagged with the request id.
The standard health service and server reflection are served; SIGTERM drains in-flight requests.

Workers are supervised: a worker that dies (killed, out of memory) is noticed within
SUPERVISE_S; its in-flight request is answered at once with UNAVAILABLE and the request id, and a
replacement is started. Health says NOT_SERVING while no worker is ready.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import math
import multiprocessing as mp
import queue
import signal
import threading
import time
import traceback
import uuid
from concurrent import futures
from dataclasses import dataclass, field
from pathlib import Path

import grpc
import numpy as np
from grpc_health.v1 import health, health_pb2, health_pb2_grpc
from grpc_reflection.v1alpha import reflection

from planner_service.maps import HarbourMap, load_map, parse_map_text
from planner_service.proto import docking_pb2 as pb
from planner_service.proto import docking_pb2_grpc as pb_grpc
from sim.errors import InputError, check_departure, field_error
from sim.jsonout import dumps

log = logging.getLogger("dock.serve")
SERVICE = pb.DESCRIPTOR.services_by_name["DockingPlanner"].full_name
MAX_REQUEST_BYTES = 8 * 1024 * 1024  # an inline map of the whole Trondheim crop is ~0.2 MB
MAX_RESPONSE_BYTES = 64 * 1024 * 1024
NO_JOB = -1
SUPERVISE_S = 0.2  # how often the pool looks for dead workers


# --- worker processes ------------------------------------------------------------------------------


class _Pipe:
    """A worker's end of its own pipe, with the queue-like calls the worker uses. Each worker has its
    own pipe: a worker killed mid-write can then break only its own channel, never wedge a lock
    that every worker shares (as a multiprocessing.Queue's would)."""

    def __init__(self, conn):
        self.conn = conn

    def get(self):
        return self.conn.recv()

    def put(self, item) -> None:
        self.conn.send(item)


def _worker_main(index: int, conn, cancel, map_paths: dict[str, str], vessel_paths: dict[str, str]) -> None:
    """Plan jobs until told to stop. Runs in its own process; talks over its own pipe. The first
    registered vessel is the default (a request may name another, or bring its own file)."""
    jobs = events = _Pipe(conn)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the server decides when workers stop
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    from planner_service.planner import (
        PlanCancelled,
        PlanTimeLimit,
        keep_freed_memory,
        prefault_heap,
        warm_up,
    )
    from sim.vessel import load_vessel

    keep_freed_memory()  # this process only plans
    vessels = {k: load_vessel(p) for k, p in vessel_paths.items()}
    params = next(iter(vessels.values()))
    maps = {k: load_map(p) for k, p in map_paths.items()}
    warm_up(params)  # no request pays the first compile, or falls back to the VM under its deadline
    prefault_heap()  # nor the page faults of its first long trip
    events.put((NO_JOB, "ready", index))
    while True:
        job = jobs.get()
        if job is None:
            return
        job_id, request_id, raw, max_solve = job
        if cancel[index] == job_id:
            events.put((job_id, "error", (grpc.StatusCode.CANCELLED.name, "cancelled before it started")))
            continue
        events.put((job_id, "accepted", f"worker-{index}"))
        try:
            outcome = _plan_job(
                (params, vessels), maps, raw, max_solve, lambda j=job_id: cancel[index] == j, events, job_id
            )
            if cancel[index] == job_id:
                outcome = ("error", (grpc.StatusCode.CANCELLED.name, "cancelled"))
            events.put((job_id, *outcome))
        except PlanTimeLimit as exc:
            events.put((job_id, "error", (grpc.StatusCode.DEADLINE_EXCEEDED.name, str(exc))))
        except PlanCancelled:
            events.put((job_id, "error", (grpc.StatusCode.CANCELLED.name, "cancelled")))
        except InputError as exc:
            events.put((job_id, "error", (grpc.StatusCode.INVALID_ARGUMENT.name, " ".join(str(exc).split()))))
        except Exception:  # noqa: BLE001 - reported to the client as INTERNAL with the request id
            events.put((job_id, "crash", traceback.format_exc()))


def _plan_job(vessels, maps, raw: bytes, max_solve, should_stop, events, job_id) -> tuple[str, tuple]:
    """One request in a worker: parse it, plan it (its progress sent as events), and return the
    ("result", ...) event. `vessels` = (the default vessel, the registered ones by name)."""
    from dataclasses import replace

    from planner_service.messages import options_from_msg, plan_trajectory, traffic_from_msg
    from planner_service.planner import Conditions, Hooks
    from planner_service.trajectory import forecast_from_msg, state_array
    from sim.environment import Forecast

    req = pb.PlanRequest.FromString(raw)
    params = request_vessel(req, *vessels)
    harbour = (
        maps[req.map_id] if req.WhichOneof("map") == "map_id" else parse_map_text(req.map_json, "map_json")
    )
    options = options_from_msg(req.options)
    traffic = traffic_from_msg(req.traffic, req.departure_unix) if req.HasField("traffic") else None
    if max_solve is not None:
        options = replace(options, max_solve_time_s=max(0.1, min(options.max_solve_time_s, max_solve)))

    def progress(stage, info):
        if stage == "astar":
            pts = [(float(p[0]), float(p[1])) for p in info["waypoints"]]
            events.put((job_id, "astar", (pts, info["time_s"])))
        elif stage == "iteration":
            events.put(
                (job_id, "progress", (info["round"], info["iteration"], info["objective"], info["violation"]))
            )

    traj, result = plan_trajectory(
        params,
        harbour,
        state_array(req.start),
        state_array(req.goal),
        options,
        scenario=req.scenario,
        scenario_sha256=req.scenario_sha256,
        departure_unix=req.departure_unix or (traffic.departure_unix if traffic else 0.0),
        conditions=Conditions(
            forecast=forecast_from_msg(req.forecast) if req.HasField("forecast") else Forecast(),
            crossing=request_crossing(req, harbour),
            traffic=traffic,
        ),
        hooks=Hooks(progress=progress, should_stop=should_stop),
    )
    return "result", (traj.SerializeToString(), result.ok, result.reason, result.summary())


def request_crossing(req: pb.PlanRequest, harbour):
    """The berths a request leaves and reaches, on its map (INVALID_ARGUMENT for an unknown one)."""
    from planner_service.berths import find_berth
    from planner_service.crossing import Crossing

    return Crossing(
        find_berth(harbour, req.from_berth, "from_berth") if req.from_berth else None,
        find_berth(harbour, req.to_berth, "to_berth") if req.to_berth else None,
    )


# --- the service -----------------------------------------------------------------------------------


@dataclass
class Job:
    id: int
    request_id: str
    events: queue.Queue = field(default_factory=queue.Queue)
    worker: int | None = None
    done: bool = False
    cancelled_early: bool = False


def request_vessel(req: pb.PlanRequest, default, registered: dict):
    """The vessel a request plans for: its inline file, a registered one by name, or the default."""
    from sim.vessel import parse_vessel

    which = req.WhichOneof("vessel")
    if which == "vessel_toml":
        return parse_vessel(req.vessel_toml, "vessel_toml")
    if which == "vessel_id":
        if req.vessel_id not in registered:
            raise _NotFound(
                f"vessel_id {req.vessel_id!r} is not registered (known: {', '.join(sorted(registered)) or 'none'})"
            )
        return registered[req.vessel_id]
    return default


class PlannerPool:
    """N worker processes, each on its own pipe, a bounded queue of waiting jobs dispatched to idle
    workers, and per-job event routing. The router thread waits on every pipe at once: a worker that
    dies closes its pipe, which the router sees at once (SUPERVISE_S at most for a hung pipe)."""

    def __init__(
        self, map_paths: dict[str, str], workers: int, queue_size: int, on_health=None, vessel_paths=None
    ):
        self.ctx = ctx = mp.get_context("spawn")
        self.map_paths = map_paths
        self.vessel_paths = vessel_paths or default_vessels()
        self.cancel = ctx.Array("q", [NO_JOB] * workers, lock=False)
        self.lock = threading.Lock()
        self.conns: list = [None] * workers
        self.workers: list = [None] * workers
        self.busy: dict[int, Job | None] = {}
        self.ready: set[int] = set()
        for i in range(workers):
            self._spawn(i)
        self.on_health = on_health or (lambda serving: None)
        self.capacity = workers + queue_size
        self.live: dict[int, Job] = {}
        self.pending: list[tuple[Job, bytes, float | None]] = []
        self.ids = itertools.count(1)
        self.stats = {"completed": 0, "cancelled": 0, "failed": 0, "workers_replaced": 0}
        self.closing = False
        self.router = threading.Thread(target=self._route, name="dock-events", daemon=True)
        self.router.start()

    def _spawn(self, index: int) -> None:
        parent, child = self.ctx.Pipe()
        p = self.ctx.Process(
            target=_worker_main,
            args=(index, child, self.cancel, self.map_paths, self.vessel_paths),
            daemon=True,
            name=f"dock-worker-{index}",
        )
        p.start()
        child.close()
        self.conns[index], self.workers[index] = parent, p
        self.busy[index] = None

    def wait_ready(self, timeout: float = 60.0) -> bool:
        """Block until every worker has loaded its maps and compiled functions (or the timeout)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                if len(self.ready) == len(self.workers):
                    return True
            time.sleep(0.05)
        return False

    def submit(self, request_id: str, raw: bytes, max_solve: float | None) -> Job | None:
        """Queue a job, or None when the queue is full."""
        with self.lock:
            if len(self.live) >= self.capacity:
                return None
            job = Job(next(self.ids), request_id)
            self.live[job.id] = job
            self.pending.append((job, raw, max_solve))
            position = max(len(self.live) - len(self.workers), 0)
            job.events.put(("queued", position))
            self._dispatch()
        return job

    def _dispatch(self) -> None:
        """Hand waiting jobs to ready, idle workers (under the lock)."""
        while self.pending:
            idle = [i for i in sorted(self.ready) if self.busy.get(i) is None]
            if not idle:
                return
            job, raw, max_solve = self.pending.pop(0)
            if job.cancelled_early or job.done:
                continue
            i = idle[0]
            self.busy[i], job.worker = job, i
            try:
                self.conns[i].send((job.id, job.request_id, raw, max_solve))
            except OSError:  # it died just now: the router will notice; the job waits for another worker
                self.busy[i], job.worker = None, None
                self.pending.insert(0, (job, raw, max_solve))
                self.ready.discard(i)
                return

    def cancel_job(self, job: Job) -> None:
        with self.lock:
            if job.done:
                return
            if job.worker is not None:
                self.cancel[job.worker] = job.id  # the worker stops at its next IPOPT iteration
            else:
                job.cancelled_early = True

    def finish(self, job: Job) -> None:
        with self.lock:
            job.done = True
            self.live.pop(job.id, None)

    def _route(self) -> None:
        from multiprocessing.connection import wait

        while not self.closing:
            with self.lock:
                conns = {c: i for i, c in enumerate(self.conns) if c is not None}
            for conn in wait(list(conns), timeout=SUPERVISE_S):
                i = conns[conn]
                try:
                    item = conn.recv()
                except (EOFError, OSError):
                    self._replace(i)
                    continue
                self._deliver(i, *item)
            for i, p in enumerate(list(self.workers)):  # a worker gone without closing its pipe
                if not self.closing and p is not None and not p.is_alive() and p.exitcode is not None:
                    self._replace(i)

    def _deliver(self, i: int, job_id: int, kind: str, payload) -> None:
        job = None
        with self.lock:
            if kind == "ready":
                self.ready.add(i)
                self._dispatch()
            else:
                if kind == "result":
                    self.stats["completed"] += 1
                elif kind == "error" and payload[0] == grpc.StatusCode.CANCELLED.name:
                    self.stats["cancelled"] += 1
                elif kind in ("error", "crash"):
                    self.stats["failed"] += 1
                job = self.live.get(job_id)
                if kind in ("result", "error", "crash"):
                    self.busy[i] = None
                    self.cancel[i] = NO_JOB
                    self._dispatch()
        if kind == "ready":
            self.on_health(True)
        elif job is not None:
            job.events.put((kind, payload))

    def _replace(self, i: int) -> None:
        """Worker i died: answer its request, start a replacement, report health."""
        if self.closing:
            return
        with self.lock:
            p, job = self.workers[i], self.busy.get(i)
            self.ready.discard(i)
            try:
                self.conns[i].close()
            except OSError:
                pass
            self.stats["workers_replaced"] += 1
            if job is not None and not job.done:
                self.stats["failed"] += 1
            self.cancel[i] = NO_JOB
            p.join(1.0)
            self._spawn(i)
            serving = bool(self.ready)
        self.on_health(serving)
        log.warning("worker-%d died (exit code %s): started a replacement", i, p.exitcode)
        if job is not None and not job.done:
            log.error("request %s: worker-%d died while solving", job.request_id, i)
            job.events.put(
                (
                    "error",
                    (
                        grpc.StatusCode.UNAVAILABLE.name,
                        f"the planner worker died while solving (request id {job.request_id}); retry",
                    ),
                )
            )

    def close(self, timeout: float = 5.0) -> None:
        self.closing = True
        for c in self.conns:
            try:
                c.send(None)
            except OSError:
                pass
        deadline = time.monotonic() + timeout
        for p in self.workers:
            p.join(max(deadline - time.monotonic(), 0.1))
            if p.is_alive():
                p.terminate()
        self.router.join(timeout)
        for c in self.conns:
            c.close()


def _check_state(s: pb.State, name: str) -> None:
    for f in ("north", "east", "heading", "u", "v", "r"):
        v = getattr(s, f)
        if not math.isfinite(v):
            raise InputError(f"{name}.{f}: must be finite, got {v}")
    if abs(s.north) > 1e6 or abs(s.east) > 1e6:
        raise InputError(f"{name}: position ({s.north}, {s.east}) is out of bounds")
    if max(abs(s.u), abs(s.v)) > 5.0 or abs(s.r) > 1.0:
        raise InputError(f"{name}: velocity ({s.u}, {s.v}, {s.r}) is out of bounds")
    if abs(s.heading) > 4.0 * math.pi:  # the CLI's +-720 deg, in rad
        raise InputError(f"{name}.heading: {s.heading:g} rad is out of bounds (|heading| <= 4 pi)")


class _NotFound(InputError):
    """A request names a map or a vessel the server does not have (NOT_FOUND, not INVALID_ARGUMENT)."""


class DockingPlannerService(pb_grpc.DockingPlannerServicer):
    def __init__(
        self,
        maps: dict[str, HarbourMap],
        map_paths: dict[str, str],
        pool: PlannerPool,
        vessels: dict | None = None,
    ):
        self.maps, self.map_paths, self.pool = maps, map_paths, pool
        self.vessels = vessels if vessels is not None else {}

    def _validate(self, req: pb.PlanRequest, context) -> HarbourMap:
        """Check a request before it is queued; aborts the RPC with the right code."""
        from planner_service.messages import options_from_msg
        from planner_service.scenarios import check_in_water

        code, message = None, ""
        try:
            if not req.HasField("start") or not req.HasField("goal"):
                raise InputError("start and goal are required")
            _check_state(req.start, "start")
            _check_state(req.goal, "goal")
            which = req.WhichOneof("map")
            if which is None:
                raise InputError("map: give map_id or map_json")
            if which == "map_id":
                if req.map_id not in self.maps:
                    raise _NotFound(
                        f"map_id {req.map_id!r} is not registered "
                        f"(known: {', '.join(sorted(self.maps)) or 'none'})"
                    )
                harbour = self.maps[req.map_id]
            else:
                harbour = parse_map_text(req.map_json, "map_json")
            options_from_msg(req.options).validate()
            request_vessel(req, None, self.vessels)  # NOT_FOUND / INVALID_ARGUMENT before any queueing
            check_departure(req.departure_unix, "departure_unix")
            if req.HasField("traffic"):
                from planner_service.messages import traffic_from_msg

                traffic_from_msg(req.traffic, req.departure_unix)  # a bad vessel: INVALID_ARGUMENT naming it
            if req.HasField("forecast"):
                from planner_service.trajectory import forecast_from_msg

                forecast_from_msg(req.forecast)  # validates: finite, within the models' limits
            for name, s in (("start", req.start), ("goal", req.goal)):
                check_in_water(harbour, np.array([s.north, s.east, s.heading, s.u, s.v, s.r]), name)
            return harbour
        except _NotFound as exc:
            code, message = grpc.StatusCode.NOT_FOUND, str(exc)
        except InputError as exc:
            code, message = grpc.StatusCode.INVALID_ARGUMENT, " ".join(str(exc).split())
        except Exception:  # noqa: BLE001 - never a Python exception text as UNKNOWN: INTERNAL with an id
            request_id = uuid.uuid4().hex[:12]
            log.error("request %s: validation failed:\n%s", request_id, traceback.format_exc())
            code, message = (
                grpc.StatusCode.INTERNAL,
                f"internal error while validating (request id {request_id})",
            )
        context.abort(code, message)  # outside the try: abort raises

    def _run(self, req: pb.PlanRequest, context):
        request_id = uuid.uuid4().hex[:12]
        context.set_trailing_metadata((("request-id", request_id),))
        started, outcome = time.monotonic(), "CANCELLED"
        try:
            self._validate(req, context)
            with contextlib.closing(self._jobs(req, context, request_id)) as events:
                for event in events:
                    if event[1] == "result":
                        outcome = f"OK (plan ok={event[2][1]})"
                    yield event
        except grpc.RpcError:
            outcome = "ABORTED"
            raise
        except Exception as exc:  # noqa: BLE001 - context.abort raises a plain Exception
            outcome = str(context.code() or type(exc).__name__)
            raise
        finally:  # one line per request, however it ends (a unary Plan stops the generator at its result)
            log.info("request %s: done: %s in %.2f s", request_id, outcome, time.monotonic() - started)

    def _jobs(self, req: pb.PlanRequest, context, request_id: str):
        remaining = context.time_remaining()
        job = self.pool.submit(request_id, req.SerializeToString(), remaining)
        if job is None:
            context.abort(
                grpc.StatusCode.RESOURCE_EXHAUSTED, "all planners are busy and the queue is full; retry later"
            )
        log.info("request %s: job %d queued", request_id, job.id)
        context.add_callback(lambda: self.pool.cancel_job(job))  # fires on cancellation and deadline
        try:
            while True:
                try:
                    kind, payload = job.events.get(timeout=0.2)
                except queue.Empty:
                    if not context.is_active():
                        self.pool.cancel_job(job)
                        return
                    continue
                if kind == "crash":
                    log.error("request %s failed:\n%s", request_id, payload)
                    context.abort(grpc.StatusCode.INTERNAL, f"internal error (request id {request_id})")
                if kind == "error":
                    code, message = payload
                    log.info("request %s: %s %s", request_id, code, message)
                    context.abort(getattr(grpc.StatusCode, code), message)
                yield request_id, kind, payload
                if kind == "result":
                    return
        finally:
            self.pool.finish(job)

    @staticmethod
    def _event(request_id, kind, payload) -> pb.PlanEvent:
        ev = pb.PlanEvent(request_id=request_id)
        if kind == "queued":
            ev.queued.position = payload
        elif kind == "accepted":
            ev.accepted.worker = payload
        elif kind == "astar":
            ev.astar.path.extend(pb.Point2(north=n, east=e) for n, e in payload[0])
            ev.astar.time_s = payload[1]
        elif kind == "progress":
            r, it, obj, viol = payload
            ev.progress.CopyFrom(
                pb.SolverProgress(round=r, iteration=it, objective=obj, constraint_violation=viol)
            )
        elif kind == "result":
            ev.result.CopyFrom(DockingPlannerService._response(request_id, payload))
        return ev

    @staticmethod
    def _response(request_id, payload) -> pb.PlanResponse:
        from planner_service.messages import summary_msg

        raw, ok, reason, summary = payload
        return pb.PlanResponse(
            trajectory=pb.Trajectory.FromString(raw),
            ok=ok,
            reason=reason,
            request_id=request_id,
            summary_json=dumps(summary),  # deprecated: kept for one release beside the typed summary
            summary=summary_msg(summary),
        )

    def Plan(self, request, context):  # noqa: N802 - gRPC method name
        for request_id, kind, payload in self._run(request, context):
            if kind == "result":
                return self._response(request_id, payload)
        return pb.PlanResponse()

    def PlanStream(self, request, context):  # noqa: N802
        for request_id, kind, payload in self._run(request, context):
            yield self._event(request_id, kind, payload)

    def ListMaps(self, request, context):  # noqa: N802
        return pb.ListMapsResponse(
            maps=[
                pb.MapInfo(id=k, name=m.name, frame=m.frame, polygons=len(m.polygons), sha256=m.sha256)
                for k, m in sorted(self.maps.items())
            ]
        )


def discover_maps(folder: Path) -> dict[str, str]:
    """Map id (file stem) -> path for every map JSON in a folder."""
    if not folder.is_dir():
        raise field_error("maps", f"{folder}: not a folder")
    found = {p.stem: str(p) for p in sorted(folder.glob("*.json"))}
    if not found:
        raise field_error("maps", f"{folder}: no map JSON files")
    return found


@dataclass
class RunningServer:
    server: grpc.Server
    port: int
    pool: PlannerPool
    health: health.HealthServicer

    def stop(self, grace: float = 10.0) -> None:
        """Stop taking requests, let in-flight ones finish (up to `grace` s), then stop the workers."""
        self.health.enter_graceful_shutdown()
        self.server.stop(grace).wait()
        self.pool.close()


class Health(health.HealthServicer):
    """grpc.health.v1 with List (grpcio-health-checking's servicer leaves it unimplemented)."""

    def List(self, request, context):  # noqa: N802 - gRPC method name
        with self._lock:
            statuses = {k: health_pb2.HealthCheckResponse(status=v) for k, v in self._server_status.items()}
        return health_pb2.HealthListResponse(statuses=statuses)


REFLECTION_V1 = "grpc.reflection.v1.ServerReflection"


def enable_reflection(server) -> None:
    """Server reflection as grpc.reflection.v1 (what grpcurl and current clients ask first) beside
    v1alpha (grpcio-reflection ships only that one): the two protocols' messages are the same on the
    wire (same fields and numbers, another package name), so v1 is served by the v1alpha servicer
    under its own service name."""
    from grpc_reflection.v1alpha import reflection_pb2 as rpb

    _register_reflection_v1(rpb)  # so v1 describes itself (grpcurl describe asks for every service listed)
    names = (SERVICE, health.SERVICE_NAME, reflection.SERVICE_NAME, REFLECTION_V1)
    servicer = reflection.ReflectionServicer(names)
    reflection.enable_server_reflection(names, server)
    handler = grpc.stream_stream_rpc_method_handler(
        servicer.ServerReflectionInfo,
        request_deserializer=rpb.ServerReflectionRequest.FromString,
        response_serializer=rpb.ServerReflectionResponse.SerializeToString,
    )
    server.add_generic_rpc_handlers(
        (grpc.method_handlers_generic_handler(REFLECTION_V1, {"ServerReflectionInfo": handler}),)
    )


def _register_reflection_v1(rpb) -> None:
    """grpc/reflection/v1/reflection.proto in the default descriptor pool, made from v1alpha's (the
    same messages under the v1 package), so reflection can answer for the v1 service's own symbols."""
    from google.protobuf import descriptor_pb2, descriptor_pool

    pool = descriptor_pool.Default()
    try:
        pool.FindFileByName("grpc/reflection/v1/reflection.proto")
        return
    except KeyError:
        pass
    fdp = descriptor_pb2.FileDescriptorProto()
    rpb.DESCRIPTOR.CopyToProto(fdp)
    fdp.name, fdp.package = "grpc/reflection/v1/reflection.proto", "grpc.reflection.v1"
    old, new = ".grpc.reflection.v1alpha.", ".grpc.reflection.v1."
    for message in fdp.message_type:
        for f in message.field:
            if f.type_name.startswith(old):  # only message fields have one (setting "" would mark it set)
                f.type_name = new + f.type_name[len(old) :]
    for service in fdp.service:
        for m in service.method:
            m.input_type, m.output_type = m.input_type.replace(old, new), m.output_type.replace(old, new)
    pool.Add(fdp)


def default_vessels() -> dict[str, str]:
    from sim.vessel import default_vessel_path, load_vessel

    return {load_vessel().name: str(default_vessel_path())}


def register_vessels(files: list[Path]) -> dict[str, str]:
    """Vessel files by their [vessel] name (the first is the default); the bundled vessel without files."""
    from sim.vessel import load_vessel

    out: dict[str, str] = {}
    for f in files:
        params = load_vessel(f)  # InputError naming the file and key (a bundled vessel's name takes it)
        if params.name in out:
            raise field_error("vessel", f"{f}: a vessel named {params.name!r} is registered already")
        out[params.name] = params.source
    return out or default_vessels()


def _port_error(host: str, port: int) -> InputError:
    return InputError(f"cannot listen on {host}:{port} (address not valid here, or the port is in use)")


def check_port_free(host: str, port: int) -> None:
    """InputError if `host:port` cannot be bound now (gRPC's own bind after the workers are ready
    stays the final word). Port 0 picks a free port and is not checked."""
    import socket

    if port == 0:
        return
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except (OSError, UnicodeError):
        raise _port_error(host, port) from None
    family, _, _, _, address = infos[0]
    with socket.socket(family, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as gRPC binds: TIME_WAIT is no obstacle
        try:
            probe.bind(address)
        except OSError:
            raise _port_error(host, port) from None


def start_server(
    host: str, port: int, maps_dir: Path, workers: int, queue_size: int, vessel_files: list[Path] = ()
) -> RunningServer:
    from sim.vessel import load_vessel

    map_paths = discover_maps(maps_dir)
    maps = {k: load_map(p) for k, p in map_paths.items()}
    check_port_free(host, port)  # before the workers start: a taken port is refused in milliseconds
    vessel_paths = register_vessels(list(vessel_files))
    vessels = {k: load_vessel(p) for k, p in vessel_paths.items()}
    health_servicer = Health()

    def on_health(serving: bool) -> None:
        status = (
            health_pb2.HealthCheckResponse.SERVING if serving else health_pb2.HealthCheckResponse.NOT_SERVING
        )
        for name in ("", SERVICE):
            health_servicer.set(name, status)

    on_health(False)  # until a worker is ready
    pool = PlannerPool(
        map_paths, workers, queue_size, on_health, vessel_paths
    )  # workers first: never fork gRPC
    server = grpc.server(
        futures.ThreadPoolExecutor(max_workers=workers + queue_size + 8, thread_name_prefix="dock-rpc"),
        options=[
            ("grpc.max_receive_message_length", MAX_REQUEST_BYTES),
            ("grpc.max_send_message_length", MAX_RESPONSE_BYTES),
            ("grpc.so_reuseport", 0),  # a port in use is an error, not a second server on it
        ],
        maximum_concurrent_rpcs=workers + queue_size + 8,
    )
    pb_grpc.add_DockingPlannerServicer_to_server(
        DockingPlannerService(maps, map_paths, pool, vessels), server
    )
    health_pb2_grpc.add_HealthServicer_to_server(health_servicer, server)
    enable_reflection(server)
    if not pool.wait_ready():
        pool.close()
        raise RuntimeError("the planner workers did not start within 60 s")
    try:
        bound = server.add_insecure_port(f"{host}:{port}")
    except RuntimeError:
        bound = 0
    if bound == 0:
        pool.close()
        raise _port_error(host, port)
    server.start()
    return RunningServer(server, bound, pool, health_servicer)
