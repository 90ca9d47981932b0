"""Helpers shared by test modules (importable as `helpers`; conftest puts tests/ on the path).

`synthetic_log`: a SimLog whose metrics are known in closed form; WRITERS write it in each
container format with the project's writers and rosbags' own.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sim.logwriter import encoded_messages, make_typestore, topics, write_bag, write_mcap
from sim.loop import SimLog

T = 60.0  # seconds
HZ = 10


def synthetic_log(
    volts=24.0, amps=(10.0, 0.0), offset_m=1.5, accel=0.02, rpm=(300.0, 300.0), rpm_rate=0.0
) -> SimLog:
    """A run with exactly known metrics: constant V and I, the vessel 1.5 m north of its reference
    with the same heading, surge speed rising at a constant rate, constant thruster speeds."""
    t = np.arange(int(T * HZ) + 1) / HZ
    K = len(t)
    ref = np.vstack([-440.0 + 0.0 * t, -330.0 + 0.0 * t, np.full(K, 0.3)])
    state = np.zeros((6, K))
    state[0], state[1], state[2] = ref[0] + offset_m, ref[1], ref[2]
    state[3] = accel * t
    speeds = np.vstack([np.full(K, r) + rpm_rate * t for r in rpm])
    return SimLog(
        t=t,
        state=state,
        ref_pose=ref,
        ref_vel=np.zeros((3, K)),
        ref_acc=np.zeros((3, K)),
        tau=np.zeros((3, K)),
        rpm=speeds,
        azimuth=np.zeros((2, K)),
        rpm_cmd=speeds,
        azimuth_cmd=np.zeros((2, K)),
        voltage=np.full((2, K), volts, dtype=float),
        current=np.vstack([np.full(K, a) for a in amps]),
        power=np.zeros((2, K)),
        wind_load=np.zeros((3, K)),
        goal=ref[:, -1],
    )


def write_rosbag2_sqlite(path: Path, log: SimLog, metadata: dict) -> None:
    """A rosbag2 directory with sqlite3 storage, written by rosbags' own writer."""
    from rosbags.rosbag2 import Writer

    store = make_typestore(2)
    prov = {k: v for rec in metadata.values() for k, v in rec.items()}
    with Writer(path, version=9) as writer:
        conns = {tp: writer.add_connection(tp, mt, typestore=store) for tp, mt in topics(2).items()}
        for ns, topic, data in encoded_messages(log, store, store.serialize_cdr, "ocp-tp", prov):
            writer.write(conns[topic], ns, data)


WRITERS = {
    "mcap": lambda p, log, meta: write_mcap(p.with_suffix(".mcap"), log, meta) and p.with_suffix(".mcap"),
    "bag": lambda p, log, meta: write_bag(p.with_suffix(".bag"), log, meta) and p.with_suffix(".bag"),
    "rosbag2-sqlite3": lambda p, log, meta: write_rosbag2_sqlite(p, log, meta) or p,
}
META = {"dock": {"scenario": "golden", "method": "closed-form", "frame": "piren"}}
