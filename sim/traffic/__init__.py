"""Other vessels, in one place: everything the project knows about ships that are not the ferry.

- `vessels`   the `dock-traffic/1` file (docs/design.md §9): `TrafficVessel` (a timed track or a
              state with a constant-velocity prediction and its growing uncertainty), `Traffic`,
              `load_traffic` (a traffic file or an AIS receiver log).
- `ais`       AIS receiver logs: NMEA 4.10 tag blocks and the other receive clocks, decoded by
              pyais into `Traffic`; simulated reports for the simulator's log.
- `clearance` hull-to-hull distances, the safety domains the planner keeps clear of, and the
              traffic metrics of planned, simulated or logged motion.
- `colregs`   encounter classification (rules 13-15, 18) and the judged verdicts (rules 8, 17).
- `world`     the simulator's traffic: true motion, AIS reports, tracked vessels, metrics.

How the planner plans around them is planner_service.avoidance; the ferry itself is sim.vessel.
"""
