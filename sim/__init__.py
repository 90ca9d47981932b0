"""sim: the vessel and its world (model, thrusters, allocation, DP, publisher, environment, logs).

Depends on nothing else in this project (shared/DESIGN.md §2).
"""

__version__ = "0.1.0"
