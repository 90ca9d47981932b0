"""Names shared by the simulator and the analytics, light enough for any command's start-up."""

# a crossing's metrics (docs/design.md §9; sim.berth computes them, analyze and sweeps store them)
CROSSING_KEYS = (
    "contacts_outside_berth",
    "berth_impact_speed_mps",
    "hold_slide_m",
    "hold_force_n",
    "hold_energy_kj",
    "time_to_steady_hold_s",
    "undock_clearance_gain_m",
    "hold_missing_force_n",
    "hold_saturated_s",
)
# the traffic metrics (docs/design.md §9; sim.traffic computes them from the true or the tracked vessels)
TRAFFIC_KEYS = ("min_vessel_distance_m", "safety_domain_time_s", "vessel_contacts", "rules_broken")
