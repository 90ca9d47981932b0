"""The planner over the whole harbour: sector growth, separate water, the drift-aware guess, bounded
work (map extent, simplification, budgets) and the request's time limit."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

import planner_service.planner as planner
from planner_service import DEFAULT_MAP
from planner_service.maps import HarbourMap, make_polygon
from planner_service.planner import Hooks, PlanCancelled, PlanOptions, PlanTimeLimit, plan
from sim.errors import InputError

# pair 17 of benchmarks/harbour_pairs.py (seed 20201): a berth behind a pier, 220 m from the start;
# the water joins them only outside the default 30 m sector
BEHIND_PIER = (
    np.array([267.83, 1055.3, math.radians(33.4), 0, 0, 0]),
    np.array([280.22, 1275.3, math.radians(109.1), 0, 0, 0]),
)


@pytest.mark.slow
def test_a_request_without_a_path_in_its_default_sector_plans_after_the_sector_grows(params, harbour):
    start, goal = BEHIND_PIER
    opts = PlanOptions(docking=True)
    sector = planner.sector_box(np.array([start[:2], goal[:2]]), opts.sector_margin_m)
    assert (
        planner._water_joins(harbour.simplified(planner.SIMPLIFY_TOLERANCE_M)[0], start, goal, opts, sector)
        is False
    )  # no path in that sector
    r = plan(params, harbour, start, goal, opts)
    assert any("margin grown to 60 m" in n for n in r.notes), r.notes
    assert r.ok and r.verification.safe, r.reason
    assert r.obstacles.sector[1] - r.obstacles.sector[0] > 2 * 60.0


# pair 23 of benchmarks/harbour_pairs.py: a berth 386 m from the start, around the piers; the first
# grown sector that joins them (margin 960 m) holds a 3.7 km detour, the whole map a 2.6 km one
AROUND_THE_PIERS = (
    np.array([-396.06, 89.4, 3.06, 0.0, 0.0, 0.0]),
    np.array([-90.37, -146.513, 3.987, 0.0, 0.0, 0.0]),
)


@pytest.mark.slow
def test_a_detour_is_the_shortest_on_the_map_not_the_first_the_grown_sector_holds(params, harbour):
    from planner_service.astar import least_cost_path, path_cost
    from planner_service.obstacles import IllegalGrid, sector_obstacles

    start, goal = AROUND_THE_PIERS
    opts = PlanOptions(docking=True)
    notes = []
    _, waypoints, _ = planner.prepare(params, harbour, start, goal, opts, planner.Timing(), notes)
    assert any("shorter detour" in n for n in notes), notes
    # the shortest grid path over the whole map, searched directly
    simple = harbour.simplified(planner.SIMPLIFY_TOLERANCE_M)[0]
    n0, n1, e0, e1 = harbour.extent
    m = opts.sector_margin_m
    obstacles = sector_obstacles(
        simple, (n0 - m, n1 + m, e0 - m, e1 + m), opts.obstacle_half_width_m, opts.length_padding_m
    )
    grid = IllegalGrid(obstacles, simple, resolution=planner.GRID_MAX_RESOLUTION_M)
    shortest = grid.res * path_cost(
        least_cost_path(~grid.illegal, grid.nearest_legal(*start[:2]), grid.nearest_legal(*goal[:2]))
    )
    assert shortest < 2700.0
    assert planner.path_length(waypoints) <= shortest + 20.0  # reduced waypoints cut the grid's corners


def test_start_and_goal_in_separate_water_are_refused_before_any_search(params, harbour):
    # a closed basin in the south-west (water piece 1 of the bundled map) and the main harbour
    start = np.array([-1172.6, -969.8, 0, 0, 0, 0.0])
    goal = np.array([983.7, 199.7, 0, 0, 0, 0.0])
    with pytest.raises(InputError, match="separate water"):
        plan(params, harbour, start, goal, PlanOptions(docking=False))


@pytest.mark.parametrize("name", ["s1", "s2", "s3"])
def test_the_drift_guess_reaches_the_thesis_energy_in_fewer_iterations(
    params, harbour, scenarios, plans, name
):
    sc = scenarios[name]
    drift = plans[name]  # the default guess
    thesis = plan(
        params,
        harbour,
        sc.start,
        sc.goal,
        PlanOptions(max_time_s=sc.max_time_s, docking=sc.docking, guess="thesis"),
    )
    assert drift.ok and thesis.ok
    assert drift.energy <= 1.01 * thesis.energy
    assert drift.iterations < thesis.iterations, (drift.iterations, thesis.iterations)


def test_the_drift_guess_crabs_on_the_side_that_turns_least(params):
    from planner_service.warm_start import cruise_drift_angle, drift_guess

    beta = cruise_drift_angle(params, 0.5)
    assert math.radians(15) < beta < math.radians(40)  # the optimum the converged plans show (~25 deg)
    path = np.array([[0.0, 0.0], [0.0, 200.0]])  # due east
    for heading0, expect in ((math.radians(90 + 30), 1.0), (math.radians(90 - 30), -1.0)):
        x, u = drift_guess(params, path, np.array([0, 0, heading0, 0, 0, 0.0]), heading0, 200, 2.0)
        mid = x[2, 100] - math.pi / 2
        assert mid == pytest.approx(expect * beta, abs=math.radians(2))
        assert x[4, 100] * expect < 0  # sway away from the heading's side: the hull crabs
        assert u.shape == (2 * params.n_thrusters, 200)


def test_a_goal_far_outside_the_map_exits_2_naming_the_limit(run_cli):
    code, out, err = run_cli(
        "plan",
        "--map",
        str(DEFAULT_MAP),
        "--start=-452,-334,48.5",
        "--goal=1000000,0,0",
        "-o",
        "/tmp/never-written.traj.json",
    )
    assert code == 2
    assert "outside map trondheim's extent" in err and "at most 500 m" in err
    assert len(err.strip().splitlines()) == 1


def _map_with(poly_vertices: np.ndarray) -> HarbourMap:
    a = 10.0
    corners = [
        make_polygon(pid, "land", [[n - a, e - a], [n - a, e + a], [n + a, e + a], [n + a, e - a]], "t")
        for pid, n, e in (("sw", -400, -400), ("ne", 400, 400))
    ]
    return HarbourMap(
        "test",
        "piren",
        (63.4389029083, 10.39908278),
        (make_polygon("big", "land", poly_vertices, "t"), *corners),
    )


def _star(n: int, radius: float, spikes: float) -> np.ndarray:
    """An island of n vertices; `spikes` [m] > 0 alternates the radius (a gear no tolerance removes)."""
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = radius + spikes * (-1.0) ** np.arange(n)
    return np.c_[60.0 + r * np.cos(ang), r * np.sin(ang)]


@pytest.mark.slow
def test_a_smooth_100k_vertex_polygon_is_simplified_and_planned_around(params):
    harbour = _map_with(_star(100_000, 20.0, 0.0))  # a circle island beside the route
    r = plan(
        params,
        harbour,
        np.array([0, -80, 0, 0, 0, 0.0]),
        np.array([0, 80, 0, 0, 0, 0.0]),
        PlanOptions(docking=False),
    )
    note = next(n for n in r.notes if "simplified" in n)
    assert int(note.split(": ")[1].split()[0]) > 99_000  # edges removed
    assert r.ok and r.verification.safe, r.reason


@pytest.mark.slow
def test_a_rough_100k_vertex_polygon_is_refused_within_2_gb(tmp_path):
    harbour = _map_with(_star(100_000, 20.0, 5.0))  # 5 m spikes: simplification keeps every edge
    from planner_service.maps import save_map

    path = tmp_path / "rough.json"
    save_map(harbour, path)
    script = (
        "import sys\n"
        "from dock.cli import main\n"
        f"code = main(['plan', '--map', {str(path)!r}, '--start=0,-80,0', '--goal=0,80,0', '--no-dock',"
        f" '-o', {str(tmp_path / 'x.traj.json')!r}])\n"
        # VmHWM [KiB], the process's own peak (ru_maxrss would keep the forked pytest process's)
        "print(next(l.split()[1] for l in open('/proc/self/status') if l.startswith('VmHWM')))\n"
        "sys.exit(code)\n"
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 2, proc.stderr
    assert "budget of 20,000" in proc.stderr and "simplification at 0.2 m" in proc.stderr
    assert int(proc.stdout.split()[-1]) < 2 * 1024 * 1024  # peak RSS [KiB] under 2 GB
    assert not (tmp_path / "x.traj.json").exists()


def test_the_time_limit_stops_a_request_that_is_still_building_its_nlp(
    params, harbour, scenarios, monkeypatch
):
    sc = scenarios["s1"]
    real = planner.time.perf_counter
    jump = {"s": 0.0}

    class Clock:  # the clock leaps past the limit once A* is done: the NLP build is next
        @staticmethod
        def perf_counter():
            return real() + jump["s"]

    monkeypatch.setattr(planner, "time", Clock)
    stages = []

    def progress(stage, info):
        stages.append(stage)
        if stage == "astar":
            jump["s"] = 1e6

    with pytest.raises(PlanTimeLimit, match="NLP build"):
        plan(
            params,
            harbour,
            sc.start,
            sc.goal,
            PlanOptions(max_time_s=sc.max_time_s),
            hooks=Hooks(progress=progress),
        )
    assert stages == ["astar"]  # never solved
    assert issubclass(PlanTimeLimit, PlanCancelled)


def test_plan_json_reports_iterations_summed_over_rounds(run_cli, tmp_path):
    out = tmp_path / "s1.traj.json"
    code, stdout, err = run_cli("plan", "--scenario", "scenarios/s1.toml", "-o", str(out), "--json")
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["rounds"] >= 1 and summary["iterations"] >= summary["rounds"]
    traj = json.loads(out.read_text())
    assert traj["solver"]["iterations"] == summary["iterations"]


@pytest.mark.slow
def test_after_the_warm_up_a_plan_compiles_nothing(params, harbour, scenarios, tmp_path, monkeypatch):
    """What a service worker runs before it reports ready (planner.warm_up) covers what a calm
    plan evaluates, short and long (h > 2.5 s, one RK4 substep in calm water): neither compiles
    anything more, so no request pays a compile or meets its deadline in the compiler. An earlier
    use in the process with another cache folder must not leave the new folder without a library."""
    from planner_service.verify import interval_integrator

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "earlier"))
    interval_integrator(params, 1)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    planner.warm_up(params)
    libraries = sorted(tmp_path.glob("ferry-dock/*.so"))
    if not libraries:
        pytest.skip("no C compiler here")
    sc = scenarios["s3"]  # a berth: the hull constraints too
    assert plan(
        params, harbour, sc.start, sc.goal, PlanOptions(max_time_s=sc.max_time_s, docking=sc.docking)
    ).ok
    isles = tuple(
        make_polygon(name, "land", [[n, e], [n, e + 20], [n + 20, e + 20], [n + 20, e]], "test")
        for name, n, e in (("sw", -300.0, -300.0), ("ne", 300.0, 900.0))
    )
    sea = HarbourMap("sea", "piren", harbour.origin, isles)
    far = np.array([0.0, 600.0, 1.2, 0, 0, 0])
    long_trip = plan(params, sea, np.array([0, 0, 0.3, 0, 0, 0.0]), far, PlanOptions(docking=False))
    assert long_trip.ok and long_trip.t[1] > 2.5  # a long step, one RK4 step: re-integrates within 5 cm
    assert long_trip.verification.max_dynamics_error_m < 0.05
    assert sorted(tmp_path.glob("ferry-dock/*.so")) == libraries


def test_a_prefaulted_heap_serves_a_long_trips_memory_without_page_faults():
    """What a service worker does before it reports ready (keep_freed_memory, prefault_heap): later
    allocations of a long trip's size reuse touched pages instead of faulting them in from the
    kernel. Counted in fresh processes (the settings are process-wide), with and without the
    prefault, not timed."""
    probe = """
import resource, sys, numpy as np
from planner_service.planner import keep_freed_memory, prefault_heap
keep_freed_memory()
if sys.argv[1] == "prefault":
    prefault_heap()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
blocks = [np.ones(1 << 20) for _ in range(16)]  # 128 MiB in blocks of 8 MiB
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""

    def faults(mode: str) -> int:
        run = subprocess.run([sys.executable, "-c", probe, mode], capture_output=True, text=True, check=True)
        return int(run.stdout)

    cold, warm = faults("none"), faults("prefault")
    assert cold > 0 and warm * 4 < cold  # the counts depend on the kernel's page sizes (here 8 196 -> 0)
