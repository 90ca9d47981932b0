"""Client of the planning service: stream a plan request, report progress, return the result."""

from __future__ import annotations

import grpc

from planner_service.proto import docking_pb2 as pb
from planner_service.proto import docking_pb2_grpc as pb_grpc
from planner_service.server import MAX_REQUEST_BYTES, MAX_RESPONSE_BYTES
from sim.errors import InputError


class ServiceError(Exception):
    """The server answered with an error status."""

    def __init__(self, code: grpc.StatusCode, details: str):
        super().__init__(f"{code.name}: {details}")
        self.code, self.details = code, details


def channel(address: str) -> grpc.Channel:
    if ":" not in address:
        raise InputError(f"--server {address!r}: expected HOST:PORT")
    return grpc.insecure_channel(
        address,
        options=[
            ("grpc.max_send_message_length", MAX_REQUEST_BYTES),
            ("grpc.max_receive_message_length", MAX_RESPONSE_BYTES),
        ],
    )


def plan_remote(
    address: str, request: pb.PlanRequest, on_event=None, timeout: float | None = None
) -> pb.PlanResponse:
    """Send a request with PlanStream; `on_event(PlanEvent)` sees every event; returns the response."""
    with channel(address) as ch:
        stub = pb_grpc.DockingPlannerStub(ch)
        try:
            for ev in stub.PlanStream(request, timeout=timeout):
                if on_event:
                    on_event(ev)
                if ev.WhichOneof("event") == "result":
                    return ev.result
        except grpc.RpcError as exc:
            if exc.code() == grpc.StatusCode.UNAVAILABLE:
                raise InputError(f"--server {address}: no planning service there ({exc.details()})") from None
            raise ServiceError(exc.code(), exc.details()) from None
    raise ServiceError(grpc.StatusCode.UNKNOWN, "the stream ended without a result")
