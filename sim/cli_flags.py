"""The command line's names for the library's fields: an `InputError` names the fields a caller set
(`hold_s`, what a gRPC client or a library user sees); the CLI says the flag that set it instead
(`--hold`). The one table of it, for every command of every package (no imports: read at start-up)."""

import re

CLI_FLAGS = {
    # sim
    "hold_s": "--hold", "contact_speed_mps": "--contact-speed", "hold_force_n": "--hold-force",
    "feedforward": "--feedforward", "navigation": "--navigation", "wind": "--wind", "current": "--current",
    # planner_service
    "safety_radius_m": "--safety-radius", "from_berth": "--from-berth", "to_berth": "--to-berth",
    "origin": "--origin", "allow_unsafe": "--allow-unsafe", "map_file": "--map", "force_map": "--force-map",
    "check_vessel": "--check-vessel", "maps": "--maps", "vessel": "--vessel",
    # analytics
    "input": "--input", "horizon_s": "--horizon", "step_s": "--step", "t0": "--t0", "format": "--format",
    "fit": "--fit", "nominal_voltage": "--nominal-voltage", "salvage": "--salvage", "window": "--window",
    "rrd": "--rrd", "spawn": "--spawn",
    # dock
    "wind_mps": "--wind", "wind_from_deg": "--wind-from", "seeds": "--seeds",
}  # fmt: skip


def cli_message(exc) -> str:
    """An `InputError`'s message on one line, with the flags for the fields it names."""
    text = " ".join(str(exc).split())
    for name in getattr(exc, "fields", ()):
        text = re.sub(rf"(?<![\w-]){re.escape(name)}(?![\w-])", CLI_FLAGS.get(name, name), text)
    return text
