"""A sea-trial-like log with camera frames: a golden run's messages plus sensor_msgs/Image frames.

Used by benchmarks/ingest_memory_bench.py and tests/test_ingest_memory.py (which builds a small one).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
from rosbags.typesys import Stores, get_typestore

IMAGE_DEF = """std_msgs/Header header
uint32 height
uint32 width
string encoding
uint8 is_bigendian
uint32 step
uint8[] data
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""


def write_heavy_log(
    base: Path, out: Path, n_images: int, width: int = 320, height: int = 240, repeat: int = 1
) -> int:
    """`base`'s messages (`repeat` times, shifted in time) plus n_images rgb8 frames spread over
    the run, uncompressed (the size on disk is the payload). Returns the file size [bytes]."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    Image = store.types["sensor_msgs/msg/Image"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    rng = np.random.default_rng(7)
    pixels = rng.integers(0, 255, width * height * 3, dtype=np.uint8)  # noise: nothing compresses it
    with open(base, "rb") as fh:
        msgs = list(make_reader(fh).iter_messages(log_time_order=True))
    t0, t1 = msgs[0][2].log_time, msgs[-1][2].log_time
    span = t1 - t0 + 10**9
    with open(out, "wb") as f:
        w = Writer(f, compression=CompressionType.NONE)
        w.start()
        schemas, channels = {}, {}
        for schema, channel, _ in msgs:
            if schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = w.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id]
                )
        cam = w.register_channel(
            "/camera/image_raw",
            "cdr",
            w.register_schema("sensor_msgs/msg/Image", "ros2msg", IMAGE_DEF.encode()),
        )
        total = repeat * span
        frame_every = total // max(n_images, 1)
        next_frame, frames = t0, 0

        def frames_until(t: int) -> None:
            nonlocal frames, next_frame
            while frames < n_images and next_frame <= t:
                stamp = Time(sec=int(next_frame // 10**9), nanosec=int(next_frame % 10**9))
                img = Image(
                    header=Header(stamp=stamp, frame_id="camera"),
                    height=height,
                    width=width,
                    encoding="rgb8",
                    is_bigendian=0,
                    step=width * 3,
                    data=pixels,
                )
                w.add_message(
                    cam,
                    log_time=next_frame,
                    publish_time=next_frame,
                    data=bytes(store.serialize_cdr(img, "sensor_msgs/msg/Image")),
                )
                frames += 1
                next_frame += frame_every

        for k in range(repeat):
            for _schema, channel, msg in msgs:
                t = msg.log_time + k * span
                frames_until(t)
                w.add_message(channels[channel.id], log_time=t, publish_time=t, data=msg.data)
        frames_until(2**62)  # the frames due after the last message
        w.finish()
    return out.stat().st_size
