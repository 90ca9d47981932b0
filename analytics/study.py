"""`dock study`: the thesis's simulation study (§5.3-5.4, Tables 5.10-5.12) on the bundled harbour.

Every run of the matrix is planned (OCP-TP, TRF, A-PP) or flown by the docking MPC, simulated in
closed loop, written as an MCAP log, ingested and analysed like a sea-trial log; the report puts the
metrics beside the thesis's numbers, gives each method's ratio to OCP-TP, draws the figures and
states, per scenario, whether OCP-TP used the least energy and by how much.
"""

from __future__ import annotations

import json
import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

METHOD_NAMES = {"ocp": "OCP-TP", "trf": "TRF", "app": "A-PP", "mpc": "MPC"}
THESIS = {  # DESIGN §8: thesis Tables 5.10-5.12 (simulation end values)
    ("s1", "ocp"): (0.56, 9.5), ("s1", "trf"): (0.68, 6.6), ("s1", "app"): (1.16, 13.7), ("s1", "mpc"): (1.07, 11.4),
    ("s2", "ocp"): (1.2, 21.4), ("s2", "app"): (2.6, 33.2),
    ("s3", "ocp"): (1.45, 27.3), ("s3", "app"): (2.30, 30.7),
}  # fmt: skip
S3_WIND = "6@315"  # S3 in wind: 6 m/s mean from the north-west, with gusts
MATRIX = [("s1", "ocp", None), ("s1", "trf", None), ("s1", "app", None), ("s1", "mpc", None),
          ("s2", "ocp", None), ("s2", "app", None),
          ("s3", "ocp", None), ("s3", "app", None), ("s3", "ocp", S3_WIND)]  # fmt: skip


@dataclass(frozen=True)
class Run:
    scenario: str
    method: str
    wind: str | None

    @property
    def key(self) -> str:
        return f"{self.scenario}-{self.method}" + ("-wind" if self.wind else "")

    @property
    def label(self) -> str:
        return METHOD_NAMES[self.method] + (" (wind)" if self.wind else "")


def parse_only(text: str | None) -> list[Run]:
    from sim.errors import InputError

    runs = [Run(*m) for m in MATRIX]
    if not text:
        return runs
    wanted = set()
    for part in text.split(","):
        bits = part.strip().split(":")
        if len(bits) not in (2, 3) or bits[1] not in METHOD_NAMES:
            raise InputError(
                f"--only {part!r}: expected SCENARIO:METHOD[:wind], method one of {', '.join(METHOD_NAMES)}"
            )
        wanted.add((bits[0], bits[1], len(bits) == 3))
    chosen = [r for r in runs if (r.scenario, r.method, r.wind is not None) in wanted]
    if len(chosen) != len(wanted):
        raise InputError(
            f"--only {text!r}: not every run is in the thesis matrix (e.g. TRF and MPC only run S1)"
        )
    return chosen


def fly(run: Run, out_dir: str, seed: int = 0, log_hz: float = 10.0) -> dict:
    """Plan (or MPC) and simulate one run; write its trajectory file and MCAP log. In a worker process."""
    from planner_service import SCENARIOS_DIR
    from planner_service.maps import sha256_file
    from planner_service.planner import PlanOptions, plan_trajectory
    from planner_service.scenarios import load_checked
    from planner_service.trajectory import write_trajectory
    from sim.environment import WindConfig, parse_wind
    from sim.logwriter import write_mcap
    from sim.loop import SimConfig, simulate
    from sim.vessel import load_vessel

    out = Path(out_dir)
    params = load_vessel()
    scenario_path = SCENARIOS_DIR / f"{run.scenario}.toml"
    sc, harbour, _ = load_checked(scenario_path)
    cfg = SimConfig(seed=seed, wind=parse_wind(run.wind) if run.wind else WindConfig(), log_hz=log_hz)
    record = {"tool": "dock study", "scenario": run.scenario, "method": run.method, "wind": run.wind or "",
              "seed": str(seed), "frame": harbour.frame, "map_sha256": harbour.sha256,
              "scenario_sha256": sha256_file(scenario_path)}  # fmt: skip
    log_path = out / f"{run.key}.mcap"
    info = {"run": run.__dict__, "log": str(log_path)}
    if run.method == "mpc":
        from planner_service.mpc import run_mpc

        log, report = run_mpc(params, harbour, sc.start, sc.goal, sc.max_time_s, cfg)
        info["plan"] = {"replans": report["replans"], "statuses": report["statuses"]}
    else:
        options = PlanOptions(method=run.method, max_time_s=sc.max_time_s, docking=sc.docking)
        traj, result = plan_trajectory(params, harbour, sc.start, sc.goal, options, scenario=run.scenario)
        if not result.ok:
            return {**info, "error": f"plan failed: {result.reason}"}
        traj_path = out / f"{run.key}.traj.json"
        write_trajectory(traj, traj_path)
        info["plan"] = result.summary()
        info["trajectory"] = str(traj_path)
        log = simulate(params, result.t, result.x, cfg)
    write_mcap(log_path, log, {"dock": record}, mode=f"{run.method}")
    info["sim"] = log.summary(np.array([t.max_rpm for t in params.thrusters]))
    return info


def run_study(out_dir: Path, runs: list[Run], jobs: int, progress=None) -> list[dict]:
    """Fly every run (in parallel), then ingest and analyse the logs; returns one record per run."""
    from analytics.analyze import analyze_run, store_metrics
    from analytics.ingest import connect, ingest
    from analytics.topicmap import load_topic_map
    from planner_service import DEFAULT_MAP
    from planner_service.maps import load_map
    from sim.vessel import load_vessel

    out_dir.mkdir(parents=True, exist_ok=True)
    flown: dict[str, dict] = {}
    with ProcessPoolExecutor(max_workers=max(jobs, 1), mp_context=mp.get_context("spawn")) as pool:
        futures = {pool.submit(fly, r, str(out_dir)): r for r in runs}
        for fut in as_completed(futures):
            r = futures[fut]
            flown[r.key] = fut.result()
            if progress:
                progress(r)
    params, harbour, tmap = load_vessel(), load_map(DEFAULT_MAP), load_topic_map()
    con = connect(out_dir / "study.duckdb")
    records = []
    try:
        for r in runs:
            info = flown[r.key]
            rec = {"scenario": r.scenario, "method": r.method, "wind": r.wind, "key": r.key}
            if "error" in info:
                rec.update(error=info["error"], metrics={})
                records.append(rec)
                continue
            res = ingest(con, info["log"], labels={"scenario": r.scenario, "method": r.label})
            a = analyze_run(con, res.run_id, tmap, params, harbour)
            store_metrics(con, a)
            rec.update(metrics=a.to_json()["metrics"], unavailable=a.to_json()["unavailable"], plan=info.get("plan"),
                       sim=info["sim"], log=info["log"], run_id=res.run_id, analysis=a)  # fmt: skip
            records.append(rec)
    finally:
        con.close()
    return records


def _fmt(v, digits=2) -> str:
    return "–" if v is None else f"{v:.{digits}f}"


def write_report(out_dir: Path, records: list[dict]) -> Path:
    """report.md with the tables, the thesis's numbers, the ratios, the findings and the figures."""
    import datetime as dt
    from importlib import metadata

    import sim
    from planner_service import DEFAULT_MAP
    from planner_service.maps import sha256_file

    versions = ", ".join(
        f"{lib} {metadata.version(lib)}" for lib in ("casadi", "numpy", "rosbags", "mcap", "duckdb")
    )
    lines = ["# Simulation study: the OCP-TP against TRF, A-PP and the docking MPC", "",
             f"Made by `dock study` (ferry-dock {sim.__version__}) on {dt.datetime.now(dt.UTC):%Y-%m-%d %H:%M} UTC; "
             f"map sha256 {sha256_file(DEFAULT_MAP)[:16]}…, seed 0, {versions}. Logs, trajectory files and the "
             "DuckDB database are written beside this file (not committed).", "",
             "Thesis §5.3-5.4 on the bundled Trondheim harbour (scenarios in `scenarios/`). Every run was planned,",
             "simulated in closed loop (DP with feed-forward, NSCA, thruster dynamics, sensor faults) and analysed",
             "from its MCAP log like a sea trial. E_mech = ∫Σ(|n_i|/n_max)³ dt; the thesis's E_mech is in its own",
             "units, so compare ratios, not absolute values (DESIGN §8).", ""]  # fmt: skip
    for sc in sorted({r["scenario"] for r in records}):
        rows = [r for r in records if r["scenario"] == sc]
        base = next((r for r in rows if r["method"] == "ocp" and not r["wind"] and r.get("metrics")), None)
        lines += [f"## Scenario {sc[1:]}", ""]
        lines += ["| method | E_mech | ratio to OCP-TP | thesis E_mech (ratio) | IAE | thesis IAE | E_elec [kJ] | IAEW | C | AWT | DNO min [m] | clearance min [m] |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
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
                f"| {label} | {_fmt(m['E_mech'])} | {_fmt(ratio)} | {thesis_e} | {_fmt(m['IAE'], 1)} | "
                f"{th[1] if th else '–'} | {_fmt(m['E_elec_kJ'])} | {_fmt(m['IAEW'], 1)} | {_fmt(m['C'])} | "
                f"{_fmt(m['AWT'], 1)} | {_fmt(m['DNO_min_m'])} | {_fmt(m['clearance_min_m'])} |"
            )
        lines += ["", _finding(sc, rows)]
        for r in rows:
            m = r.get("metrics") or {}
            if m.get("clearance_min_m") is not None and m["clearance_min_m"] <= 0.0:
                label = METHOD_NAMES[r["method"]] + (" in wind" if r["wind"] else "")
                lines.append(f"\n**Contact**: in closed loop the hull of {label} touched land (clearance 0): the plan "
                             f"was verified clear, the tracking errors of the DP at the berth were not.")  # fmt: skip
        lines.append("")
        figs = write_figures(out_dir, sc, rows)
        lines += [f"![{f.stem}]({f.name})" for f in figs] + [""]
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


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
        text = (f"**Finding**: the thesis's result holds here: OCP-TP used the least mechanical energy of the automatic "
                f"methods, {100 * (1 - e0 / e1):.0f} % less than the next best ({METHOD_NAMES[best['method']]}, "
                f"{e1:.2f} against {e0:.2f})")  # fmt: skip
        if el0 is not None and el1 is not None:
            text += f"; electrical energy {el0:.1f} kJ against {el1:.1f} kJ"
        return text + "."
    return (f"**Finding**: the thesis's result does not hold here: {METHOD_NAMES[best['method']]} used "
            f"{100 * (1 - e1 / e0):.0f} % less mechanical energy than OCP-TP ({e1:.2f} against {e0:.2f}). Runs "
            f"lasted {', '.join(f'{METHOD_NAMES[k]} {v:.0f} s' for k, v in dur.items())}; the OCP-TP minimises its "
            f"model's energy for a fixed duration, so a method that takes longer, or a closed loop whose DP "
            f"corrections cost more than planned, can come out lower.")  # fmt: skip


def write_figures(out_dir: Path, sc: str, rows: list[dict]) -> list[Path]:
    import matplotlib.pyplot as plt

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
        ax.plot(s["east"], s["north"], color=colours[r["method"]], ls="--" if r["wind"] else "-",
                label=METHOD_NAMES[r["method"]] + (" wind" if r["wind"] else ""))  # fmt: skip
    ax.legend(fontsize=8)
    ax.set_title(f"Scenario {sc[1:]}: trajectories")
    figs.append(out_dir / f"{sc}_trajectories.png")
    save_figure(fig, figs[-1])
    panels = [("north", "north [m]", 1), ("east", "east [m]", 1), ("heading", "heading [deg]", 180 / np.pi),
              ("E_mech", "E_mech", 1), ("DNO_m", "DNO [m]", 1), ("IAE", "IAE", 1)]  # fmt: skip
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 13), sharex=True)
    for ax, (key, label, scale) in zip(axes, panels):
        for r in ok:
            s = r["analysis"].series
            if key in s:
                ax.plot(r["analysis"].t, s[key] * scale, color=colours[r["method"]], ls="--" if r["wind"] else "-",
                        label=METHOD_NAMES[r["method"]] + (" wind" if r["wind"] else ""))  # fmt: skip
        ax.set_ylabel(label)
        ax.grid(True, lw=0.3)
    axes[0].legend(fontsize=8, ncol=4)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(f"Scenario {sc[1:]}: pose, accumulated energy, DNO and IAE")
    figs.append(out_dir / f"{sc}_series.png")
    save_figure(fig, figs[-1])
    return figs


def records_json(records: list[dict]) -> str:
    return json.dumps({"runs": [{k: r.get(k) for k in ("scenario", "method", "wind", "metrics", "unavailable", "error")}
                                for r in records]})  # fmt: skip
