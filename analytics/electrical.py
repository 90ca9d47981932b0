"""Electrical power per thruster from whatever channels a log really has (real milliAmpere logs).

A thruster signal of the topic map may name several field paths, tried in order (for milliAmpere:
voltage `motor_voltage`, then `battery_voltage`). A channel is **dead** when it has no valid sample:
all NaN, all outside its App. A range, or (power and voltage) constant zero while the motor turns.
A dead channel is reported with its reason and the next field is tried; the App. A filter then
counts only the wild points of the channel it uses.

Power of thruster i, first that is available:
  1. V_i * I_i (docs/design.md §7: the thesis's P_elec), V and I from their first live channels;
  2. the `power` channel (motor_power) when it is live;
  3. `--nominal-voltage` * I_i, labelled assumed.
The source used is reported per thruster (`signals.electrical` in the JSON, under the table) and
stored with the run (table `signal_sources`).

Plausibility: each thruster's electrical energy is compared with the estimate from its shaft speed,
E_est = int k_P |n|^3 / eta dt (the vessel's k_P and drive efficiency, thesis 3.9). A ratio beyond
PLAUSIBILITY_FACTOR either way (a bank's total current logged as a motor's, a scaled channel) is
flagged, and the E_elec it feeds says so.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from analytics import metrics as M

PLAUSIBILITY_FACTOR = 3.0  # electrical / shaft-estimate energy outside [1/3, 3] is flagged
TURNING_RPM = 50.0  # |n| above this: the motor turns, so zero power or voltage is implausible
MIN_ESTIMATE_J = 100.0  # below this shaft-estimate energy the ratio says nothing
RANGES = {"voltage": M.VOLTAGE_RANGE, "current": M.CURRENT_RANGE, "power": (-1.0e4, 1.0e4)}


@dataclass
class Channel:
    """The live channel chosen for one signal of one thruster, or why there is none."""

    values: np.ndarray | None  # filtered, on the log's own stamps
    t_ns: np.ndarray | None
    source: str  # the field path used
    replaced: int = 0
    samples: int = 0
    dead: dict[str, str] = field(default_factory=dict)  # field path -> why it is dead
    missing: dict[str, str] = field(default_factory=dict)  # field path -> why it could not be read


def dead_reason(
    values: np.ndarray, valid_range: tuple[float, float], zero_is_dead: bool, turning: bool
) -> str:
    """Why a channel has no usable sample, or "" when it has."""
    v = np.asarray(values, dtype=float)
    n = len(v)
    finite = np.isfinite(v)
    if not finite.any():
        return f"all {n} samples NaN"
    ok = finite & (v >= valid_range[0]) & (v <= valid_range[1])
    if not ok.any():
        return f"all {n} samples outside {valid_range[0]:g}..{valid_range[1]:g}"
    if zero_is_dead and turning and np.all(v[finite] == 0.0):
        return f"constant 0 over {n} samples while the motor turns"
    return ""


def choose_channel(load, specs, kind: str, turning: bool) -> Channel:
    """The first live channel among the fallbacks `specs` (SignalSpec per field, in order);
    `load(spec) -> (Series | None, why not)` reads one with NaNs kept."""
    dead: dict[str, str] = {}
    missing: dict[str, str] = {}
    for spec in specs:
        s, why_not = load(spec)
        if s is None:
            missing[spec.field] = why_not
            continue
        why = dead_reason(s.values, RANGES[kind], zero_is_dead=kind in ("power", "voltage"), turning=turning)
        if why:
            dead[spec.field] = why
            continue
        filtered, replaced = M.app_a_filter(s.values, RANGES[kind])
        return Channel(filtered, s.t_ns, spec.field, replaced, len(s.values), dead, missing)
    return Channel(None, None, "", dead=dead, missing=missing)


def shaft_estimate_w(rpm: np.ndarray, k_power: float, efficiency: float) -> np.ndarray:
    """Electrical power [W] a thruster would draw for its shaft speed: k_P |n|^3 / eta."""
    return k_power * np.abs(rpm) ** 3 / efficiency


def plausibility(t: np.ndarray, power_w: np.ndarray, estimate_w: np.ndarray) -> dict:
    """Electrical against shaft-estimate energy over the run, flagged beyond the factor."""
    e_el, e_est = float(M.cumulative(t, power_w)[-1]), float(M.cumulative(t, estimate_w)[-1])
    if e_est < MIN_ESTIMATE_J:
        return {"ratio": None, "flagged": False, "reason": "the motor hardly turned"}
    ratio = e_el / e_est
    flagged = not (1.0 / PLAUSIBILITY_FACTOR <= ratio <= PLAUSIBILITY_FACTOR)
    return {"ratio": ratio, "flagged": flagged, "factor": PLAUSIBILITY_FACTOR}
