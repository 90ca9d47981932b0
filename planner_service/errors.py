"""The planner's own stop signals, light enough for the CLI to import at start-up."""

from __future__ import annotations


class PlanCancelled(Exception):
    """`should_stop()` asked the planner to stop: nothing more is computed (no verification)."""


class PlanTimeLimit(PlanCancelled):
    """The request's time limit (max_solve_time_s, which bounds A*, NLP build and solve) ran out
    before there was anything to solve; the message says in which stage."""

    exit_code = 3


class PlanLimitUnmet(PlanTimeLimit):
    """A limit of the request cannot be met within its time limit (e.g. a crossing's near-quay
    speed limit): exit 3, the message names the limit."""
