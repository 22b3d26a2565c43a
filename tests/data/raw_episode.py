"""Episodes written from docs/episodes.md with the raw ``mcap`` writer, valid by default, each rule breakable.

The validator tests use this to build one file per rule the doc states; nothing here goes through
``EpisodeWriter``, so the files are what another program writing from the doc would produce.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from mcap.writer import Writer
from mcap_protobuf.schema import build_file_descriptor_set

from xr1cli.data.schemas import JOINT_VECTOR_SCHEMA

NAMES = ("x", "y", "gripper")


def rgb_jpeg(i: int, size: tuple[int, int] = (8, 12)) -> bytes:
    img = np.zeros((*size, 3), np.uint8)
    img[:, : i + 1] = (10, 200, 40)
    return cv2.imencode(".jpg", img)[1].tobytes()


def write_raw_episode(
    path: Path,
    n: int = 6,
    *,
    fps: float = 10.0,
    n_frames: int | None = None,  # what the result record says [default: n]
    image: Callable[[int], bytes] = rgb_jpeg,
    frame_id: Callable[[str], str] = lambda cam: cam,
    stamp_offset_ns: int = 0,  # added to the timestamp inside every /state message
    publish_offset_ns: int = 0,  # added to the publish time of every message
    log_offset_ns: Callable[[int], int] = lambda i: 0,  # added to the log time (and every timestamp) of frame i
    tf_child: str = "arm/ee",
    state_schema: bool = True,
    profile: str = "xr1",
    metadata_first: bool = True,
    chunked: bool = True,
    cameras: tuple[str, ...] = ("front",),
    extra_topic: str | None = None,  # one more channel (json, no schema), a message per frame
) -> Path:
    """Write one episode; every keyword left at its default keeps the file valid."""
    with open(path, "wb") as f:
        w = Writer(f, use_chunking=chunked)
        w.start(profile=profile, library="raw-test-writer")
        img_fds = build_file_descriptor_set(CompressedImage).SerializeToString()
        tf_fds = build_file_descriptor_set(FrameTransforms).SerializeToString()
        img_schema = w.register_schema("foxglove.CompressedImage", "protobuf", img_fds)
        tf_schema = w.register_schema("foxglove.FrameTransforms", "protobuf", tf_fds)
        vec_schema = w.register_schema("xr1.JointVector", "jsonschema", json.dumps(JOINT_VECTOR_SCHEMA).encode())
        cam_ch = {c: w.register_channel(f"/camera/{c}", "protobuf", img_schema) for c in cameras}
        st = w.register_channel("/state", "json", vec_schema if state_schema else 0)
        ac = w.register_channel("/action", "json", vec_schema)
        tf_ch = w.register_channel("/tf", "protobuf", tf_schema)
        extra = w.register_channel(extra_topic, "json", 0) if extra_topic else None
        meta = {
            "format_version": "1", "embodiment": "other", "task": "t", "instruction": "do it", "seed": "0",
            "fps": repr(fps), "source": "teleop", "cameras": json.dumps(list(cameras)),
            "state_names": json.dumps(list(NAMES)), "action_names": json.dumps(list(NAMES)),
        }  # fmt: skip
        if metadata_first:
            w.add_metadata("xr1.episode", meta)
        for i in range(n):
            t = round(i * 1e9 / fps) + log_offset_ns(i)
            pub = t + publish_offset_ns
            for c in cameras:
                msg = CompressedImage(frame_id=frame_id(c), data=image(i), format="jpeg")
                msg.timestamp.FromNanoseconds(t)
                w.add_message(cam_ch[c], t, msg.SerializeToString(), pub, sequence=i)
            for ch, offset in ((st, stamp_offset_ns), (ac, 0)):
                ts = t + offset
                vec = {
                    "timestamp": {"sec": ts // 10**9, "nsec": ts % 10**9},
                    "frame": i,
                    "position": [0.1 * i, -0.5, 0.0],
                }
                w.add_message(ch, t, json.dumps(vec).encode(), pub, sequence=i)
            tf = FrameTransforms()
            tr = tf.transforms.add()
            tr.timestamp.FromNanoseconds(t)
            tr.parent_frame_id, tr.child_frame_id = "world", tf_child
            tr.translation.x, tr.rotation.w = 0.5, 1.0
            w.add_message(tf_ch, t, tf.SerializeToString(), pub, sequence=i)
            if extra is not None:
                w.add_message(extra, t, b'{"cpu": 0.5}', pub, sequence=i)
        if not metadata_first:
            w.flush()  # close the chunk first: otherwise the writer puts the metadata before it anyway
            w.add_metadata("xr1.episode", meta)
        w.add_metadata("xr1.episode.result", {"success": "true", "n_frames": str(n if n_frames is None else n_frames)})
        w.finish()
    return path
