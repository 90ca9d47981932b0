"""The time window IAE and IAEW are integrated over (analyze --window), light enough for the CLI."""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim.errors import field_error


@dataclass(frozen=True)
class Window:
    """The time window [s from the first pose] IAE (and IAEW) are integrated over. `end` None is the
    end of the run; `end_at_arrival` ends it at the first sample within ARRIVAL_M and ARRIVAL_DEG of
    the goal (the log's waypoint, else the final reference pose): one rule for every method."""

    start: float = 0.0
    end: float | None = None
    end_at_arrival: bool = False

    def describe(self) -> str:
        end = (
            "arrival (0.5 m, 5 deg)"
            if self.end_at_arrival
            else ("end of run" if self.end is None else f"{self.end:g} s")
        )
        return f"{self.start:g} s to {end}"


def parse_window(text: str) -> Window:
    """`START:END` in seconds; END may be `arrival` or empty (the end of the run), START empty = 0."""
    try:
        start_s, end_s = text.split(":")
        start = float(start_s) if start_s.strip() else 0.0
        end = None if end_s.strip() in ("", "arrival") else float(end_s)
    except ValueError:
        raise field_error(
            "window", f"{text!r}: expected START:END in seconds, END a number, 'arrival' or empty"
        ) from None
    if (
        not math.isfinite(start)
        or start < 0
        or (end is not None and not (math.isfinite(end) and end > start))
    ):
        raise field_error("window", f"{text!r}: needs 0 <= START < END, both finite")
    return Window(start, end, end_s.strip() == "arrival")
