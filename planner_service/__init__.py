"""planner_service: maps, obstacles, A*, the OCP planner, trajectory files, verification, gRPC.

Depends on sim (the vessel model) only (docs/design.md §2). Library entry points:
`planner.plan` (arrays in, a PlanResult out), `messages.plan_trajectory` (the same, as the
trajectory-file message: what `dock plan` and the service write), `trajectory.read_trajectory`.
"""

from importlib import resources
from pathlib import Path

__version__ = "0.1.0"

PIREN_ORIGIN = (63.4389029083, 10.39908278)  # lat, lon of milliAmpere's `piren` NED frame
SECTOR_MARGIN_M = 30.0  # default margin [m] of the sector around start and goal (thesis §3.2.4)

METHODS = ("ocp", "trf", "app")  # what the planner plans: the OCP-TP, and the thesis's TRF and A-PP
METHOD_NAMES = {"ocp": "OCP-TP", "trf": "TRF", "app": "A-PP", "mpc": "MPC"}  # thesis names, mpc flown only


def bundled_root() -> Path:
    """Where the bundled maps/ and scenarios/ are: the repository in a source checkout (or an editable
    install), else the copy a wheel ships as planner_service/bundled/."""
    repo = Path(__file__).resolve().parents[1]
    if (repo / "maps" / "trondheim.json").is_file() and (repo / "scenarios").is_dir():
        return repo
    return Path(str(resources.files("planner_service") / "bundled"))


REPO_ROOT = bundled_root()
MAPS_DIR = REPO_ROOT / "maps"
SCENARIOS_DIR = REPO_ROOT / "scenarios"
DEFAULT_MAP = MAPS_DIR / "trondheim.json"
