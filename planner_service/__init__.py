"""planner_service: maps, obstacles, A*, the OCP planner, trajectory files, verification, gRPC.

Depends on sim (the vessel model) only (shared/DESIGN.md §2).
"""

from pathlib import Path

__version__ = "0.1.0"

REPO_ROOT = Path(__file__).resolve().parents[1]
MAPS_DIR = REPO_ROOT / "maps"
SCENARIOS_DIR = REPO_ROOT / "scenarios"
DEFAULT_MAP = MAPS_DIR / "trondheim.json"
