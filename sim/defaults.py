"""Defaults that several layers share, each defined here once. No imports: the command-line modules
read them at start-up (their option defaults), the libraries use them as field defaults."""

SAFETY_RADIUS_M = 5.0  # hull to hull, kept from other vessels; the canal by Ravnkloa is ~40 m wide (NTNU's
# rlmpc keeps ~15 m in open water). The planner's, the simulator's metrics' and analyze's default.
