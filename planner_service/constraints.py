"""The OCP's path constraints, one class per type.

A path constraint type holds its data (rectangles, zones, vessel discs, ...) and answers every
question the OCP and the lazy solve ask of it:

- `reads`, `state_size`: its function reads x_k[:state_size] (2 the position, 3 the pose, 6 the whole
  state), or with reads = "input" the scaled inputs u_k (nodes 0..N-1);
- `function(opts)`: the SX function C(z, row) >= 0 of one (node, j) pair, `rows_per_pair` values;
- `cache_key(opts)`: what the compiled function depends on beyond its expression's inputs;
- `rows(pairs, origin)`: each pair's parameter row, positions relative to the NLP's origin;
- `near(x, distance)` / `violated(x)`: the (node, j) pairs a trajectory x (6, N+1) needs or breaks;
- `label`: its name in the solver's and the verification's reports.

planner_service.ocp builds, differentiates (stage by stage) and reports any list of them;
planner_service.planner adds their pairs lazily. A new kind of constraint (the azimuth sectors, the
rules of the road) is one new class here: neither of those modules changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from planner_service.obstacles import (
    EC,
    NC,
    constraint_value,
    distance_to_rects,
    hull_points_ned,
    obstacle_function,
    pairs_within,
)
from planner_service.zones import ZONE_WIDTH
from sim.traffic.colregs import KEEP_COURSE_DEG, KEEP_SPEED_FRACTION

Pairs = set[tuple[int, int]]  # (node k, index j) of one constraint type

# a node this close to a constraint carries it from the first solve (the rest are added when violated)
LAND_ACTIVATION_M = 15.0  # PlanOptions.activation_distance_m's default
BERTH_ACTIVATION_M = 8.0
VESSEL_ACTIVATION_M = 15.0


def inner_nodes(x: np.ndarray) -> np.ndarray:
    """The nodes 1..N-1 of x (6, N+1): the ends are fixed by the boundary conditions."""
    return np.arange(1, x.shape[1] - 1)


def relative_rects(rects: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """Rectangles with their centres relative to `origin` (the NLP works relative to the start)."""
    rects = np.array(rects, dtype=float, copy=True).reshape(-1, 5)
    rects[:, NC] -= origin[0]
    rects[:, EC] -= origin[1]
    return rects


class PathConstraint:
    """One type of the OCP's path constraints C(x_k[:state_size], row_j) >= 0 (see the module)."""

    label = "path constraint"
    reads = "state"  # or "input"
    state_size = 2
    rows_per_pair = 1
    activation_m = 0.0  # a node this close to the constraint carries it from the first solve (a subclass's)
    lazy = True  # pairs are chosen near the trajectory and added when violated (else all from the start)

    def function(self, opts) -> ca.Function:
        raise NotImplementedError

    def cache_key(self, opts) -> tuple:
        return (type(self).__name__,)

    def rows(self, pairs: np.ndarray, origin: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def near(self, x: np.ndarray, distance: float) -> Pairs:
        raise NotImplementedError

    def violated(self, x: np.ndarray) -> Pairs:
        raise NotImplementedError

    def initial_pairs(self, x: np.ndarray) -> Pairs:
        return self.near(x, self.activation_m)

    def pair_array(self, pairs: Pairs) -> np.ndarray:
        """The pairs in the NLP's row order."""
        return np.array(sorted(pairs), dtype=int).reshape(-1, 2)


@dataclass(eq=False)
class LandRectangles(PathConstraint):
    """The thesis's obstacles (3.13)-(3.14): the centre outside each edge rectangle [nc, ec, a, b,
    alpha], with the conservative smooth |.| (planner_service.obstacles)."""

    rects: np.ndarray
    activation_m: float = LAND_ACTIVATION_M
    dense: bool = False  # every node against every rectangle (the dense benchmark configuration)
    label = "land obstacle"

    def function(self, opts) -> ca.Function:
        p, rc = ca.SX.sym("p", 2), ca.SX.sym("rect", 5)
        return ca.Function("C", [p, rc], [obstacle_function(rc, p[0], p[1], opts.obstacle_abs_smoothing)])

    def cache_key(self, opts) -> tuple:
        return ("land", opts.obstacle_abs_smoothing)

    def rows(self, pairs, origin):
        return relative_rects(self.rects[pairs[:, 1]], origin)

    def initial_pairs(self, x):
        return self.near(x, np.inf if self.dense else self.activation_m)

    def near(self, x, distance):
        n, e = x[0, 1:-1], x[1, 1:-1]
        k, j = pairs_within(self.rects, n, e, distance)
        close = distance_to_rects(self.rects[j], n[k], e[k]) <= distance
        return set(zip((k[close] + 1).tolist(), j[close].tolist()))

    def violated(self, x):
        """Only the rectangles whose bounding box holds a node can be violated there (pairs_within),
        so only those are evaluated: the exact check of every rectangle at every node."""
        n, e = x[0, 1:-1], x[1, 1:-1]
        k, j = pairs_within(self.rects, n, e, 0.0)
        inside = constraint_value(self.rects[j], n[k], e[k]) < -1e-6
        return set(zip((k[inside] + 1).tolist(), j[inside].tolist()))


@dataclass(eq=False)
class BerthHull(PathConstraint):
    """Every hull vertex outside the one-sided rectangles behind a docking quay
    (planner_service.obstacles.berth_rectangles). `keep` filters the pairs a crossing allows (the
    alongside rectangles only near its ends, planner_service.planner)."""

    rects: np.ndarray
    hull_body: np.ndarray  # (P, 2) hull vertices, body frame
    keep: object = None  # Pairs -> Pairs, or None for all
    activation_m: float = BERTH_ACTIVATION_M
    label = "berth hull vertex"
    state_size = 3

    @property
    def rows_per_pair(self) -> int:
        return len(self.hull_body)

    def _kept(self, pairs: Pairs) -> Pairs:
        return pairs if self.keep is None else self.keep(pairs)

    def function(self, opts) -> ca.Function:
        pose, rc = ca.SX.sym("pose", 3), ca.SX.sym("rect", 5)
        ns, es = hull_points_ned(self.hull_body, pose[0], pose[1], pose[2])
        d = opts.obstacle_abs_smoothing
        values = ca.vertcat(*[obstacle_function(rc, n, e, d) for n, e in zip(ns, es)])
        return ca.Function("C_hull", [pose, rc], [values])

    def cache_key(self, opts) -> tuple:
        return ("berth_hull", opts.obstacle_abs_smoothing, np.asarray(self.hull_body, dtype=float).tobytes())

    def rows(self, pairs, origin):
        return relative_rects(self.rects[pairs[:, 1]], origin)

    def near(self, x, distance):
        if not len(self.rects):
            return set()
        d = distance_to_rects(self.rects, x[0, 1:-1, None], x[1, 1:-1, None])
        k, j = np.nonzero(d <= distance)
        return self._kept(set(zip((k + 1).tolist(), j.tolist())))

    def violated(self, x):
        if not len(self.rects):
            return set()
        ns, es = hull_points_ned(self.hull_body, x[0, 1:-1, None], x[1, 1:-1, None], x[2, 1:-1, None])
        worst = np.min([constraint_value(self.rects, n, e) for n, e in zip(ns, es)], axis=0)  # (N-1, nb)
        k, j = np.nonzero(worst < -1e-6)
        return self._kept(set(zip((k + 1).tolist(), j.tolist())))


SPEED_ZONE_GAIN = 10.0  # 1/s^2: outside the zone the allowed speed^2 grows by this per m^2 of distance


@dataclass(eq=False)
class SpeedZones(PathConstraint):
    """A crossing's near-quay speed limits (planner_service.zones rows): every inner node against
    every zone (a handful of zones), C_speed = limit^2 + K excess^2 - u^2 - v^2 >= 0, excess the
    hull's distance outside the zone's box (the hull's side ~ the centre's distance less half the
    beam) through a smooth max(0, .): inside the zone the speed is limited, a metre outside it is
    free (K = SPEED_ZONE_GAIN)."""

    zones: np.ndarray  # (n, ZONE_WIDTH)
    label = "near-quay speed zone"
    state_size = 6
    lazy = False

    def function(self, opts) -> ca.Function:
        x, z = ca.SX.sym("x", 6), ca.SX.sym("zone", ZONE_WIDTH)
        rel = x[0:2] - z[0:2]
        along, off = ca.dot(rel, z[2:4]), ca.dot(rel, z[4:6]) - z[9]

        def relu2(v):
            return (0.5 * (v + ca.sqrt(v * v + 1e-4))) ** 2

        excess = relu2(off - z[7]) + relu2(-z[7] - along) + relu2(along - z[6] - z[7])
        g = z[8] ** 2 + SPEED_ZONE_GAIN * excess - (x[3] ** 2 + x[4] ** 2)
        return ca.Function("C_speed", [x, z], [g])

    def rows(self, pairs, origin):
        zones = np.asarray(self.zones, dtype=float)[pairs[:, 1]].copy()
        zones[:, 0:2] -= origin
        return zones

    def near(self, x, distance):
        return {(int(k), j) for j in range(len(self.zones)) for k in inner_nodes(x)}

    def violated(self, x):
        return set()  # every pair is in the NLP from the start

    def pair_array(self, pairs):
        return np.array(sorted(pairs, key=lambda p: (p[1], p[0])), dtype=int).reshape(-1, 2)


@dataclass(eq=False)
class VesselDiscs(PathConstraint):
    """Other vessels (planner_service.avoidance): the centre's distance to each slot's disc [north,
    east, radius] at node k, smoothed at the disc's centre, is >= 0."""

    slot_rows: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))  # (N+1, slots, 3)
    activation_m: float = VESSEL_ACTIVATION_M
    label = "vessel safety domain"

    def function(self, opts) -> ca.Function:
        p, row = ca.SX.sym("p", 2), ca.SX.sym("vessel", 3)
        rel = p - row[0:2]
        return ca.Function("C_vessel", [p, row], [ca.sqrt(ca.dot(rel, rel) + 1e-6) - row[2]])

    def rows(self, pairs, origin):
        rows = self.slot_rows[pairs[:, 0], pairs[:, 1]].copy()
        rows[:, 0:2] -= origin
        return rows

    def near(self, x, distance):
        """The planner gives the OCP only these (and adds the violated ones after a solve): a disc far
        from the path costs IPOPT as much as a near one (1 500 more constraints doubled S3's time
        per iteration), and does nothing."""
        rows = self.slot_rows
        if rows is None or not rows.size:
            return set()
        d = np.hypot(x[0][:, None] - rows[:, :, 0], x[1][:, None] - rows[:, :, 1]) - rows[:, :, 2]
        k, j = np.nonzero(d[1:-1] < distance)
        return set(zip((k + 1).tolist(), j.tolist()))

    def violated(self, x):
        return self.near(x, 0.0)


@dataclass(eq=False)
class AzimuthSectors(PathConstraint):
    """Each thruster with a sector (sim.vessel.Thruster.sector_deg) pushes inside it: its force f_i
    between the sector's edge directions a_i and b_i (at most 180 degrees apart), a x f_i >= 0 and
    f_i x b_i >= 0 — two linear constraints per thruster and interval, on every interval. With the
    force discs, the force lies in the sector's slice of the disc."""

    thrusters: tuple  # the vessel's, in input order
    label = "thruster azimuth sector"
    reads = "input"
    lazy = False

    @property
    def rows_per_pair(self) -> int:
        return 2 * len(self._sectored())

    def _sectored(self) -> list[int]:
        return [i for i, t in enumerate(self.thrusters) if t.sector_deg is not None]

    def function(self, opts) -> ca.Function:
        u, row = ca.SX.sym("u", 2 * len(self.thrusters)), ca.SX.sym("row", 1)
        values = []
        for i in self._sectored():
            lo, hi = self.thrusters[i].sector_rad
            fx, fy = u[2 * i], u[2 * i + 1]
            values += [np.cos(lo) * fy - np.sin(lo) * fx, fx * np.sin(hi) - fy * np.cos(hi)]
        return ca.Function("C_sector", [u, row], [row[0] * ca.vertcat(*values)])

    def cache_key(self, opts) -> tuple:
        return ("sector", tuple(t.sector_deg for t in self.thrusters))

    def rows(self, pairs, origin):
        return np.ones((len(pairs), 1))

    def near(self, x, distance):
        if not self._sectored():
            return set()
        return {(k, 0) for k in range(x.shape[1] - 1)}  # every interval's inputs

    def violated(self, x):
        return set()  # every pair is in the NLP from the start


# rule 8's readily apparent aspect and the duties of rules 14, 15, 17 and 18, as the OCP keeps them
MAX_DRIFT_DEG = 30.0  # the heading within this of the course over ground while making way ...
DRIFT_FREE_MPS = 0.2  # ... (a ferry slower than this may crab)
MAX_PORT_TURN_DEG = 10.0  # a stand-on ferry turns at most this to port (it slows or turns to starboard)
ENCOUNTER_BEFORE_S, ENCOUNTER_AFTER_S = 40.0, 10.0  # the window around the CPA the rules hold in
BOW_ZONE_S, BOW_ZONE_LENGTHS = 30.0, 3.0  # giving way, the ferry stays out of this far ahead of her bow ...
BOW_ZONE_MARGIN_M = 3.0  # ... and this wide beyond the hulls' half-beams and the safety radius
RULE_ROW = 14  # [floor, stand_on, bow rect nc ec a b alpha, bow_on, her north east, her starboard n e, margin, side_on]


@dataclass(eq=False)
class EncounterRules(PathConstraint):
    """The rules of the road at the nodes of each encounter's window (ENCOUNTER_BEFORE_S before its
    CPA to ENCOUNTER_AFTER_S after, sim.traffic.colregs, along the trajectory at hand: the guess first, then
    each solution). Per (node, vessel), four rows:
    1. rule 8: the drift within MAX_DRIFT_DEG while making way, tan(30 deg) u + slack - |v| >= 0, the
       slack tan(30 deg) DRIFT_FREE_MPS at rest and none from DRIFT_FREE_MPS up (the other skipper
       reads the ferry's bow as its course: no crabbing, no going astern faster than that);
    2. rule 17, stand-on: the heading at most MAX_PORT_TURN_DEG to port of where it was at the onset;
    3. rules 15 and 18, give-way: the centre outside a rectangle ahead of her bow (BOW_ZONE_S of her
       speed or BOW_ZONE_LENGTHS of her length; the thesis obstacle function): the ferry passes astern;
    4. rule 14, head-on: the centre on her port side by the safety radius and both half-beams (port to
       port).
    Rule 17(a)'s course and speed are `CourseAndSpeedKept`'s, a type of their own: as two more rows
    here, held at 1 in every plan that does not need them, they tripled IPOPT's iterations. A row a duty does not ask for is held at 1 (always met). The duties (sim.traffic.colregs.Duty)
    are fixed by the first classification, or `given` by the re-planning loop (kept across re-plans);
    the geometry follows the vessel's prediction at each node."""

    vessels: list  # the slotted vessels (sim.traffic.vessels.TrafficVessel)
    departure_unix: float
    h: float  # node spacing [s]
    safety_radius_m: float = 5.0
    own_half_beam_m: float = 1.4
    given: dict = field(default_factory=dict)  # vessel id -> Duty, kept from earlier plans (the loop's)
    chosen: dict = field(default_factory=dict)  # vessel index -> Duty, this plan's
    keeps_course: bool = False  # rule 17(a) for a stand-on ferry making way: a re-plan's (see CourseAndSpeedKept)
    _numeric: ca.Function | None = field(default=None, repr=False)
    label = "rules of the road (drift, stand-on turn, astern, port to port)"
    state_size = 6
    rows_per_pair = 4
    lazy = False

    def function(self, opts) -> ca.Function:
        x, r = ca.SX.sym("x", 6), ca.SX.sym("rule", RULE_ROW)
        k = math.tan(math.radians(MAX_DRIFT_DEG))
        # slack for a slow ferry: k DRIFT_FREE_MPS at rest, none from DRIFT_FREE_MPS up (a smooth max(0, .))
        z = 1.0 - (x[3] ** 2 + x[4] ** 2) / DRIFT_FREE_MPS**2
        slack = k * DRIFT_FREE_MPS * 0.5 * (z + ca.sqrt(z * z + 1e-4))
        drift = k * x[3] + slack - ca.sqrt(x[4] ** 2 + 1e-6)
        port = r[1] * (x[2] - r[0])
        bow = r[7] * obstacle_function(r[2:7], x[0], x[1], opts.obstacle_abs_smoothing) + (1 - r[7])
        side = r[13] * (-((x[0] - r[8]) * r[10] + (x[1] - r[9]) * r[11]) - r[12]) + (1 - r[13])
        return ca.Function("C_rules", [x, r], [ca.vertcat(drift, port, bow, side)])

    def cache_key(self, opts) -> tuple:
        return ("rules", opts.obstacle_abs_smoothing)

    def rows(self, pairs, origin):
        out = np.zeros((len(pairs), RULE_ROW))
        for i, (k, j) in enumerate(pairs):
            v, d = self.vessels[j], self.chosen[j]
            floor, stand_on = d.heading_rad - math.radians(MAX_PORT_TURN_DEG), float(d.ferry_role == "stand-on")
            bow_on, side_on = float(d.rule in ("15", "18")), float(d.rule == "14")
            t = self.departure_unix + k * self.h
            pos, course = v.position(t)[0] - origin, float(v.course(t)[0])
            c, s = math.cos(course), math.sin(course)
            reach = max(BOW_ZONE_S * float(np.hypot(*v.velocity(t)[0])), BOW_ZONE_LENGTHS * v.length_m)
            half_width = 0.5 * v.beam_m + self.safety_radius_m + self.own_half_beam_m + BOW_ZONE_MARGIN_M
            centre = pos + (0.5 * v.length_m + 0.5 * reach) * np.array([c, s])
            margin = 0.5 * v.beam_m + self.safety_radius_m + self.own_half_beam_m
            out[i] = [floor, stand_on, centre[0], centre[1], 0.5 * reach, half_width, course, bow_on,
                      pos[0], pos[1], -s, c, margin, side_on]  # fmt: skip
        return out

    def classify(self, x: np.ndarray) -> list:
        """The encounters along x (6, N+1); each vessel's duty fixed the first time (or given)."""
        from sim.traffic.colregs import Duty, encounters

        found = encounters(self.vessels, np.arange(x.shape[1]) * self.h, self.departure_unix, x)
        for j, e in enumerate(found):
            if j in self.chosen:
                continue
            if e.vessel_id in self.given:
                self.chosen[j] = self.given[e.vessel_id]
            elif e.type != "none":
                self.chosen[j] = Duty.of(e, self.vessels[j], self.departure_unix, x, self.h, self.keeps_course)
        return found

    def duties_by_id(self) -> dict:
        """This plan's duties by vessel id (what the re-planning loop keeps)."""
        return {d.vessel_id: d for d in self.chosen.values()}

    def near(self, x, distance):
        n, out = x.shape[1] - 1, set()
        for j, e in enumerate(self.classify(x)):
            d = self.chosen.get(j)
            if d is None or e.type == "none":
                continue
            a = max(int(math.floor((e.tcpa_s - ENCOUNTER_BEFORE_S) / self.h)), 1)
            b = min(int(math.ceil((e.tcpa_s + ENCOUNTER_AFTER_S) / self.h)), n - 1)
            out |= {(k, j) for k in range(a, b + 1)}
        return out

    def violated(self, x):
        """The nodes of the windows along a new solution (its CPA may have moved) where a rule is broken."""
        pairs = sorted(self.near(x, 0.0))
        if not pairs:
            return set()
        if self._numeric is None:  # built once: the rounds ask again
            self._numeric = self.function(_NumericOpts())
        fn = self._numeric
        rows = self.rows(np.array(pairs), np.zeros(2))
        out = set()
        for (node, j), row in zip(pairs, rows):
            if float(np.min(np.asarray(fn(x[:, node], row)))) < -1e-6:
                out.add((node, j))
        return out


@dataclass(eq=False)
class CourseAndSpeedKept(PathConstraint):
    """Rule 17(a): a stand-on ferry already making way as the encounter begins at a re-plan keeps its
    course and speed — the heading within KEEP_COURSE_DEG either side of the one it
    had, its surge at least KEEP_SPEED_FRACTION of it — until STAND_ON_KEEP_S before the CPA, while
    the give-way vessel can still act (sim.traffic.colregs.Duty.keep_until_unix); after that it acts
    (rule 17(b)). The duties are `rules`' (EncounterRules classifies first); three rows per pair.
    Only in the loop's re-plans: their guess is the plan being flown, so the CPA the keep ends before
    is the one ahead; a plan's first guess (a crawl to let a vessel pass) puts it anywhere."""

    rules: EncounterRules
    label = "rule 17(a): course and speed kept"
    state_size = 6
    rows_per_pair = 3
    lazy = False

    def function(self, opts) -> ca.Function:
        x, r = ca.SX.sym("x", 6), ca.SX.sym("keep", 3)  # [heading floor, heading ceiling, surge floor]
        return ca.Function("C_keep", [x, r], [ca.vertcat(x[2] - r[0], r[1] - x[2], x[3] - r[2])])

    def cache_key(self, opts) -> tuple:
        return ("keep",)

    def rows(self, pairs, origin):
        out = np.zeros((len(pairs), 3))
        for i, (_, j) in enumerate(pairs):
            d, band = self.rules.chosen[j], math.radians(KEEP_COURSE_DEG)
            out[i] = [d.heading_rad - band, d.heading_rad + band, KEEP_SPEED_FRACTION * d.surge_mps]
        return out

    def near(self, x, distance):
        self.rules.classify(x)
        n, out = x.shape[1] - 1, set()
        for j, d in self.rules.chosen.items():
            if d.rule == "17" and d.keep_until_unix > self.rules.departure_unix:
                last = min(int(math.floor((d.keep_until_unix - self.rules.departure_unix) / self.rules.h)), n - 1)
                out |= {(k, j) for k in range(1, last + 1)}
        return out

    def violated(self, x):
        return set()  # every pair is in the NLP from the start


@dataclass(frozen=True)
class _NumericOpts:
    obstacle_abs_smoothing: float = 0.0
