"""`analyze` subcommands (analytics/). Ingestion and metrics are not built yet."""

from __future__ import annotations

from pathlib import Path

import typer


def analyze(
    log: Path = typer.Argument(..., help="Sea-trial log (ROS 2 MCAP, rosbag2 directory, ROS 1 .bag)."),
) -> None:
    """Analyze a sea-trial log (not yet available)."""
    typer.echo("analyze: not yet available (the analytics issue has not landed)", err=True)
    raise typer.Exit(1)
