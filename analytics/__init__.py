"""analytics: sea-trial logs into DuckDB, the App. A filter, docking metrics, reports, Rerun views.

Depends on sim and planner_service, never the reverse (docs/design.md §2). Library entry points:
`pipeline.analyze_log` (a log in, its run and metrics stored, the analysis out),
`pipeline.record_views`, `loginfo.log_info`, `export.export`. Reading, ingesting, metrics and views
live here; planning and flying do not (they are dock's).
"""
