"""analytics: sea-trial logs into DuckDB, the App. A filter, docking metrics, reports, Rerun views.

Depends on sim and planner_service, never the reverse (shared/DESIGN.md §2).
"""
