"""Bit flips anywhere in a ROS 1 bag: the log is refused with one line (exit 2) or read as far as it
is intact, never an internal error (issue 35). Offsets drawn with a fixed seed over a real bag."""

from __future__ import annotations

import random

import pytest

from planner_service import REPO_ROOT

BAG = REPO_ROOT / "tests" / "data" / "external" / "bags" / "ros1" / "rosbagjs-example-lz4.bag"
OFFSETS = sorted(random.Random(1).sample(range(BAG.stat().st_size), 40))


@pytest.mark.parametrize("offset", OFFSETS)
def test_a_bit_flip_in_a_ros1_bag_never_ends_in_an_internal_error(run_cli, tmp_path, offset):
    data = bytearray(BAG.read_bytes())
    data[offset] ^= 0xFF
    bag = tmp_path / "flipped.bag"
    bag.write_bytes(bytes(data))
    code, out, err = run_cli("analyze", str(bag), "--db", str(tmp_path / "f.duckdb"), "--json")
    assert code in (0, 2), (offset, err)
    assert "internal error" not in err and "Traceback" not in err
    if code == 2:
        assert len(err.strip().splitlines()) == 1, err
