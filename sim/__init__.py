"""sim: the vessel and its world (model, thrusters, allocation, DP, publisher, environment, logs)
and the provenance every artifact carries (sim.provenance).

Depends on nothing else in this project (docs/design.md §2). Library entry points: `vessel.load_vessel`,
`loop.simulate` / `loop.ClosedLoop`, `logwriter.write_mcap` / `write_bag`.
"""

__version__ = "0.1.0"
