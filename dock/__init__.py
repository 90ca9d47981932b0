"""dock: the top-level command-line app. It assembles the subcommands of sim, planner_service and
analytics and wires the options that cross them (shared/DESIGN.md §2)."""
