"""dock: the top-level app, the one layer that may import planner_service, sim and analytics
(docs/design.md §2). `pipeline` plans scenarios and flies plans into logs, `closed_loop` puts the
planner in the loop (MPC, re-planning), `study` runs the thesis's study; `cli` and `simulate` are
the commands over them."""
