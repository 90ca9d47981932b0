"""The bundled AIS sample (scenarios/s3-crossing-boat.nmea) and the decoding benchmark's input.

The sample is what an AIS receiver by Ravnkloa would have logged in the five minutes before the
s3-crossing-boat scenario's departure (2027-01-01T00:00:00Z): the crossing boat (class B, its
constant-velocity state of s3-crossing-boat.traffic.json run backwards), a class A workboat moored
in the canal north of the route (static data as a two-part type 5), a vessel whose last report is
six minutes old (stale: dropped) and two damaged lines (a bad checksum, a truncated sentence).
Written by sim.traffic.ais.simulated_reports with seed 34; run `python -m benchmarks.ais_sample` to
write it again.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from sim.traffic.ais import simulated_reports
from sim.traffic.vessels import TrafficVessel, load_traffic

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "scenarios" / "s3-crossing-boat.nmea"
T0 = 1798761600.0
PIREN = (63.4389029083, 10.39908278)


def sample_lines(seed: int = 34) -> list[str]:
    crosser = load_traffic(ROOT / "scenarios" / "s3-crossing-boat.traffic.json").vessels[0]
    moored = TrafficVessel("workboat", 12.0, 4.0, state=(T0, -395.0, -250.0, math.radians(90.0), 0.0),
                           mmsi=257123460, ais_class="A")  # fmt: skip
    gone = TrafficVessel("gone", 9.0, 3.0, state=(T0 - 600, -430.0, -200.0, math.radians(90.0), 1.5),
                         mmsi=257123461, ais_class="A")  # fmt: skip
    rng = np.random.default_rng(seed)
    lines = simulated_reports([crosser], T0 - 20.0, T0, PIREN, rng)  # class B below 2 kn: every 3 min
    lines += simulated_reports([moored], T0 - 300.0, T0, PIREN, rng)
    lines += simulated_reports([gone], T0 - 600.0, T0 - 360.0, PIREN, rng)
    lines.sort(key=lambda r: r[0])
    text = [line for _, line in lines]
    k = len(text) // 2
    text.insert(k, text[k][:-2] + ("00" if not text[k].endswith("00") else "11"))  # a bad checksum
    text.insert(k + 2, text[k + 2][: len(text[k + 2]) // 2])  # truncated
    return text


def main() -> None:
    SAMPLE.write_text("\n".join(sample_lines()) + "\n")
    print(f"wrote {SAMPLE}")


if __name__ == "__main__":
    main()
