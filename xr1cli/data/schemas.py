"""The episode format's vocabulary: topics, schemas, metadata records and their encodings.

Everything another program needs to write episodes xr1 reads is here and in ``docs/episodes.md``:

- ``/camera/<name>``: ``foxglove.CompressedImage`` (protobuf), ``format = "jpeg"``, ``frame_id = <name>``.
- ``/state`` and ``/action``: JSON messages (``jsonschema`` schemas ``xr1.JointVector``)
  ``{"timestamp": {"sec": s, "nsec": ns}, "frame": i, "position": [...]}``.
- ``/tf``: ``foxglove.FrameTransforms`` (protobuf), one transform per arm, ``world`` -> ``<arm>/ee``.
- ``/phase`` (optional): JSON messages (``jsonschema`` schema ``xr1.Phase``)
  ``{"timestamp": {...}, "frame": i, "phase": "grasp"}``: the scripted expert's segment at frame i.
- metadata ``xr1.episode`` (written first) and ``xr1.episode.result`` (written at finish).
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from mcap_protobuf.schema import build_file_descriptor_set

FORMAT_VERSION = 1
PROFILE = "xr1"
SOURCES = ("scripted", "teleop", "policy", "human-video", "imported", "correction")
HUMAN_VIDEO = "human-video"

META_RECORD = "xr1.episode"
RESULT_RECORD = "xr1.episode.result"

STATE_TOPIC = "/state"
ACTION_TOPIC = "/action"
TF_TOPIC = "/tf"
PHASE_TOPIC = "/phase"
CAMERA_PREFIX = "/camera/"
WORLD_FRAME = "world"
EE_SUFFIX = "/ee"

JOINT_VECTOR_SCHEMA_NAME = "xr1.JointVector"
JOINT_VECTOR_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": JOINT_VECTOR_SCHEMA_NAME,
    "description": "One joint-space vector (state or action) at frame `frame`; layout named by the episode metadata.",
    "type": "object",
    "properties": {
        "timestamp": {
            "type": "object",
            "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}},
            "required": ["sec", "nsec"],
        },
        "frame": {"type": "integer", "minimum": 0},
        "position": {"type": "array", "items": {"type": "number"}},
    },
    "required": ["timestamp", "frame", "position"],
}


_TIMESTAMP = JOINT_VECTOR_SCHEMA["properties"]["timestamp"]

PHASE_SCHEMA_NAME = "xr1.Phase"
PHASE_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": PHASE_SCHEMA_NAME,
    "description": "The phase (scripted expert segment, e.g. 'grasp') frame `frame` belongs to.",
    "type": "object",
    "properties": {"timestamp": _TIMESTAMP, "frame": {"type": "integer", "minimum": 0}, "phase": {"type": "string"}},
    "required": ["timestamp", "frame", "phase"],
}


def json_schema_bytes(schema: dict[str, Any] | None = None) -> bytes:
    """The JSON schema (default ``xr1.JointVector``) as bytes for an MCAP schema record."""
    return json.dumps(JOINT_VECTOR_SCHEMA if schema is None else schema).encode()


def camera_topic(camera: str) -> str:
    return f"{CAMERA_PREFIX}{camera}"


def frame_time_ns(frame: int, fps: float) -> int:
    """Log time of frame ``frame`` [ns]: timestamps are fixed at ``frame / fps``."""
    return round(frame * 1e9 / fps)


def protobuf_schema(message_class: Any) -> tuple[str, bytes]:
    """(schema name, serialized FileDescriptorSet) of a protobuf message class."""
    return message_class.DESCRIPTOR.full_name, build_file_descriptor_set(message_class).SerializeToString()


# -- message encodings ---------------------------------------------------------------------------


def encode_vector(frame: int, t_ns: int, position: np.ndarray) -> bytes:
    # repr of a Python float round-trips a float64 exactly, so JSON keeps states and actions bit-identical.
    msg = {
        "timestamp": {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000},
        "frame": frame,
        "position": [float(v) for v in position],
    }
    return json.dumps(msg, separators=(",", ":")).encode()


def decode_vector(data: bytes) -> tuple[int, list[float]]:
    """(frame, position) of one ``/state`` or ``/action`` message."""
    frame, _, position = parse_vector(data)
    return frame, position


def parse_vector(data: bytes) -> tuple[int, int, list[float]]:
    """(frame, timestamp [ns], position) of one ``/state`` or ``/action`` message, typed as the schema says."""
    msg = json.loads(data)
    position = msg["position"]
    if not isinstance(position, list) or not all(_is_number(v) for v in position):
        raise ValueError("position must be a JSON array of numbers")
    return _frame(msg), _stamp(msg), [float(v) for v in position]


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _frame(msg: Any) -> int:
    frame = msg["frame"]
    if not isinstance(frame, int) or isinstance(frame, bool) or frame < 0:
        raise ValueError(f"frame must be a non-negative integer, got {frame!r}")
    return frame


def _stamp(msg: Any) -> int:
    """The ``{"sec": s, "nsec": ns}`` timestamp of a JSON message [ns]."""
    ts = msg["timestamp"]
    sec, nsec = ts["sec"], ts["nsec"]
    if not all(isinstance(v, int) and not isinstance(v, bool) for v in (sec, nsec)):
        raise ValueError("timestamp sec and nsec must be integers")
    return sec * 1_000_000_000 + nsec


def encode_phase(frame: int, t_ns: int, phase: str) -> bytes:
    msg = {"timestamp": {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}, "frame": frame, "phase": phase}
    return json.dumps(msg, separators=(",", ":")).encode()


def decode_phase(data: bytes) -> tuple[int, str]:
    """(frame, phase) of one ``/phase`` message."""
    frame, _, phase = parse_phase(data)
    return frame, phase


def parse_phase(data: bytes) -> tuple[int, int, str]:
    """(frame, timestamp [ns], phase) of one ``/phase`` message."""
    msg = json.loads(data)
    phase = msg["phase"]
    if not isinstance(phase, str):
        raise ValueError(f"phase must be a string, got {type(phase).__name__}")
    return _frame(msg), _stamp(msg), phase


def encode_image(t_ns: int, camera: str, jpeg: bytes) -> bytes:
    msg = CompressedImage(frame_id=camera, data=jpeg, format="jpeg")
    msg.timestamp.FromNanoseconds(t_ns)
    return msg.SerializeToString()


def decode_image(data: bytes) -> tuple[int, bytes]:
    """(timestamp [ns], JPEG bytes) of one camera message."""
    t_ns, _, fmt, jpeg = parse_image(data)
    if fmt.lower() not in ("jpeg", "jpg"):
        raise ValueError(f"camera image format '{fmt}' is not jpeg")
    return t_ns, jpeg


def parse_image(data: bytes) -> tuple[int, str, str, bytes]:
    """(timestamp [ns], frame_id, format, image bytes) of one camera message."""
    msg = CompressedImage.FromString(data)
    return msg.timestamp.ToNanoseconds(), msg.frame_id, msg.format, msg.data


def encode_tf(t_ns: int, ee_poses: dict[str, np.ndarray]) -> bytes:
    """``world_T_ee`` per arm; poses are (7,) xyz [m] + quaternion wxyz (foxglove stores xyzw)."""
    msg = FrameTransforms()
    for arm, pose in ee_poses.items():
        tf = msg.transforms.add()
        tf.timestamp.FromNanoseconds(t_ns)
        tf.parent_frame_id = WORLD_FRAME
        tf.child_frame_id = f"{arm}{EE_SUFFIX}"
        tf.translation.x, tf.translation.y, tf.translation.z = (float(v) for v in pose[:3])
        w, x, y, z = (float(v) for v in pose[3:7])
        tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w = x, y, z, w
    return msg.SerializeToString()


def decode_tf(data: bytes) -> tuple[int, dict[str, np.ndarray]]:
    """(timestamp [ns], {arm: (7,) xyz + wxyz}) of one ``/tf`` message."""
    transforms = parse_tf(data)
    return (transforms[-1][0] if transforms else 0), {
        child.removesuffix(EE_SUFFIX): pose for _, _, child, pose in transforms
    }


def parse_tf(data: bytes) -> list[tuple[int, str, str, np.ndarray]]:
    """(timestamp [ns], parent frame, child frame, (7,) xyz + wxyz) of each transform of one ``/tf`` message."""
    out = []
    for tf in FrameTransforms.FromString(data).transforms:
        r, p = tf.rotation, tf.translation
        pose = np.array([p.x, p.y, p.z, r.w, r.x, r.y, r.z])
        out.append((tf.timestamp.ToNanoseconds(), tf.parent_frame_id, tf.child_frame_id, pose))
    return out


# -- metadata encodings (MCAP metadata values are strings) --------------------------------------

_LIST_FIELDS = ("cameras", "camera_roles", "state_names", "action_names")


def encode_meta(fields: dict[str, Any]) -> dict[str, str]:
    out: dict[str, str] = {}
    for key, value in fields.items():
        if key in _LIST_FIELDS:
            out[key] = json.dumps(list(value))
        elif isinstance(value, float):
            out[key] = repr(value)
        else:
            out[key] = str(value)
    return out


def decode_meta(record: dict[str, str]) -> dict[str, Any]:
    """Parse an ``xr1.episode`` record; raises KeyError/ValueError on a missing or malformed field."""
    fields: dict[str, Any] = {
        "embodiment": record["embodiment"],
        "task": record["task"],
        "instruction": record["instruction"],
        "seed": int(record["seed"]),
        "fps": float(record["fps"]),
        "source": record["source"],
        "format_version": int(record["format_version"]),
    }
    for key in _LIST_FIELDS:
        value = json.loads(record.get(key, "[]"))
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise ValueError(f"field '{key}' must be a JSON list of strings")
        fields[key] = tuple(value)
    return fields


def decode_result(record: dict[str, str]) -> dict[str, Any]:
    """Parse an ``xr1.episode.result`` record."""
    success = record["success"].lower()
    if success not in ("true", "false"):
        raise ValueError(f"success must be 'true' or 'false', got '{record['success']}'")
    return {"success": success == "true", "n_frames": int(record["n_frames"]), "note": record.get("note", "")}
