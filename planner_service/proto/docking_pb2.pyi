from collections.abc import Iterable as _Iterable
from collections.abc import Mapping as _Mapping
from typing import ClassVar as _ClassVar

from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from google.protobuf.internal import containers as _containers

DESCRIPTOR: _descriptor.FileDescriptor

class State(_message.Message):
    __slots__ = ("north", "east", "heading", "u", "v", "r")
    NORTH_FIELD_NUMBER: _ClassVar[int]
    EAST_FIELD_NUMBER: _ClassVar[int]
    HEADING_FIELD_NUMBER: _ClassVar[int]
    U_FIELD_NUMBER: _ClassVar[int]
    V_FIELD_NUMBER: _ClassVar[int]
    R_FIELD_NUMBER: _ClassVar[int]
    north: float
    east: float
    heading: float
    u: float
    v: float
    r: float
    def __init__(self, north: float | None = ..., east: float | None = ..., heading: float | None = ..., u: float | None = ..., v: float | None = ..., r: float | None = ...) -> None: ...

class ThrusterForce(_message.Message):
    __slots__ = ("fx", "fy")
    FX_FIELD_NUMBER: _ClassVar[int]
    FY_FIELD_NUMBER: _ClassVar[int]
    fx: float
    fy: float
    def __init__(self, fx: float | None = ..., fy: float | None = ...) -> None: ...

class Input(_message.Message):
    __slots__ = ("thrusters",)
    THRUSTERS_FIELD_NUMBER: _ClassVar[int]
    thrusters: _containers.RepeatedCompositeFieldContainer[ThrusterForce]
    def __init__(self, thrusters: _Iterable[ThrusterForce | _Mapping] | None = ...) -> None: ...

class Point2(_message.Message):
    __slots__ = ("north", "east")
    NORTH_FIELD_NUMBER: _ClassVar[int]
    EAST_FIELD_NUMBER: _ClassVar[int]
    north: float
    east: float
    def __init__(self, north: float | None = ..., east: float | None = ...) -> None: ...

class Frame(_message.Message):
    __slots__ = ("name", "origin_lat_deg", "origin_lon_deg")
    NAME_FIELD_NUMBER: _ClassVar[int]
    ORIGIN_LAT_DEG_FIELD_NUMBER: _ClassVar[int]
    ORIGIN_LON_DEG_FIELD_NUMBER: _ClassVar[int]
    name: str
    origin_lat_deg: float
    origin_lon_deg: float
    def __init__(self, name: str | None = ..., origin_lat_deg: float | None = ..., origin_lon_deg: float | None = ...) -> None: ...

class ThrusterInfo(_message.Message):
    __slots__ = ("name", "x_m", "y_m", "max_thrust_n")
    NAME_FIELD_NUMBER: _ClassVar[int]
    X_M_FIELD_NUMBER: _ClassVar[int]
    Y_M_FIELD_NUMBER: _ClassVar[int]
    MAX_THRUST_N_FIELD_NUMBER: _ClassVar[int]
    name: str
    x_m: float
    y_m: float
    max_thrust_n: float
    def __init__(self, name: str | None = ..., x_m: float | None = ..., y_m: float | None = ..., max_thrust_n: float | None = ...) -> None: ...

class VesselInfo(_message.Message):
    __slots__ = ("name", "length_m", "beam_m", "thrusters", "config_sha256")
    NAME_FIELD_NUMBER: _ClassVar[int]
    LENGTH_M_FIELD_NUMBER: _ClassVar[int]
    BEAM_M_FIELD_NUMBER: _ClassVar[int]
    THRUSTERS_FIELD_NUMBER: _ClassVar[int]
    CONFIG_SHA256_FIELD_NUMBER: _ClassVar[int]
    name: str
    length_m: float
    beam_m: float
    thrusters: _containers.RepeatedCompositeFieldContainer[ThrusterInfo]
    config_sha256: str
    def __init__(self, name: str | None = ..., length_m: float | None = ..., beam_m: float | None = ..., thrusters: _Iterable[ThrusterInfo | _Mapping] | None = ..., config_sha256: str | None = ...) -> None: ...

class PlanOptions(_message.Message):
    __slots__ = ("method", "time_step_s", "average_speed_mps", "obstacle_half_width_m", "length_padding_m", "sector_margin_m", "docking", "max_solve_time_s", "max_time_s")
    METHOD_FIELD_NUMBER: _ClassVar[int]
    TIME_STEP_S_FIELD_NUMBER: _ClassVar[int]
    AVERAGE_SPEED_MPS_FIELD_NUMBER: _ClassVar[int]
    OBSTACLE_HALF_WIDTH_M_FIELD_NUMBER: _ClassVar[int]
    LENGTH_PADDING_M_FIELD_NUMBER: _ClassVar[int]
    SECTOR_MARGIN_M_FIELD_NUMBER: _ClassVar[int]
    DOCKING_FIELD_NUMBER: _ClassVar[int]
    MAX_SOLVE_TIME_S_FIELD_NUMBER: _ClassVar[int]
    MAX_TIME_S_FIELD_NUMBER: _ClassVar[int]
    method: str
    time_step_s: float
    average_speed_mps: float
    obstacle_half_width_m: float
    length_padding_m: float
    sector_margin_m: float
    docking: bool
    max_solve_time_s: float
    max_time_s: float
    def __init__(self, method: str | None = ..., time_step_s: float | None = ..., average_speed_mps: float | None = ..., obstacle_half_width_m: float | None = ..., length_padding_m: float | None = ..., sector_margin_m: float | None = ..., docking: bool | None = ..., max_solve_time_s: float | None = ..., max_time_s: float | None = ...) -> None: ...

class PlanRequest(_message.Message):
    __slots__ = ("map_id", "map_json", "start", "goal", "options", "scenario")
    MAP_ID_FIELD_NUMBER: _ClassVar[int]
    MAP_JSON_FIELD_NUMBER: _ClassVar[int]
    START_FIELD_NUMBER: _ClassVar[int]
    GOAL_FIELD_NUMBER: _ClassVar[int]
    OPTIONS_FIELD_NUMBER: _ClassVar[int]
    SCENARIO_FIELD_NUMBER: _ClassVar[int]
    map_id: str
    map_json: str
    start: State
    goal: State
    options: PlanOptions
    scenario: str
    def __init__(self, map_id: str | None = ..., map_json: str | None = ..., start: State | _Mapping | None = ..., goal: State | _Mapping | None = ..., options: PlanOptions | _Mapping | None = ..., scenario: str | None = ...) -> None: ...

class Provenance(_message.Message):
    __slots__ = ("tool", "tool_version", "created_utc", "map_name", "map_sha256", "scenario", "scenario_sha256", "request", "library_versions")
    class LibraryVersionsEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: str
        def __init__(self, key: str | None = ..., value: str | None = ...) -> None: ...
    TOOL_FIELD_NUMBER: _ClassVar[int]
    TOOL_VERSION_FIELD_NUMBER: _ClassVar[int]
    CREATED_UTC_FIELD_NUMBER: _ClassVar[int]
    MAP_NAME_FIELD_NUMBER: _ClassVar[int]
    MAP_SHA256_FIELD_NUMBER: _ClassVar[int]
    SCENARIO_FIELD_NUMBER: _ClassVar[int]
    SCENARIO_SHA256_FIELD_NUMBER: _ClassVar[int]
    REQUEST_FIELD_NUMBER: _ClassVar[int]
    LIBRARY_VERSIONS_FIELD_NUMBER: _ClassVar[int]
    tool: str
    tool_version: str
    created_utc: str
    map_name: str
    map_sha256: str
    scenario: str
    scenario_sha256: str
    request: PlanRequest
    library_versions: _containers.ScalarMap[str, str]
    def __init__(self, tool: str | None = ..., tool_version: str | None = ..., created_utc: str | None = ..., map_name: str | None = ..., map_sha256: str | None = ..., scenario: str | None = ..., scenario_sha256: str | None = ..., request: PlanRequest | _Mapping | None = ..., library_versions: _Mapping[str, str] | None = ...) -> None: ...

class SolverReport(_message.Message):
    __slots__ = ("solver", "status", "converged", "iterations", "solve_time_s", "build_time_s", "astar_time_s", "total_time_s", "objective", "attempts", "n_obstacle_constraints", "n_rectangles", "max_constraint_violation", "notes")
    SOLVER_FIELD_NUMBER: _ClassVar[int]
    STATUS_FIELD_NUMBER: _ClassVar[int]
    CONVERGED_FIELD_NUMBER: _ClassVar[int]
    ITERATIONS_FIELD_NUMBER: _ClassVar[int]
    SOLVE_TIME_S_FIELD_NUMBER: _ClassVar[int]
    BUILD_TIME_S_FIELD_NUMBER: _ClassVar[int]
    ASTAR_TIME_S_FIELD_NUMBER: _ClassVar[int]
    TOTAL_TIME_S_FIELD_NUMBER: _ClassVar[int]
    OBJECTIVE_FIELD_NUMBER: _ClassVar[int]
    ATTEMPTS_FIELD_NUMBER: _ClassVar[int]
    N_OBSTACLE_CONSTRAINTS_FIELD_NUMBER: _ClassVar[int]
    N_RECTANGLES_FIELD_NUMBER: _ClassVar[int]
    MAX_CONSTRAINT_VIOLATION_FIELD_NUMBER: _ClassVar[int]
    NOTES_FIELD_NUMBER: _ClassVar[int]
    solver: str
    status: str
    converged: bool
    iterations: int
    solve_time_s: float
    build_time_s: float
    astar_time_s: float
    total_time_s: float
    objective: float
    attempts: int
    n_obstacle_constraints: int
    n_rectangles: int
    max_constraint_violation: float
    notes: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, solver: str | None = ..., status: str | None = ..., converged: bool | None = ..., iterations: int | None = ..., solve_time_s: float | None = ..., build_time_s: float | None = ..., astar_time_s: float | None = ..., total_time_s: float | None = ..., objective: float | None = ..., attempts: int | None = ..., n_obstacle_constraints: int | None = ..., n_rectangles: int | None = ..., max_constraint_violation: float | None = ..., notes: _Iterable[str] | None = ...) -> None: ...

class Violation(_message.Message):
    __slots__ = ("kind", "detail", "value", "time_s")
    KIND_FIELD_NUMBER: _ClassVar[int]
    DETAIL_FIELD_NUMBER: _ClassVar[int]
    VALUE_FIELD_NUMBER: _ClassVar[int]
    TIME_S_FIELD_NUMBER: _ClassVar[int]
    kind: str
    detail: str
    value: float
    time_s: float
    def __init__(self, kind: str | None = ..., detail: str | None = ..., value: float | None = ..., time_s: float | None = ...) -> None: ...

class VerificationReport(_message.Message):
    __slots__ = ("safe", "min_clearance_m", "nearest_polygon_id", "max_dynamics_error_m", "open_loop_drift_m", "bounds_ok", "max_speed_mps", "max_yaw_rate_dps", "max_thruster_force_n", "final_position_error_m", "final_heading_error_deg", "integrator_dt_s", "sample_dt_s", "max_allowed_dynamics_error_m", "violations")
    SAFE_FIELD_NUMBER: _ClassVar[int]
    MIN_CLEARANCE_M_FIELD_NUMBER: _ClassVar[int]
    NEAREST_POLYGON_ID_FIELD_NUMBER: _ClassVar[int]
    MAX_DYNAMICS_ERROR_M_FIELD_NUMBER: _ClassVar[int]
    OPEN_LOOP_DRIFT_M_FIELD_NUMBER: _ClassVar[int]
    BOUNDS_OK_FIELD_NUMBER: _ClassVar[int]
    MAX_SPEED_MPS_FIELD_NUMBER: _ClassVar[int]
    MAX_YAW_RATE_DPS_FIELD_NUMBER: _ClassVar[int]
    MAX_THRUSTER_FORCE_N_FIELD_NUMBER: _ClassVar[int]
    FINAL_POSITION_ERROR_M_FIELD_NUMBER: _ClassVar[int]
    FINAL_HEADING_ERROR_DEG_FIELD_NUMBER: _ClassVar[int]
    INTEGRATOR_DT_S_FIELD_NUMBER: _ClassVar[int]
    SAMPLE_DT_S_FIELD_NUMBER: _ClassVar[int]
    MAX_ALLOWED_DYNAMICS_ERROR_M_FIELD_NUMBER: _ClassVar[int]
    VIOLATIONS_FIELD_NUMBER: _ClassVar[int]
    safe: bool
    min_clearance_m: float
    nearest_polygon_id: str
    max_dynamics_error_m: float
    open_loop_drift_m: float
    bounds_ok: bool
    max_speed_mps: float
    max_yaw_rate_dps: float
    max_thruster_force_n: float
    final_position_error_m: float
    final_heading_error_deg: float
    integrator_dt_s: float
    sample_dt_s: float
    max_allowed_dynamics_error_m: float
    violations: _containers.RepeatedCompositeFieldContainer[Violation]
    def __init__(self, safe: bool | None = ..., min_clearance_m: float | None = ..., nearest_polygon_id: str | None = ..., max_dynamics_error_m: float | None = ..., open_loop_drift_m: float | None = ..., bounds_ok: bool | None = ..., max_speed_mps: float | None = ..., max_yaw_rate_dps: float | None = ..., max_thruster_force_n: float | None = ..., final_position_error_m: float | None = ..., final_heading_error_deg: float | None = ..., integrator_dt_s: float | None = ..., sample_dt_s: float | None = ..., max_allowed_dynamics_error_m: float | None = ..., violations: _Iterable[Violation | _Mapping] | None = ...) -> None: ...

class Trajectory(_message.Message):
    __slots__ = ("schema_version", "provenance", "vessel", "frame", "method", "t", "states", "inputs", "astar_path", "solver", "verification", "start", "goal", "energy")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    PROVENANCE_FIELD_NUMBER: _ClassVar[int]
    VESSEL_FIELD_NUMBER: _ClassVar[int]
    FRAME_FIELD_NUMBER: _ClassVar[int]
    METHOD_FIELD_NUMBER: _ClassVar[int]
    T_FIELD_NUMBER: _ClassVar[int]
    STATES_FIELD_NUMBER: _ClassVar[int]
    INPUTS_FIELD_NUMBER: _ClassVar[int]
    ASTAR_PATH_FIELD_NUMBER: _ClassVar[int]
    SOLVER_FIELD_NUMBER: _ClassVar[int]
    VERIFICATION_FIELD_NUMBER: _ClassVar[int]
    START_FIELD_NUMBER: _ClassVar[int]
    GOAL_FIELD_NUMBER: _ClassVar[int]
    ENERGY_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    provenance: Provenance
    vessel: VesselInfo
    frame: Frame
    method: str
    t: _containers.RepeatedScalarFieldContainer[float]
    states: _containers.RepeatedCompositeFieldContainer[State]
    inputs: _containers.RepeatedCompositeFieldContainer[Input]
    astar_path: _containers.RepeatedCompositeFieldContainer[Point2]
    solver: SolverReport
    verification: VerificationReport
    start: State
    goal: State
    energy: float
    def __init__(self, schema_version: int | None = ..., provenance: Provenance | _Mapping | None = ..., vessel: VesselInfo | _Mapping | None = ..., frame: Frame | _Mapping | None = ..., method: str | None = ..., t: _Iterable[float] | None = ..., states: _Iterable[State | _Mapping] | None = ..., inputs: _Iterable[Input | _Mapping] | None = ..., astar_path: _Iterable[Point2 | _Mapping] | None = ..., solver: SolverReport | _Mapping | None = ..., verification: VerificationReport | _Mapping | None = ..., start: State | _Mapping | None = ..., goal: State | _Mapping | None = ..., energy: float | None = ...) -> None: ...
