from google.protobuf import descriptor_pb2 as _descriptor_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor
UNIT_FIELD_NUMBER: _ClassVar[int]
unit: _descriptor.FieldDescriptor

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
    def __init__(self, north: _Optional[float] = ..., east: _Optional[float] = ..., heading: _Optional[float] = ..., u: _Optional[float] = ..., v: _Optional[float] = ..., r: _Optional[float] = ...) -> None: ...

class ThrusterForce(_message.Message):
    __slots__ = ("fx", "fy")
    FX_FIELD_NUMBER: _ClassVar[int]
    FY_FIELD_NUMBER: _ClassVar[int]
    fx: float
    fy: float
    def __init__(self, fx: _Optional[float] = ..., fy: _Optional[float] = ...) -> None: ...

class Input(_message.Message):
    __slots__ = ("thrusters",)
    THRUSTERS_FIELD_NUMBER: _ClassVar[int]
    thrusters: _containers.RepeatedCompositeFieldContainer[ThrusterForce]
    def __init__(self, thrusters: _Optional[_Iterable[_Union[ThrusterForce, _Mapping]]] = ...) -> None: ...

class Point2(_message.Message):
    __slots__ = ("north", "east")
    NORTH_FIELD_NUMBER: _ClassVar[int]
    EAST_FIELD_NUMBER: _ClassVar[int]
    north: float
    east: float
    def __init__(self, north: _Optional[float] = ..., east: _Optional[float] = ...) -> None: ...

class Frame(_message.Message):
    __slots__ = ("name", "origin_lat_deg", "origin_lon_deg")
    NAME_FIELD_NUMBER: _ClassVar[int]
    ORIGIN_LAT_DEG_FIELD_NUMBER: _ClassVar[int]
    ORIGIN_LON_DEG_FIELD_NUMBER: _ClassVar[int]
    name: str
    origin_lat_deg: float
    origin_lon_deg: float
    def __init__(self, name: _Optional[str] = ..., origin_lat_deg: _Optional[float] = ..., origin_lon_deg: _Optional[float] = ...) -> None: ...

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
    def __init__(self, name: _Optional[str] = ..., x_m: _Optional[float] = ..., y_m: _Optional[float] = ..., max_thrust_n: _Optional[float] = ...) -> None: ...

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
    def __init__(self, name: _Optional[str] = ..., length_m: _Optional[float] = ..., beam_m: _Optional[float] = ..., thrusters: _Optional[_Iterable[_Union[ThrusterInfo, _Mapping]]] = ..., config_sha256: _Optional[str] = ...) -> None: ...

class PlanOptions(_message.Message):
    __slots__ = ("method", "time_step_s", "average_speed_mps", "obstacle_half_width_m", "length_padding_m", "sector_margin_m", "docking", "max_solve_time_s", "max_time_s", "near_quay_speed_mps", "near_quay_distance_m")
    METHOD_FIELD_NUMBER: _ClassVar[int]
    TIME_STEP_S_FIELD_NUMBER: _ClassVar[int]
    AVERAGE_SPEED_MPS_FIELD_NUMBER: _ClassVar[int]
    OBSTACLE_HALF_WIDTH_M_FIELD_NUMBER: _ClassVar[int]
    LENGTH_PADDING_M_FIELD_NUMBER: _ClassVar[int]
    SECTOR_MARGIN_M_FIELD_NUMBER: _ClassVar[int]
    DOCKING_FIELD_NUMBER: _ClassVar[int]
    MAX_SOLVE_TIME_S_FIELD_NUMBER: _ClassVar[int]
    MAX_TIME_S_FIELD_NUMBER: _ClassVar[int]
    NEAR_QUAY_SPEED_MPS_FIELD_NUMBER: _ClassVar[int]
    NEAR_QUAY_DISTANCE_M_FIELD_NUMBER: _ClassVar[int]
    method: str
    time_step_s: float
    average_speed_mps: float
    obstacle_half_width_m: float
    length_padding_m: float
    sector_margin_m: float
    docking: bool
    max_solve_time_s: float
    max_time_s: float
    near_quay_speed_mps: float
    near_quay_distance_m: float
    def __init__(self, method: _Optional[str] = ..., time_step_s: _Optional[float] = ..., average_speed_mps: _Optional[float] = ..., obstacle_half_width_m: _Optional[float] = ..., length_padding_m: _Optional[float] = ..., sector_margin_m: _Optional[float] = ..., docking: _Optional[bool] = ..., max_solve_time_s: _Optional[float] = ..., max_time_s: _Optional[float] = ..., near_quay_speed_mps: _Optional[float] = ..., near_quay_distance_m: _Optional[float] = ...) -> None: ...

class Forecast(_message.Message):
    __slots__ = ("wind_speed_mps", "wind_from_deg", "current_speed_mps", "current_towards_deg")
    WIND_SPEED_MPS_FIELD_NUMBER: _ClassVar[int]
    WIND_FROM_DEG_FIELD_NUMBER: _ClassVar[int]
    CURRENT_SPEED_MPS_FIELD_NUMBER: _ClassVar[int]
    CURRENT_TOWARDS_DEG_FIELD_NUMBER: _ClassVar[int]
    wind_speed_mps: float
    wind_from_deg: float
    current_speed_mps: float
    current_towards_deg: float
    def __init__(self, wind_speed_mps: _Optional[float] = ..., wind_from_deg: _Optional[float] = ..., current_speed_mps: _Optional[float] = ..., current_towards_deg: _Optional[float] = ...) -> None: ...

class PlanRequest(_message.Message):
    __slots__ = ("map_id", "map_json", "start", "goal", "options", "scenario", "scenario_sha256", "forecast", "departure_unix", "from_berth", "to_berth", "traffic", "vessel_id", "vessel_toml")
    MAP_ID_FIELD_NUMBER: _ClassVar[int]
    MAP_JSON_FIELD_NUMBER: _ClassVar[int]
    START_FIELD_NUMBER: _ClassVar[int]
    GOAL_FIELD_NUMBER: _ClassVar[int]
    OPTIONS_FIELD_NUMBER: _ClassVar[int]
    SCENARIO_FIELD_NUMBER: _ClassVar[int]
    SCENARIO_SHA256_FIELD_NUMBER: _ClassVar[int]
    FORECAST_FIELD_NUMBER: _ClassVar[int]
    DEPARTURE_UNIX_FIELD_NUMBER: _ClassVar[int]
    FROM_BERTH_FIELD_NUMBER: _ClassVar[int]
    TO_BERTH_FIELD_NUMBER: _ClassVar[int]
    TRAFFIC_FIELD_NUMBER: _ClassVar[int]
    VESSEL_ID_FIELD_NUMBER: _ClassVar[int]
    VESSEL_TOML_FIELD_NUMBER: _ClassVar[int]
    map_id: str
    map_json: str
    start: State
    goal: State
    options: PlanOptions
    scenario: str
    scenario_sha256: str
    forecast: Forecast
    departure_unix: float
    from_berth: str
    to_berth: str
    traffic: Traffic
    vessel_id: str
    vessel_toml: str
    def __init__(self, map_id: _Optional[str] = ..., map_json: _Optional[str] = ..., start: _Optional[_Union[State, _Mapping]] = ..., goal: _Optional[_Union[State, _Mapping]] = ..., options: _Optional[_Union[PlanOptions, _Mapping]] = ..., scenario: _Optional[str] = ..., scenario_sha256: _Optional[str] = ..., forecast: _Optional[_Union[Forecast, _Mapping]] = ..., departure_unix: _Optional[float] = ..., from_berth: _Optional[str] = ..., to_berth: _Optional[str] = ..., traffic: _Optional[_Union[Traffic, _Mapping]] = ..., vessel_id: _Optional[str] = ..., vessel_toml: _Optional[str] = ...) -> None: ...

class Provenance(_message.Message):
    __slots__ = ("tool", "tool_version", "created_utc", "map_name", "map_sha256", "scenario", "scenario_sha256", "request", "library_versions")
    class LibraryVersionsEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: str
        def __init__(self, key: _Optional[str] = ..., value: _Optional[str] = ...) -> None: ...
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
    def __init__(self, tool: _Optional[str] = ..., tool_version: _Optional[str] = ..., created_utc: _Optional[str] = ..., map_name: _Optional[str] = ..., map_sha256: _Optional[str] = ..., scenario: _Optional[str] = ..., scenario_sha256: _Optional[str] = ..., request: _Optional[_Union[PlanRequest, _Mapping]] = ..., library_versions: _Optional[_Mapping[str, str]] = ...) -> None: ...

class SolverReport(_message.Message):
    __slots__ = ("solver", "status", "converged", "iterations", "solve_time_s", "build_time_s", "astar_time_s", "total_time_s", "objective", "attempts", "n_obstacle_constraints", "n_rectangles", "max_constraint_violation", "notes", "rounds")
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
    ROUNDS_FIELD_NUMBER: _ClassVar[int]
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
    rounds: int
    def __init__(self, solver: _Optional[str] = ..., status: _Optional[str] = ..., converged: _Optional[bool] = ..., iterations: _Optional[int] = ..., solve_time_s: _Optional[float] = ..., build_time_s: _Optional[float] = ..., astar_time_s: _Optional[float] = ..., total_time_s: _Optional[float] = ..., objective: _Optional[float] = ..., attempts: _Optional[int] = ..., n_obstacle_constraints: _Optional[int] = ..., n_rectangles: _Optional[int] = ..., max_constraint_violation: _Optional[float] = ..., notes: _Optional[_Iterable[str]] = ..., rounds: _Optional[int] = ...) -> None: ...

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
    def __init__(self, kind: _Optional[str] = ..., detail: _Optional[str] = ..., value: _Optional[float] = ..., time_s: _Optional[float] = ...) -> None: ...

class VerificationReport(_message.Message):
    __slots__ = ("safe", "min_clearance_m", "nearest_polygon_id", "max_dynamics_error_m", "open_loop_drift_m", "bounds_ok", "max_speed_mps", "max_yaw_rate_dps", "max_thruster_force_n", "final_position_error_m", "final_heading_error_deg", "integrator_dt_s", "sample_dt_s", "max_allowed_dynamics_error_m", "violations", "max_near_quay_speed_mps", "vessel_distances", "min_vessel_distance_m", "encounters")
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
    MAX_NEAR_QUAY_SPEED_MPS_FIELD_NUMBER: _ClassVar[int]
    VESSEL_DISTANCES_FIELD_NUMBER: _ClassVar[int]
    MIN_VESSEL_DISTANCE_M_FIELD_NUMBER: _ClassVar[int]
    ENCOUNTERS_FIELD_NUMBER: _ClassVar[int]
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
    max_near_quay_speed_mps: float
    vessel_distances: _containers.RepeatedCompositeFieldContainer[VesselDistance]
    min_vessel_distance_m: float
    encounters: _containers.RepeatedCompositeFieldContainer[JudgedEncounter]
    def __init__(self, safe: _Optional[bool] = ..., min_clearance_m: _Optional[float] = ..., nearest_polygon_id: _Optional[str] = ..., max_dynamics_error_m: _Optional[float] = ..., open_loop_drift_m: _Optional[float] = ..., bounds_ok: _Optional[bool] = ..., max_speed_mps: _Optional[float] = ..., max_yaw_rate_dps: _Optional[float] = ..., max_thruster_force_n: _Optional[float] = ..., final_position_error_m: _Optional[float] = ..., final_heading_error_deg: _Optional[float] = ..., integrator_dt_s: _Optional[float] = ..., sample_dt_s: _Optional[float] = ..., max_allowed_dynamics_error_m: _Optional[float] = ..., violations: _Optional[_Iterable[_Union[Violation, _Mapping]]] = ..., max_near_quay_speed_mps: _Optional[float] = ..., vessel_distances: _Optional[_Iterable[_Union[VesselDistance, _Mapping]]] = ..., min_vessel_distance_m: _Optional[float] = ..., encounters: _Optional[_Iterable[_Union[JudgedEncounter, _Mapping]]] = ...) -> None: ...

class JudgedEncounter(_message.Message):
    __slots__ = ("vessel_id", "type", "ferry_role", "rule", "cpa_m", "tcpa_s", "passing_side", "crossed_ahead", "max_port_turn_deg", "action_s", "max_drift_deg", "verdicts")
    class VerdictsEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: str
        def __init__(self, key: _Optional[str] = ..., value: _Optional[str] = ...) -> None: ...
    VESSEL_ID_FIELD_NUMBER: _ClassVar[int]
    TYPE_FIELD_NUMBER: _ClassVar[int]
    FERRY_ROLE_FIELD_NUMBER: _ClassVar[int]
    RULE_FIELD_NUMBER: _ClassVar[int]
    CPA_M_FIELD_NUMBER: _ClassVar[int]
    TCPA_S_FIELD_NUMBER: _ClassVar[int]
    PASSING_SIDE_FIELD_NUMBER: _ClassVar[int]
    CROSSED_AHEAD_FIELD_NUMBER: _ClassVar[int]
    MAX_PORT_TURN_DEG_FIELD_NUMBER: _ClassVar[int]
    ACTION_S_FIELD_NUMBER: _ClassVar[int]
    MAX_DRIFT_DEG_FIELD_NUMBER: _ClassVar[int]
    VERDICTS_FIELD_NUMBER: _ClassVar[int]
    vessel_id: str
    type: str
    ferry_role: str
    rule: str
    cpa_m: float
    tcpa_s: float
    passing_side: str
    crossed_ahead: bool
    max_port_turn_deg: float
    action_s: float
    max_drift_deg: float
    verdicts: _containers.ScalarMap[str, str]
    def __init__(self, vessel_id: _Optional[str] = ..., type: _Optional[str] = ..., ferry_role: _Optional[str] = ..., rule: _Optional[str] = ..., cpa_m: _Optional[float] = ..., tcpa_s: _Optional[float] = ..., passing_side: _Optional[str] = ..., crossed_ahead: _Optional[bool] = ..., max_port_turn_deg: _Optional[float] = ..., action_s: _Optional[float] = ..., max_drift_deg: _Optional[float] = ..., verdicts: _Optional[_Mapping[str, str]] = ...) -> None: ...

class Traffic(_message.Message):
    __slots__ = ("sha256", "source", "safety_radius_m", "vessels", "encounters")
    SHA256_FIELD_NUMBER: _ClassVar[int]
    SOURCE_FIELD_NUMBER: _ClassVar[int]
    SAFETY_RADIUS_M_FIELD_NUMBER: _ClassVar[int]
    VESSELS_FIELD_NUMBER: _ClassVar[int]
    ENCOUNTERS_FIELD_NUMBER: _ClassVar[int]
    sha256: str
    source: str
    safety_radius_m: float
    vessels: _containers.RepeatedCompositeFieldContainer[TrafficVessel]
    encounters: _containers.RepeatedCompositeFieldContainer[Encounter]
    def __init__(self, sha256: _Optional[str] = ..., source: _Optional[str] = ..., safety_radius_m: _Optional[float] = ..., vessels: _Optional[_Iterable[_Union[TrafficVessel, _Mapping]]] = ..., encounters: _Optional[_Iterable[_Union[Encounter, _Mapping]]] = ...) -> None: ...

class Encounter(_message.Message):
    __slots__ = ("vessel_id", "type", "ferry_role", "rule", "cpa_m", "tcpa_s", "onset_s", "relative_bearing_deg", "course_difference_deg", "nav_status", "reason")
    VESSEL_ID_FIELD_NUMBER: _ClassVar[int]
    TYPE_FIELD_NUMBER: _ClassVar[int]
    FERRY_ROLE_FIELD_NUMBER: _ClassVar[int]
    RULE_FIELD_NUMBER: _ClassVar[int]
    CPA_M_FIELD_NUMBER: _ClassVar[int]
    TCPA_S_FIELD_NUMBER: _ClassVar[int]
    ONSET_S_FIELD_NUMBER: _ClassVar[int]
    RELATIVE_BEARING_DEG_FIELD_NUMBER: _ClassVar[int]
    COURSE_DIFFERENCE_DEG_FIELD_NUMBER: _ClassVar[int]
    NAV_STATUS_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    vessel_id: str
    type: str
    ferry_role: str
    rule: str
    cpa_m: float
    tcpa_s: float
    onset_s: float
    relative_bearing_deg: float
    course_difference_deg: float
    nav_status: str
    reason: str
    def __init__(self, vessel_id: _Optional[str] = ..., type: _Optional[str] = ..., ferry_role: _Optional[str] = ..., rule: _Optional[str] = ..., cpa_m: _Optional[float] = ..., tcpa_s: _Optional[float] = ..., onset_s: _Optional[float] = ..., relative_bearing_deg: _Optional[float] = ..., course_difference_deg: _Optional[float] = ..., nav_status: _Optional[str] = ..., reason: _Optional[str] = ...) -> None: ...

class TrafficVessel(_message.Message):
    __slots__ = ("id", "mmsi", "length_m", "beam_m", "track", "state", "sigma0_m", "sigma_growth_mps", "ais_class", "nav_status", "ship_type")
    ID_FIELD_NUMBER: _ClassVar[int]
    MMSI_FIELD_NUMBER: _ClassVar[int]
    LENGTH_M_FIELD_NUMBER: _ClassVar[int]
    BEAM_M_FIELD_NUMBER: _ClassVar[int]
    TRACK_FIELD_NUMBER: _ClassVar[int]
    STATE_FIELD_NUMBER: _ClassVar[int]
    SIGMA0_M_FIELD_NUMBER: _ClassVar[int]
    SIGMA_GROWTH_MPS_FIELD_NUMBER: _ClassVar[int]
    AIS_CLASS_FIELD_NUMBER: _ClassVar[int]
    NAV_STATUS_FIELD_NUMBER: _ClassVar[int]
    SHIP_TYPE_FIELD_NUMBER: _ClassVar[int]
    id: str
    mmsi: int
    length_m: float
    beam_m: float
    track: _containers.RepeatedCompositeFieldContainer[TrackPoint]
    state: VesselReport
    sigma0_m: float
    sigma_growth_mps: float
    ais_class: str
    nav_status: int
    ship_type: int
    def __init__(self, id: _Optional[str] = ..., mmsi: _Optional[int] = ..., length_m: _Optional[float] = ..., beam_m: _Optional[float] = ..., track: _Optional[_Iterable[_Union[TrackPoint, _Mapping]]] = ..., state: _Optional[_Union[VesselReport, _Mapping]] = ..., sigma0_m: _Optional[float] = ..., sigma_growth_mps: _Optional[float] = ..., ais_class: _Optional[str] = ..., nav_status: _Optional[int] = ..., ship_type: _Optional[int] = ...) -> None: ...

class TrackPoint(_message.Message):
    __slots__ = ("t_unix", "north", "east")
    T_UNIX_FIELD_NUMBER: _ClassVar[int]
    NORTH_FIELD_NUMBER: _ClassVar[int]
    EAST_FIELD_NUMBER: _ClassVar[int]
    t_unix: float
    north: float
    east: float
    def __init__(self, t_unix: _Optional[float] = ..., north: _Optional[float] = ..., east: _Optional[float] = ...) -> None: ...

class VesselReport(_message.Message):
    __slots__ = ("t_unix", "north", "east", "course_deg", "speed_mps")
    T_UNIX_FIELD_NUMBER: _ClassVar[int]
    NORTH_FIELD_NUMBER: _ClassVar[int]
    EAST_FIELD_NUMBER: _ClassVar[int]
    COURSE_DEG_FIELD_NUMBER: _ClassVar[int]
    SPEED_MPS_FIELD_NUMBER: _ClassVar[int]
    t_unix: float
    north: float
    east: float
    course_deg: float
    speed_mps: float
    def __init__(self, t_unix: _Optional[float] = ..., north: _Optional[float] = ..., east: _Optional[float] = ..., course_deg: _Optional[float] = ..., speed_mps: _Optional[float] = ...) -> None: ...

class VesselDistance(_message.Message):
    __slots__ = ("id", "min_distance_m", "t_s")
    ID_FIELD_NUMBER: _ClassVar[int]
    MIN_DISTANCE_M_FIELD_NUMBER: _ClassVar[int]
    T_S_FIELD_NUMBER: _ClassVar[int]
    id: str
    min_distance_m: float
    t_s: float
    def __init__(self, id: _Optional[str] = ..., min_distance_m: _Optional[float] = ..., t_s: _Optional[float] = ...) -> None: ...

class Trajectory(_message.Message):
    __slots__ = ("schema_version", "provenance", "vessel", "frame", "method", "t", "states", "inputs", "astar_path", "solver", "verification", "start", "goal", "energy", "forecast", "vessel_sha256", "departure_unix", "from_berth", "to_berth", "phases", "traffic")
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
    FORECAST_FIELD_NUMBER: _ClassVar[int]
    VESSEL_SHA256_FIELD_NUMBER: _ClassVar[int]
    DEPARTURE_UNIX_FIELD_NUMBER: _ClassVar[int]
    FROM_BERTH_FIELD_NUMBER: _ClassVar[int]
    TO_BERTH_FIELD_NUMBER: _ClassVar[int]
    PHASES_FIELD_NUMBER: _ClassVar[int]
    TRAFFIC_FIELD_NUMBER: _ClassVar[int]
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
    forecast: Forecast
    vessel_sha256: str
    departure_unix: float
    from_berth: str
    to_berth: str
    phases: _containers.RepeatedCompositeFieldContainer[Phase]
    traffic: Traffic
    def __init__(self, schema_version: _Optional[int] = ..., provenance: _Optional[_Union[Provenance, _Mapping]] = ..., vessel: _Optional[_Union[VesselInfo, _Mapping]] = ..., frame: _Optional[_Union[Frame, _Mapping]] = ..., method: _Optional[str] = ..., t: _Optional[_Iterable[float]] = ..., states: _Optional[_Iterable[_Union[State, _Mapping]]] = ..., inputs: _Optional[_Iterable[_Union[Input, _Mapping]]] = ..., astar_path: _Optional[_Iterable[_Union[Point2, _Mapping]]] = ..., solver: _Optional[_Union[SolverReport, _Mapping]] = ..., verification: _Optional[_Union[VerificationReport, _Mapping]] = ..., start: _Optional[_Union[State, _Mapping]] = ..., goal: _Optional[_Union[State, _Mapping]] = ..., energy: _Optional[float] = ..., forecast: _Optional[_Union[Forecast, _Mapping]] = ..., vessel_sha256: _Optional[str] = ..., departure_unix: _Optional[float] = ..., from_berth: _Optional[str] = ..., to_berth: _Optional[str] = ..., phases: _Optional[_Iterable[_Union[Phase, _Mapping]]] = ..., traffic: _Optional[_Union[Traffic, _Mapping]] = ...) -> None: ...

class PlanResponse(_message.Message):
    __slots__ = ("trajectory", "ok", "reason", "request_id", "summary_json", "summary")
    TRAJECTORY_FIELD_NUMBER: _ClassVar[int]
    OK_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    REQUEST_ID_FIELD_NUMBER: _ClassVar[int]
    SUMMARY_JSON_FIELD_NUMBER: _ClassVar[int]
    SUMMARY_FIELD_NUMBER: _ClassVar[int]
    trajectory: Trajectory
    ok: bool
    reason: str
    request_id: str
    summary_json: str
    summary: PlanSummary
    def __init__(self, trajectory: _Optional[_Union[Trajectory, _Mapping]] = ..., ok: _Optional[bool] = ..., reason: _Optional[str] = ..., request_id: _Optional[str] = ..., summary_json: _Optional[str] = ..., summary: _Optional[_Union[PlanSummary, _Mapping]] = ...) -> None: ...

class PlanSummary(_message.Message):
    __slots__ = ("status", "converged", "safe", "duration_s", "n_steps", "energy", "min_clearance_m", "astar_time_s", "solve_time_s", "build_time_s", "total_time_s", "iterations", "rounds", "attempts", "ok", "reason", "max_near_quay_speed_mps", "phases", "min_vessel_distance_m")
    STATUS_FIELD_NUMBER: _ClassVar[int]
    CONVERGED_FIELD_NUMBER: _ClassVar[int]
    SAFE_FIELD_NUMBER: _ClassVar[int]
    DURATION_S_FIELD_NUMBER: _ClassVar[int]
    N_STEPS_FIELD_NUMBER: _ClassVar[int]
    ENERGY_FIELD_NUMBER: _ClassVar[int]
    MIN_CLEARANCE_M_FIELD_NUMBER: _ClassVar[int]
    ASTAR_TIME_S_FIELD_NUMBER: _ClassVar[int]
    SOLVE_TIME_S_FIELD_NUMBER: _ClassVar[int]
    BUILD_TIME_S_FIELD_NUMBER: _ClassVar[int]
    TOTAL_TIME_S_FIELD_NUMBER: _ClassVar[int]
    ITERATIONS_FIELD_NUMBER: _ClassVar[int]
    ROUNDS_FIELD_NUMBER: _ClassVar[int]
    ATTEMPTS_FIELD_NUMBER: _ClassVar[int]
    OK_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    MAX_NEAR_QUAY_SPEED_MPS_FIELD_NUMBER: _ClassVar[int]
    PHASES_FIELD_NUMBER: _ClassVar[int]
    MIN_VESSEL_DISTANCE_M_FIELD_NUMBER: _ClassVar[int]
    status: str
    converged: bool
    safe: bool
    duration_s: float
    n_steps: int
    energy: float
    min_clearance_m: float
    astar_time_s: float
    solve_time_s: float
    build_time_s: float
    total_time_s: float
    iterations: int
    rounds: int
    attempts: int
    ok: bool
    reason: str
    max_near_quay_speed_mps: float
    phases: _containers.RepeatedCompositeFieldContainer[Phase]
    min_vessel_distance_m: float
    def __init__(self, status: _Optional[str] = ..., converged: _Optional[bool] = ..., safe: _Optional[bool] = ..., duration_s: _Optional[float] = ..., n_steps: _Optional[int] = ..., energy: _Optional[float] = ..., min_clearance_m: _Optional[float] = ..., astar_time_s: _Optional[float] = ..., solve_time_s: _Optional[float] = ..., build_time_s: _Optional[float] = ..., total_time_s: _Optional[float] = ..., iterations: _Optional[int] = ..., rounds: _Optional[int] = ..., attempts: _Optional[int] = ..., ok: _Optional[bool] = ..., reason: _Optional[str] = ..., max_near_quay_speed_mps: _Optional[float] = ..., phases: _Optional[_Iterable[_Union[Phase, _Mapping]]] = ..., min_vessel_distance_m: _Optional[float] = ...) -> None: ...

class Phase(_message.Message):
    __slots__ = ("name", "t0_s", "t1_s")
    NAME_FIELD_NUMBER: _ClassVar[int]
    T0_S_FIELD_NUMBER: _ClassVar[int]
    T1_S_FIELD_NUMBER: _ClassVar[int]
    name: str
    t0_s: float
    t1_s: float
    def __init__(self, name: _Optional[str] = ..., t0_s: _Optional[float] = ..., t1_s: _Optional[float] = ...) -> None: ...

class Queued(_message.Message):
    __slots__ = ("position",)
    POSITION_FIELD_NUMBER: _ClassVar[int]
    position: int
    def __init__(self, position: _Optional[int] = ...) -> None: ...

class Accepted(_message.Message):
    __slots__ = ("worker",)
    WORKER_FIELD_NUMBER: _ClassVar[int]
    worker: str
    def __init__(self, worker: _Optional[str] = ...) -> None: ...

class AstarReady(_message.Message):
    __slots__ = ("path", "time_s")
    PATH_FIELD_NUMBER: _ClassVar[int]
    TIME_S_FIELD_NUMBER: _ClassVar[int]
    path: _containers.RepeatedCompositeFieldContainer[Point2]
    time_s: float
    def __init__(self, path: _Optional[_Iterable[_Union[Point2, _Mapping]]] = ..., time_s: _Optional[float] = ...) -> None: ...

class SolverProgress(_message.Message):
    __slots__ = ("round", "iteration", "objective", "constraint_violation")
    ROUND_FIELD_NUMBER: _ClassVar[int]
    ITERATION_FIELD_NUMBER: _ClassVar[int]
    OBJECTIVE_FIELD_NUMBER: _ClassVar[int]
    CONSTRAINT_VIOLATION_FIELD_NUMBER: _ClassVar[int]
    round: int
    iteration: int
    objective: float
    constraint_violation: float
    def __init__(self, round: _Optional[int] = ..., iteration: _Optional[int] = ..., objective: _Optional[float] = ..., constraint_violation: _Optional[float] = ...) -> None: ...

class PlanEvent(_message.Message):
    __slots__ = ("request_id", "queued", "accepted", "astar", "progress", "result")
    REQUEST_ID_FIELD_NUMBER: _ClassVar[int]
    QUEUED_FIELD_NUMBER: _ClassVar[int]
    ACCEPTED_FIELD_NUMBER: _ClassVar[int]
    ASTAR_FIELD_NUMBER: _ClassVar[int]
    PROGRESS_FIELD_NUMBER: _ClassVar[int]
    RESULT_FIELD_NUMBER: _ClassVar[int]
    request_id: str
    queued: Queued
    accepted: Accepted
    astar: AstarReady
    progress: SolverProgress
    result: PlanResponse
    def __init__(self, request_id: _Optional[str] = ..., queued: _Optional[_Union[Queued, _Mapping]] = ..., accepted: _Optional[_Union[Accepted, _Mapping]] = ..., astar: _Optional[_Union[AstarReady, _Mapping]] = ..., progress: _Optional[_Union[SolverProgress, _Mapping]] = ..., result: _Optional[_Union[PlanResponse, _Mapping]] = ...) -> None: ...

class ListMapsRequest(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class MapInfo(_message.Message):
    __slots__ = ("id", "name", "frame", "polygons", "sha256")
    ID_FIELD_NUMBER: _ClassVar[int]
    NAME_FIELD_NUMBER: _ClassVar[int]
    FRAME_FIELD_NUMBER: _ClassVar[int]
    POLYGONS_FIELD_NUMBER: _ClassVar[int]
    SHA256_FIELD_NUMBER: _ClassVar[int]
    id: str
    name: str
    frame: str
    polygons: int
    sha256: str
    def __init__(self, id: _Optional[str] = ..., name: _Optional[str] = ..., frame: _Optional[str] = ..., polygons: _Optional[int] = ..., sha256: _Optional[str] = ...) -> None: ...

class ListMapsResponse(_message.Message):
    __slots__ = ("maps",)
    MAPS_FIELD_NUMBER: _ClassVar[int]
    maps: _containers.RepeatedCompositeFieldContainer[MapInfo]
    def __init__(self, maps: _Optional[_Iterable[_Union[MapInfo, _Mapping]]] = ...) -> None: ...
