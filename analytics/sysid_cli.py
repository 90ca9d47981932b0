"""`dock replay` and `dock identify`: the vessel model held against sea-trial logs, and fitted to them."""

from __future__ import annotations

from pathlib import Path

import typer

from analytics.tables import console as wide_console
from sim.errors import InputError, output_path


def _vessel(path: Path | None, option: str = "--vessel"):
    from sim.vessel import load_vessel

    if path is not None and path.is_dir():
        raise InputError(f"{option} {path}: a folder, not a vessel file")
    return load_vessel(path)  # a file, or a bundled vessel's name


def _check_logs(logs: list[Path], option: str = "LOG") -> None:
    for p in logs:
        if not p.exists():
            raise InputError(f"{option} {p}: no such file or directory")


def _dumps(obj) -> str:
    from sim.jsonout import dumps

    return dumps(obj, indent=2)


def replay_command(
    logs: list[Path] = typer.Argument(..., help="Sea-trial logs (any format analyze reads)."),
    vessel: Path = typer.Option(
        None, "--vessel", help="Vessel TOML or bundled name (milliampere-4az; default: milliampere)."
    ),
    compare: Path = typer.Option(None, "--compare", help="A second vessel file, replayed beside it."),
    input_name: str = typer.Option(
        "auto",
        "--input",
        help="auto (thrusters where logged, else commanded), commanded (the DP's control action, in dp "
        "mode only), thrusters (measured rpm and azimuth) or references (the thrusters' references "
        "through the vessel's actuator dynamics).",
    ),
    horizon: float = typer.Option(10.0, "--horizon", help="Prediction horizon of each window \\[s]."),
    step: float = typer.Option(5.0, "--step", help="A window starts every this many seconds."),
    topic_map: Path = typer.Option(None, "--topic-map", help="Topic-map TOML (as for analyze)."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
    plots: Path = typer.Option(None, "--plots", help="Write predicted-vs-measured figures into this folder."),
    rrd: Path = typer.Option(None, "--rrd", help="Write the same as a Rerun .rrd file."),
) -> None:
    """Replay logs against the vessel model: from the measured state at each window's start, integrate
    the model over the horizon driven by the log's inputs; per DOF the median and p90 of the windows'
    RMSE, beside constant velocity (and --compare).

    Example: dock replay trial.mcap --vessel identified.toml --compare sim/data/milliampere.toml --json
    """

    from analytics.replay import check_replay_options, replay
    from analytics.replay_report import error_table, record_rerun, write_figures
    from analytics.topicmap import load_topic_map

    check_replay_options(input_name, horizon, step)
    plots = output_path(plots, "--plots", "folder") if plots is not None else None
    rrd = output_path(rrd, "--rrd") if rrd is not None else None
    _check_logs(logs)
    params = _vessel(vessel)
    other = _vessel(compare, "--compare") if compare is not None else None
    result = replay(
        logs, params, input_name, horizon, step, compare=other, topic_map=load_topic_map(topic_map)
    )
    figures = write_figures(result, plots) if plots else []
    if rrd:
        record_rerun(result, rrd)
    for note in result.notes:
        typer.echo(f"note: {note}", err=True)
    if as_json:
        typer.echo(_dumps(result.to_json()))
        return
    out = wide_console()
    why = ", ".join(f"{n} for {k}" for k, n in result.skipped_for.items() if n)
    used = ", ".join(sorted(set(result.inputs.values())))
    title = (f"replay of {len(logs)} log(s): {result.windows} windows of {horizon:g} s ({result.skipped} skipped"
             f"{': ' + why if why else ''}), --input {input_name} ({used})")  # fmt: skip
    out.print(error_table(result.errors, title))
    for f in figures:
        out.print(f"figure: {f}")


def identify_command(
    logs: list[Path] = typer.Argument(..., help="Training logs."),
    output: Path = typer.Option(..., "-o", "--output", help="The identified vessel TOML to write."),
    vessel: Path = typer.Option(
        None, "--vessel", help="Base vessel TOML or bundled name (milliampere-4az; default: milliampere)."
    ),
    fit: str = typer.Option(
        "damping,thrust,added_mass",
        "--fit",
        help="Groups (damping, thrust, added_mass, actuators: each thruster's dead times, time constants, "
        "slew limit and speed gain from its references) or parameter names.",
    ),
    input_name: str = typer.Option(
        "auto", "--input", help="auto, commanded, thrusters or references (as for dock replay)."
    ),
    validate: list[Path] = typer.Option(
        [], "--validate", help="Logs held out of the fit, replayed after it."
    ),
    horizon: float = typer.Option(10.0, "--horizon", help="Length of the fit's windows \\[s]."),
    prior: float = typer.Option(
        0.0, "--prior", help="Weight of a prior pulling every factor towards 1 (the base): w * sum (f - 1)^2."
    ),
    force: bool = typer.Option(
        False, "--force", help="Write the vessel even if it replays its training windows worse than the base."
    ),
    topic_map: Path = typer.Option(None, "--topic-map", help="Topic-map TOML (as for analyze)."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Fit the vessel model to sea-trial logs by simulation error over windows (multiple shooting,
    CasADi + IPOPT) and write a complete vessel file with provenance and standard errors.

    Example: dock identify trial1.mcap trial2.mcap -o identified.toml --vessel milliampere-4az --fit actuators,damping,thrust --validate trial3.mcap
    """

    import numpy as np

    from analytics.identify import FitFailed, FitWorse, identified_toml, identify, parse_fit
    from analytics.replay import check_replay_options, load_trial
    from analytics.topicmap import load_topic_map

    check_replay_options(input_name, horizon, horizon)
    if not (np.isfinite(prior) and 0.0 <= prior <= 1e6):
        raise InputError(f"--prior {prior:g}: must be in [0, 1e6]")
    names = parse_fit(fit)
    out_path = output_path(output, "-o")
    _check_logs([*logs, *validate])
    base = _vessel(vessel)
    tmap = load_topic_map(topic_map)
    train = [load_trial(p, tmap) for p in logs]
    held_out = [load_trial(p, tmap) for p in validate]
    try:
        result = identify(base, train, names, input_name, horizon, held_out, prior_weight=prior, force=force)
    except FitFailed as exc:
        hint = " (pass --force to write it anyway)" if isinstance(exc, FitWorse) else ""
        typer.echo(f"dock identify: {exc}; nothing written to {output}{hint}", err=True)
        raise typer.Exit(3) from None
    options = identify_options(names, input_name, horizon, base) | {"prior_weight": prior, "forced": force}
    write_atomic(out_path, identified_toml(result, options))
    if as_json:
        payload = {"output": str(output), "parameters": result.parameters, "errors": result.errors}
        payload |= {"correlated": [{"parameters": [a, b], "correlation": rho} for a, b, rho in result.correlated],
                    "worse_than_base": result.worse_than_base, "prior_weight": prior,
                    "skipped": result.skipped, "skipped_for": result.skipped_for,
                    "actuators": [a.to_json() for a in result.actuators]}  # fmt: skip
        typer.echo(_dumps(payload | {"warnings": result.warnings, "windows": result.windows}))
        return
    print_identification(wide_console(), result, output)
    for w in result.warnings:
        typer.echo(f"warning: {w}", err=True)


def identify_options(names, input_name: str, horizon: float, base) -> dict:
    """The options an identified file records in its provenance."""
    return {"fit": list(names), "input": input_name, "horizon_s": horizon, "base_sha256": base.sha256}


def print_identification(out, result, output: Path) -> None:
    from rich.table import Table

    from analytics.replay_report import error_table

    t = Table(title=f"identified {result.vessel.name}: {result.windows} windows, IPOPT {result.fit.status}")
    for col in ("parameter (factor x base)", "value", "stderr", "fitted", "at bound"):
        t.add_column(col, justify="right" if col != "parameter (factor x base)" else "left")
    for name, e in result.parameters.items():
        err = "–" if e["stderr"] is None else f"{e['stderr']:.3g}"
        fitted = "yes" if e["fitted"] else "held (not excited)"
        t.add_row(name, f"{e['value']:.4g}", err, fitted, "[bold red]yes[/]" if e.get("at_bound") else "")
    out.print(t)
    if result.actuators:
        out.print(actuator_table(result.actuators))
    for role, errors in result.errors.items():
        out.print(error_table(errors, f"replay error on the {role} logs"))
    out.print(f"written: {output}")


def actuator_table(fits):
    """Each thruster's identified actuator (dock identify --fit actuators)."""
    from rich.table import Table

    t = Table(title="actuators identified from their references (dead time, time constant, limit, gain)")
    cols = ("thruster", "speed dead time [s]", "speed time constant [s]", "speed gain", "azimuth dead time [s]",
            "azimuth time constant [s]", "azimuth slew [deg/s]", "RMS speed error [rpm]", "RMS azimuth error [deg]",
            "on a search bound")  # fmt: skip
    for c in cols:
        t.add_column(c, justify="left" if c in ("thruster", "on a search bound") else "right")
    for f in fits:
        t.add_row(f.name, f"{f.rpm_dead_time_s:.2f}", f"{f.rpm_time_constant_s:.2f}", f"{f.rpm_gain:.3f}",
                  f"{f.azimuth_dead_time_s:.2f}", f"{f.azimuth_time_constant_s:.2f}", f"{f.max_azimuth_rate_dps:.1f}",
                  f"{f.rms_speed_error_rpm:.1f}", f"{f.rms_azimuth_error_deg:.2f}", ", ".join(f.at_bound))  # fmt: skip
    return t


def write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    tmp.replace(path)
