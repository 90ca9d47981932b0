"""`dock study`: the thesis's simulation study (§5.3-5.4, Tables 5.10-5.12) on the bundled harbour.

Every run of the matrix is planned (OCP-TP, TRF, A-PP) or flown by the docking MPC, simulated in
closed loop, written as an MCAP log, ingested and analysed like a sea-trial log; the report puts the
metrics beside the thesis's numbers, gives each method's ratio to OCP-TP, draws the figures and
states, per scenario, whether OCP-TP used the least energy and by how much.

Beside the thesis matrix (flown with the thesis's feed-forward (3.30), for its tables) the study
flies every calm run again with the full feed-forward, and a wind block: S1 and S3 in 6 and 10 m/s
from 315° with a calm plan + thesis FF, a calm plan + full FF, a forecast-aware plan + full FF, the
same re-planned every 10 s, and a forecast-aware plan + anemometer FF; a crossing block
(dock.crossing_study) and a traffic block (dock.traffic_study: the three traffic scenarios on the
blind plan, the plan around the predicted traffic and that plan re-planned every second). Every
run is checked for contact with the land (sim.contact) and gets the berthing metrics.

It lives in the top-level app: it plans (planner_service), flies (sim, dock.closed_loop) and analyses
(analytics), which only the app may all import (docs/design.md §2).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import typer

from analytics.tables import console as wide_console
from analytics.tables import format_metric
from analytics.window import Window
from planner_service import METHOD_NAMES
from sim.errors import InputError
from sim.jsonout import dumps

THESIS = {  # docs/design.md §8: thesis Tables 5.10-5.12 (simulation end values)
    ("s1", "ocp"): (0.56, 9.5),
    ("s1", "trf"): (0.68, 6.6),
    ("s1", "app"): (1.16, 13.7),
    ("s1", "mpc"): (1.07, 11.4),
    ("s2", "ocp"): (1.2, 21.4),
    ("s2", "app"): (2.6, 33.2),
    ("s3", "ocp"): (1.45, 27.3),
    ("s3", "app"): (2.30, 30.7),
}
S3_WIND = "6@315"  # S3 in wind: 6 m/s mean from the north-west, with gusts
REPLAN_S = 10.0


IAE_WINDOW = Window(start=0.0, end_at_arrival=True)  # the same rule for every method and scenario
THESIS_MATRIX = [
    ("s1", "ocp", None),
    ("s1", "trf", None),
    ("s1", "app", None),
    ("s1", "mpc", None),
    ("s2", "ocp", None),
    ("s2", "app", None),
    ("s3", "ocp", None),
    ("s3", "app", None),
    ("s3", "ocp", S3_WIND),
]
WIND_BLOCK_VARIANTS = (  # (feed-forward, forecast-aware plan, re-plan period)
    ("thesis", False, None),
    ("full", False, None),
    ("full", True, None),
    ("full", True, REPLAN_S),
    ("anemometer", True, None),
)


@dataclass(frozen=True)
class Run:
    scenario: str
    method: str
    wind: str | None
    feedforward: str = "thesis"
    forecast: bool = False  # plan for the run's wind
    replan_s: float | None = None
    route: str = ""  # a crossing's "FROM:TO" berths (the crossing block, dock.crossing_study)
    traffic: str = ""  # the traffic block's plan, blind or planned (dock.traffic_study)

    @property
    def block(self) -> str:
        """thesis (the thesis's tables), full (the same with the full feed-forward), wind, crossing or traffic."""
        if self.route:
            return "crossing"
        if self.traffic:
            return "traffic"
        if self.wind and (self.scenario, self.wind, self.feedforward, self.forecast, self.replan_s) != (
            "s3",
            S3_WIND,
            "thesis",
            False,
            None,
        ):
            return "wind"
        return "thesis" if self.feedforward == "thesis" else "full"

    @property
    def key(self) -> str:
        if self.block == "traffic":
            return f"traffic-{self.scenario}-{self.traffic}" + (
                f"-replan{self.replan_s:g}" if self.replan_s else ""
            )
        if self.block == "crossing":
            return (
                "crossing-"
                + self.route.replace(":", "-")
                + (f"-w{self.wind.split('@')[0]}" if self.wind else "")
            )
        if self.block == "thesis":
            return f"{self.scenario}-{self.method}" + ("-wind" if self.wind else "")
        if self.block == "full":
            return f"{self.scenario}-{self.method}-full"
        speed = self.wind.split("@")[0]
        return (
            f"{self.scenario}-{self.method}-w{speed}-{'forecast' if self.forecast else 'calm'}-{self.feedforward}"
            + (f"-replan{self.replan_s:g}" if self.replan_s else "")
        )

    @property
    def label(self) -> str:
        if self.block == "traffic":
            return f"{self.traffic} plan" + (f" + re-plan {self.replan_s:g} s" if self.replan_s else "")
        if self.block == "crossing":
            return "crossing " + self.route.replace(":", " -> ") + (f" in {self.wind}" if self.wind else "")
        if self.block == "wind":
            return f"{'forecast' if self.forecast else 'calm'} plan + {self.feedforward} FF" + (
                f" + re-plan {self.replan_s:g} s" if self.replan_s else ""
            )
        return (
            METHOD_NAMES[self.method]
            + (" (wind)" if self.wind else "")
            + (" full FF" if self.block == "full" else "")
        )


def full_matrix() -> list[Run]:
    runs = [Run(*m) for m in THESIS_MATRIX]
    runs += [Run(sc, m, None, "full") for sc, m, w in THESIS_MATRIX if w is None]
    for sc in ("s1", "s3"):
        for speed in (6, 10):
            for ff, forecast, replan in WIND_BLOCK_VARIANTS:
                run = Run(sc, "ocp", f"{speed}@315", ff, forecast, replan)
                if run.key != "s3-ocp-wind" and run not in runs:
                    runs.append(run)
    from dock.crossing_study import CROSSING_ROUTES, CROSSING_WINDS

    for route in CROSSING_ROUTES:
        runs += [Run(route, "ocp", wind, "full", wind is not None, None, route) for wind in CROSSING_WINDS]
    from dock.traffic_study import TRAFFIC_SCENARIOS, TRAFFIC_VARIANTS

    for sc in TRAFFIC_SCENARIOS:
        runs += [Run(sc, "ocp", None, "full", False, replan, "", plan) for plan, replan in TRAFFIC_VARIANTS]
    return runs


MATRIX = full_matrix()


def parse_only(text: str | None) -> list[Run]:
    from sim.errors import InputError

    runs = list(MATRIX)
    if not text:
        return runs
    chosen = []
    for part in (p.strip() for p in text.split(",")):
        by_key = [r for r in runs if r.key == part]
        bits = part.split(":")
        if by_key:
            chosen += by_key
            continue
        if len(bits) not in (2, 3) or bits[1] not in METHOD_NAMES or (len(bits) == 3 and bits[2] != "wind"):
            raise InputError(
                f"--only {part!r}: expected SCENARIO:METHOD[:wind] (method one of "
                f"{', '.join(METHOD_NAMES)}) or a run key such as s3-ocp-w6-forecast-full"
            )
        match = [
            r
            for r in runs
            if r.block == "thesis"
            and (r.scenario, r.method, r.wind is not None) == (bits[0], bits[1], len(bits) == 3)
        ]
        if not match:
            raise InputError(
                f"--only {part!r}: not every run is in the thesis matrix (e.g. TRF and MPC only run S1)"
            )
        chosen += match
    return list(dict.fromkeys(chosen))


def fly(run: Run, out_dir: str, seed: int = 0, log_hz: float = 10.0, vessel_file: str | None = None) -> dict:
    """Plan (or MPC) and simulate one run with contact checks; write its trajectory file and MCAP log.
    In a worker process; `vessel_file` (default: the bundled vessel) is planned for and flown."""
    import dataclasses

    import numpy as np

    from dock.pipeline import (
        Flight,
        FlightOptions,
        departure_ns,
        fly,
        fly_mpc,
        log_record,
        plan_scenario,
        vessel_record,
        write_log,
    )
    from planner_service import SCENARIOS_DIR
    from planner_service.trajectory import write_trajectory
    from sim.environment import Forecast, WindConfig, parse_forecast, parse_wind
    from sim.loop import SimConfig
    from sim.vessel import load_vessel

    out = Path(out_dir)
    params = load_vessel(vessel_file)
    if run.block == "crossing":
        from dock.crossing_study import fly_crossing

        return fly_crossing(run, out, seed, log_hz, params)
    if run.block == "traffic":
        from dock.traffic_study import fly_traffic

        return fly_traffic(run, out, seed, log_hz, params)
    scenario_path = SCENARIOS_DIR / f"{run.scenario}.toml"
    forecast = parse_forecast(run.wind, None) if run.forecast else Forecast()
    cfg = SimConfig(
        seed=seed,
        wind=parse_wind(run.wind) if run.wind else WindConfig(),
        log_hz=log_hz,
        feedforward=run.feedforward,
        forecast=forecast,
    )
    info = {"run": run.__dict__, "log": str(out / f"{run.key}.mcap")}
    if run.method == "mpc":
        flight, record = fly_mpc(scenario_path, cfg, vessel=params)
        info["plan"] = {"replans": flight.report["replans"], "statuses": flight.report["statuses"]}
    else:
        planned = plan_scenario(scenario_path, run.method, forecast, vessel=params)
        result = planned.result
        if not result.ok:
            return {**info, "error": f"plan failed: {result.reason}"}
        write_trajectory(planned.trajectory, out / f"{run.key}.traj.json")
        info.update(plan=result.summary(), trajectory=str(out / f"{run.key}.traj.json"))
        cfg = dataclasses.replace(cfg, start_time_ns=departure_ns(planned.trajectory, cfg.start_time_ns))
        log = fly(
            params,
            planned.harbour,
            result.t,
            result.x,
            result.u,
            cfg,
            flight=FlightOptions(replan_every=run.replan_s),
            options=planned.options,
        )
        flight = Flight(log, run.key)
        record = log_record(
            "dock study",
            cfg,
            run.scenario,
            run.method,
            {
                "frame": planned.harbour.frame,
                "map_sha256": planned.harbour.sha256,
                "scenario_sha256": planned.trajectory.provenance.scenario_sha256,
                **vessel_record(params),
            },
        )
    record.update(tool="dock study", replan_every_s=str(run.replan_s or ""))
    write_log(flight, Path(info["log"]), record, mode=run.method)
    info["sim"] = flight.log.summary(np.array([t.max_rpm for t in params.thrusters]))
    return info


def run_study(
    out_dir: Path, runs: list[Run], jobs: int, progress=None, vessel_file: str | None = None
) -> list[dict]:
    """Fly every run (in parallel), then ingest and analyse the logs; returns one record per run."""
    from analytics.pipeline import AnalyzeOptions, analyze_log
    from planner_service import DEFAULT_MAP
    from planner_service.maps import load_map

    out_dir.mkdir(parents=True, exist_ok=True)
    flown: dict[str, dict] = {}
    import multiprocessing as mp  # here: the CLI imports this module at every start-up
    from concurrent.futures import ProcessPoolExecutor, as_completed

    with ProcessPoolExecutor(max_workers=max(jobs, 1), mp_context=mp.get_context("spawn")) as pool:
        futures = {pool.submit(fly, r, str(out_dir), vessel_file=vessel_file): r for r in runs}
        for fut in as_completed(futures):
            r = futures[fut]
            flown[r.key] = fut.result()
            if progress:
                progress(r)
    harbour = load_map(DEFAULT_MAP)
    records = []
    for r in runs:
        info = flown[r.key]
        rec = {
            "scenario": r.scenario,
            "method": r.method,
            "wind": r.wind,
            "key": r.key,
            "block": r.block,
            "label": r.label,
            "feedforward": r.feedforward,
            "forecast": r.forecast,
            "replan_s": r.replan_s,
            "traffic": r.traffic,
        }
        if "error" in info:
            rec.update(error=info["error"], metrics={})
            records.append(rec)
            continue
        options = AnalyzeOptions(harbour=harbour, scenario=r.scenario, method=r.label, window=IAE_WINDOW)
        result = analyze_log(Path(info["log"]), out_dir / "study.duckdb", options)
        a = result.analysis
        doc = a.to_json()
        rec.update(
            window=a.window,
            metrics=doc["metrics"],
            unavailable=doc["unavailable"],
            plan=info.get("plan"),
            sim=info["sim"],
            log=info["log"],
            run_id=result.ingest.run_id,
            analysis=a,
        )
        records.append(rec)
    return records


def write_report(out_dir: Path, records: list[dict]) -> Path:
    """report.md with the tables, the thesis's numbers, the ratios, the findings and the figures."""
    import datetime as dt

    import sim
    from planner_service import DEFAULT_MAP
    from sim.provenance import library_versions, sha256_file

    versions = ", ".join(f"{lib} {v}" for lib, v in library_versions().items())
    lines = [
        "# Simulation study: the OCP-TP against TRF, A-PP and the docking MPC",
        "",
        f"Made by `dock study` (ferry-dock {sim.__version__}) on {dt.datetime.now(dt.UTC):%Y-%m-%d %H:%M} UTC; "
        f"map sha256 {sha256_file(DEFAULT_MAP)[:16]}…, seed 0, {versions}. Logs, trajectory files and the "
        "DuckDB database are written beside this file (not committed).",
        "",
        "Thesis §5.3-5.4 on the bundled Trondheim harbour (scenarios in `scenarios/`). Every run was planned,",
        "simulated in closed loop (DP with feed-forward, NSCA, thruster dynamics, sensor faults) and analysed",
        "from its MCAP log like a sea trial. E_mech = ∫Σ(|n_i|/n_max)³ dt; the thesis's E_mech is in its own",
        "units, so compare ratios, not absolute values (docs/design.md §8).",
        f"IAE window, the same for every run: {IAE_WINDOW.describe()} (`analyze --window 0:arrival`);",
        "the other metrics cover the whole run (plan + 30 s).",
        "",
    ]
    thesis_rows = [r for r in records if r.get("block", "thesis") == "thesis"]
    for sc in sorted({r["scenario"] for r in thesis_rows}):
        rows = [r for r in thesis_rows if r["scenario"] == sc]
        base = next((r for r in rows if r["method"] == "ocp" and not r["wind"] and r.get("metrics")), None)
        lines += [f"## Scenario {sc[1:]}", ""]
        lines += [
            "| method | E_mech | ratio to OCP-TP | thesis E_mech (ratio) | IAE | thesis IAE | E_elec [kJ] | IAEW | C | AWT | DNO min [m] | clearance min [m] |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in rows:
            label = METHOD_NAMES[r["method"]] + (f" (wind {r['wind']})" if r["wind"] else "")
            if r.get("error"):
                lines.append(f"| {label} | {r['error']} |" + " |" * 10)
                continue
            m = r["metrics"]
            ratio = (
                m["E_mech"] / base["metrics"]["E_mech"]
                if base and m["E_mech"] and base["metrics"]["E_mech"]
                else None
            )
            th = THESIS.get((sc, r["method"])) if not r["wind"] else None
            th_ratio = th[0] / THESIS[(sc, "ocp")][0] if th else None
            thesis_e = f"{th[0]:.2f} ({th_ratio:.2f})" if th else "–"
            lines.append(
                f"| {label} | {format_metric(m['E_mech'])} | {format_metric(ratio)} | {thesis_e} | {format_metric(m['IAE'], 1)} | "
                f"{th[1] if th else '–'} | {format_metric(m['E_elec_kJ'])} | {format_metric(m['IAEW'], 1)} | {format_metric(m['C'])} | "
                f"{format_metric(m['AWT'], 1)} | {format_metric(m['DNO_min_m'])} | {format_metric(m['clearance_min_m'])} |"
            )
        lines += ["", _finding(sc, rows)]
        for r in rows:
            m = r.get("metrics") or {}
            if m.get("clearance_min_m") is not None and m["clearance_min_m"] <= 0.0:
                label = METHOD_NAMES[r["method"]] + (" in wind" if r["wind"] else "")
                lines.append(
                    f"\n**Contact**: in closed loop the hull of {label} touched land (clearance 0): the plan "
                    f"was verified clear, the tracking errors of the DP at the berth were not."
                )
        lines.append("")
        figs = write_figures(out_dir, sc, rows)
        lines += [f"![{f.stem}]({f.name})" for f in figs] + [""]
    from dock.crossing_study import crossing_section
    from dock.traffic_study import traffic_section

    lines += deviations_section(records) + feedforward_section(records) + wind_section(records)
    lines += crossing_section(records) + traffic_section(records)
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def deviations_section(records: list[dict]) -> list[str]:
    """Where the numbers differ from the thesis's, and the measured cause."""
    from planner_service import SCENARIOS_DIR
    from planner_service.methods import TrfOptions
    from planner_service.mpc import MpcOptions, cost_term_magnitudes
    from planner_service.scenarios import load_scenario
    from sim.vessel import load_vessel

    by = {r["key"]: r for r in records if r.get("metrics")}
    lines = ["## Deviations from the thesis and their measured causes", ""]
    ocp = by.get("s1-ocp")
    trf, mpc = by.get("s1-trf"), by.get("s1-mpc")
    if ocp and trf:
        o = TrfOptions()
        lines.append(
            f"- **TRF** (S1 E_mech ratio {_m(trf, 'E_mech') / _m(ocp, 'E_mech'):.2f}, thesis 1.21): the thesis "
            f"gives no filter parameters. Assumed: ω = {o.omega_position:g} rad/s, ζ = {o.zeta:g}, velocity "
            f"and acceleration ({o.max_accel_mps2:g} m/s²) limited inside the filter, published at 10 Hz with "
            "the filter's own velocities, so the reference never asks more than the 0.13 m/s² the thesis saw "
            "at sea (§5.6.5). With ω = 0.2 rad/s and only the velocity clipped the ratio was 2.76."
        )
    if ocp and mpc:
        sc = load_scenario(SCENARIOS_DIR / "s1.toml")
        c = cost_term_magnitudes(load_vessel(), sc.start, sc.goal)
        o = MpcOptions()
        lines.append(
            f"- **MPC** (S1 E_mech ratio {_m(mpc, 'E_mech') / _m(ocp, 'E_mech'):.2f}, thesis 1.91): the cost "
            f"(5.2)-(5.3) as printed, with u in newtons, weighs the inputs at most {c['input_max_per_s']:.3f} "
            f"per second (every force at the {o.max_thrust_n:g} N bound) against a Huber term of "
            f"{c['huber_per_s']:.0f} per second at the start {c['distance_m']:.0f} m away: the input share is "
            f"{100 * c['input_share']:.3f} %, so the plan is in effect minimum-time and rides its bounds. The "
            "thesis's energy ratio does not follow from the printed cost; its bounds are not given. Used "
            f"(assumptions): |u|, |v| ≤ {o.max_speed_mps:g} m/s, |r| ≤ {o.max_yaw_rate_dps:g} °/s, "
            f"|F_i| ≤ {o.max_thrust_n:g} N, the terminal stage weighted by h, no slew limit."
        )
    lines.append(
        "- **IAE**: runs end at different times (plan length + 30 s), and a settle period adds integrator "
        "unwinding to the IAE; the window here ends at arrival (0.5 m, 5°) for every run."
    )
    lines.append(
        "- **Feed-forward**: (3.30) as printed leaves out C(ν_d)ν_d, which the plant has; the block below "
        "shows what putting it in changes."
    )
    return lines + [""]


def _m(r: dict, key: str):
    return (r.get("metrics") or {}).get(key)


def feedforward_section(records: list[dict]) -> list[str]:
    """Calm runs with the thesis's feed-forward (3.30) beside the full one (inverse dynamics with C)."""
    pairs = []
    for r in records:
        if r.get("block") == "full":
            twin = next(
                (
                    t
                    for t in records
                    if t.get("block") == "thesis"
                    and not t["wind"]
                    and (t["scenario"], t["method"]) == (r["scenario"], r["method"])
                ),
                None,
            )
            if twin:
                pairs.append((twin, r))
    if not pairs:
        return []
    lines = [
        "## Feed-forward: thesis (3.30) against full (with C(ν_d)ν_d)",
        "",
        "The same plans flown with the two feed-forwards of `dock simulate --feedforward` (calm water).",
        "",
        "| scenario | method | IAE thesis | IAE full | E_elec thesis [kJ] | E_elec full [kJ] | contacts thesis | contacts full |",
        "|---|---|---|---|---|---|---|---|",
    ]
    better = 0
    for a, b in pairs:
        lines.append(
            f"| {a['scenario']} | {METHOD_NAMES[a['method']]} | {format_metric(_m(a, 'IAE'), 1)} | {format_metric(_m(b, 'IAE'), 1)} | "
            f"{format_metric(_m(a, 'E_elec_kJ'))} | {format_metric(_m(b, 'E_elec_kJ'))} | {format_metric(_m(a, 'contacts'), 0)} | "
            f"{format_metric(_m(b, 'contacts'), 0)} |"
        )
        if _m(a, "IAE") is not None and _m(b, "IAE") is not None and _m(b, "IAE") < _m(a, "IAE"):
            better += 1
    lines += [
        "",
        f"**Finding**: the full feed-forward tracked better (lower IAE) in {better} of {len(pairs)} runs.",
        "",
    ]
    return lines


def wind_section(records: list[dict]) -> list[str]:
    """S1 and S3 in 6 and 10 m/s from 315°: plan and feed-forward variants, contacts first."""
    rows = [r for r in records if r.get("block") == "wind" or r.get("key") == "s3-ocp-wind"]
    if not rows:
        return []
    from analytics.berthing import BERTHING_SPEED_LIMIT_MPS

    lines = [
        "## Wind block: calm and forecast-aware plans, feed-forward and re-planning",
        "",
        "OCP-TP in a gusty wind from 315° (gusts 20 % of the mean, 8 s), seed 0. A contact is any touch of the "
        f"hull with land (fender reaction in the simulator); impacts below {BERTHING_SPEED_LIMIT_MPS:g} m/s are "
        "gentle (PIANC WG33 2002). The anemometer variant feeds forward the measured wind load (1 s lag) "
        "instead of the forecast mean: it goes beyond the design document.",
        "",
        "| scenario | wind [m/s] | variant | contacts | max impact [m/s] | berthing [m/s] | clearance min [m] | E_elec [kJ] | IAE | re-plans ok/kept |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    order = {v: i for i, v in enumerate(WIND_BLOCK_VARIANTS)}
    rows.sort(
        key=lambda r: (
            r["scenario"],
            float(r["wind"].split("@")[0]),
            order.get((r["feedforward"], r["forecast"], r["replan_s"]), 99),
        )
    )
    for r in rows:
        label = f"{'forecast' if r['forecast'] else 'calm'} plan + {r['feedforward']} FF" + (
            f" + re-plan {r['replan_s']:g} s" if r["replan_s"] else ""
        )
        if r.get("error"):
            lines.append(
                f"| {r['scenario']} | {r['wind'].split('@')[0]} | {label} | {r['error']} |" + " |" * 6
            )
            continue
        sim_s = r.get("sim") or {}
        replans = f"{sim_s.get('replans', 0)}/{sim_s.get('replan_failures', 0)}" if r["replan_s"] else "–"
        lines.append(
            f"| {r['scenario']} | {r['wind'].split('@')[0]} | {label} | {format_metric(_m(r, 'contacts'), 0)} | "
            f"{format_metric(_m(r, 'impact_speed_max_mps'))} | {format_metric(_m(r, 'berthing_speed_mps'))} | "
            f"{format_metric(_m(r, 'clearance_min_m'))} | {format_metric(_m(r, 'E_elec_kJ'))} | {format_metric(_m(r, 'IAE'), 1)} | {replans} |"
        )
    lines += ["", _wind_finding(rows), ""]
    return lines


def _wind_finding(rows: list[dict]) -> str:
    done = [r for r in rows if _m(r, "contacts") is not None]
    if not done:
        return "**Finding**: no wind run finished."
    parts = []
    for ff, forecast, replan in WIND_BLOCK_VARIANTS:
        group = [
            r for r in done if (r["feedforward"], r["forecast"], r["replan_s"]) == (ff, forecast, replan)
        ]
        if group:
            touched = sum(_m(r, "contacts") > 0 for r in group)
            worst = max(_m(r, "impact_speed_max_mps") or 0.0 for r in group)
            label = f"{'forecast' if forecast else 'calm'} plan + {ff} FF" + (
                f" + re-plan {replan:g} s" if replan else ""
            )
            parts.append(f"{label}: {touched} of {len(group)} runs touched (max impact {worst:.2f} m/s)")
    return "**Finding** (counted from the table): " + "; ".join(parts) + "."


def _finding(sc: str, rows: list[dict]) -> str:
    calm = [r for r in rows if not r["wind"] and r.get("metrics") and r["metrics"].get("E_mech") is not None]
    ocp = next((r for r in calm if r["method"] == "ocp"), None)
    others = [r for r in calm if r["method"] != "ocp"]
    if ocp is None or not others:
        return "**Finding**: not enough runs in this scenario to compare."
    best = min(others, key=lambda r: r["metrics"]["E_mech"])
    e0, e1 = ocp["metrics"]["E_mech"], best["metrics"]["E_mech"]
    el0, el1 = ocp["metrics"].get("E_elec_kJ"), best["metrics"].get("E_elec_kJ")
    dur = {r["method"]: r["sim"]["duration_s"] for r in calm}
    if e0 <= e1:
        text = (
            f"**Finding**: the thesis's result holds here: OCP-TP used the least mechanical energy of the automatic "
            f"methods, {100 * (1 - e0 / e1):.0f} % less than the next best ({METHOD_NAMES[best['method']]}, "
            f"{e1:.2f} against {e0:.2f})"
        )
        if el0 is not None and el1 is not None:
            text += f"; electrical energy {el0:.1f} kJ against {el1:.1f} kJ"
        return text + "."
    return (
        f"**Finding**: the thesis's result does not hold here: {METHOD_NAMES[best['method']]} used "
        f"{100 * (1 - e1 / e0):.0f} % less mechanical energy than OCP-TP ({e1:.2f} against {e0:.2f}). Runs "
        f"lasted {', '.join(f'{METHOD_NAMES[k]} {v:.0f} s' for k, v in dur.items())}; the OCP-TP minimises its "
        f"model's energy for a fixed duration, so a method that takes longer, or a closed loop whose DP "
        f"corrections cost more than planned, can come out lower."
    )


def write_figures(out_dir: Path, sc: str, rows: list[dict]) -> list[Path]:
    import matplotlib.pyplot as plt
    import numpy as np

    from planner_service import DEFAULT_MAP
    from planner_service.maps import load_map
    from planner_service.plotting import draw_map, new_figure, save_figure

    ok = [r for r in rows if r.get("analysis") is not None and "north" in r["analysis"].series]
    if not ok:
        return []
    colours = {"ocp": "tab:red", "trf": "tab:orange", "app": "tab:blue", "mpc": "tab:purple"}
    figs = []
    fig, ax = new_figure((8, 8))
    pts = np.vstack([np.c_[r["analysis"].series["north"], r["analysis"].series["east"]] for r in ok])
    centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    draw_map(ax, load_map(DEFAULT_MAP), centre, 0.5 * float(np.ptp(pts, axis=0).max()) + 20)
    for r in ok:
        s = r["analysis"].series
        ax.plot(
            s["east"],
            s["north"],
            color=colours[r["method"]],
            ls="--" if r["wind"] else "-",
            label=METHOD_NAMES[r["method"]] + (" wind" if r["wind"] else ""),
        )
    ax.legend(fontsize=8)
    ax.set_title(f"Scenario {sc[1:]}: trajectories")
    figs.append(out_dir / f"{sc}_trajectories.png")
    save_figure(fig, figs[-1])
    panels = [
        ("north", "north [m]", 1),
        ("east", "east [m]", 1),
        ("heading", "heading [deg]", 180 / np.pi),
        ("E_mech", "E_mech", 1),
        ("DNO_m", "DNO [m]", 1),
        ("IAE", "IAE", 1),
    ]
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 13), sharex=True)
    for ax, (key, label, scale) in zip(axes, panels):
        for r in ok:
            s = r["analysis"].series
            if key in s:
                ax.plot(
                    r["analysis"].t,
                    s[key] * scale,
                    color=colours[r["method"]],
                    ls="--" if r["wind"] else "-",
                    label=METHOD_NAMES[r["method"]] + (" wind" if r["wind"] else ""),
                )
        ax.set_ylabel(label)
        ax.grid(True, lw=0.3)
    axes[0].legend(fontsize=8, ncol=4)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(f"Scenario {sc[1:]}: pose, accumulated energy, DNO and IAE")
    figs.append(out_dir / f"{sc}_series.png")
    save_figure(fig, figs[-1])
    return figs


RECORD_KEYS = (
    "key",
    "scenario",
    "method",
    "wind",
    "block",
    "feedforward",
    "forecast",
    "replan_s",
    "traffic",
    "window",
    "metrics",
    "unavailable",
    "error",
)


def records_json(records: list[dict]) -> str:
    out = []
    for r in records:
        rec = {k: r.get(k) for k in RECORD_KEYS}
        sim_summary = r.get("sim") or {}
        rec["sim"] = {
            k: sim_summary.get(k)
            for k in (
                "contacts",
                "max_impact_speed_mps",
                "max_penetration_m",
                "min_clearance_m",
                "replans",
                "replan_failures",
                "replan_time_max_s",
            )
        }
        out.append(rec)
    return dumps({"runs": out})


def study_command(
    out: Path = typer.Option(
        Path("report"), "--out", help="Folder for the logs, the database, report.md and figures."
    ),
    jobs: int = typer.Option(2, "--jobs", help="Runs flown in parallel."),
    only: str = typer.Option(None, "--only", help="A part of the matrix, e.g. s1:ocp,s1:trf or s3:ocp:wind."),
    as_json: bool = typer.Option(False, "--json", help='Print {"runs": [...]} as one JSON object.'),
    vessel: Path = typer.Option(
        None,
        "--vessel",
        help="Vessel TOML or bundled name (milliampere-4az) planned for and flown (default: milliampere).",
    ),
) -> None:
    """Run the thesis's simulation study (S1 OCP-TP/TRF/A-PP/MPC, S2 OCP-TP/A-PP, S3 OCP-TP/A-PP and
    OCP-TP in wind), the same with the full feed-forward, and the wind block (S1, S3 in 6 and 10 m/s).

    Examples:
      dock study --out report --jobs 2
      dock study --only s1:ocp,s1:app --json
      dock study --only s3-ocp-w6-forecast-full,s3-ocp-w6-forecast-anemometer
    """
    from rich.console import Console
    from rich.markup import escape
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
    from rich.table import Table

    from analytics.tables import BERTH_COLUMNS, COLUMNS

    if not 1 <= jobs <= 32:
        raise InputError(f"--jobs {jobs}: must be in 1..32")
    runs = parse_only(only)
    if vessel is not None:
        from sim.vessel import load_vessel

        load_vessel(vessel)  # exit 2 naming the file and key before any run
    console = Console(stderr=True)
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TimeElapsedColumn(),
        console=console,
        disable=not sys.stderr.isatty(),
    ) as bar:
        task = bar.add_task(f"study: {len(runs)} runs", total=len(runs))
        records = run_study(
            out,
            runs,
            jobs,
            progress=lambda r: bar.update(task, advance=1, description=f"flown {r.key}"),
            vessel_file=str(vessel) if vessel else None,
        )
    report = write_report(out, records)
    if as_json:
        typer.echo(records_json(records))
        return
    t = Table(title=f"study ({report})")
    t.add_column("scenario")
    t.add_column("method")
    for _, title in COLUMNS + BERTH_COLUMNS:
        t.add_column(escape(title), justify="right")
    for r in records:
        t.add_row(
            r["scenario"], r["key"], *(format_metric(r["metrics"].get(k)) for k, _ in COLUMNS + BERTH_COLUMNS)
        )
    wide_console().print(t)
    wide_console().print(f"report: {report}")
