"""The episode format's rules (``docs/episodes.md``, "Rules a valid episode satisfies"), one check each.

File-level rules need only the MCAP header and summary (cheap: every reader applies them); message-level rules
run on each message as the reader decodes it. Every violation is one :class:`DataError` line naming the file
and, where it helps, the fix.
"""

from __future__ import annotations

from pathlib import Path

from google.protobuf.descriptor_pb2 import FileDescriptorSet
from mcap.reader import SeekingReader
from mcap.records import Schema
from mcap.summary import Summary

from xr1cli.data import schemas
from xr1cli.errors import DataError

# A frame's log time may differ from round(i * 1e9 / fps) by this much [ns]: writers that compute i / fps in
# float seconds and convert land within a few ns; 1 us is far below any frame period.
TOLERANCE_NS = 1000
# Chunk compressions every MCAP reader implements (the spec's set); xr1 itself writes uncompressed chunks.
COMPRESSIONS = ("", "lz4", "zstd")

# topic -> (message encoding, schema name, schema encoding)
_PROTOBUF = "protobuf"
CHANNEL_RULES: dict[str, tuple[str, str, str]] = {
    schemas.STATE_TOPIC: ("json", schemas.JOINT_VECTOR_SCHEMA_NAME, "jsonschema"),
    schemas.ACTION_TOPIC: ("json", schemas.JOINT_VECTOR_SCHEMA_NAME, "jsonschema"),
    schemas.PHASE_TOPIC: ("json", schemas.PHASE_SCHEMA_NAME, "jsonschema"),
    schemas.TF_TOPIC: (_PROTOBUF, "foxglove.FrameTransforms", _PROTOBUF),
}
IMAGE_RULE = (_PROTOBUF, "foxglove.CompressedImage", _PROTOBUF)

REWRITE_HINT = "rewrite it with `xr1 data recover {path}` (writes a chunked, indexed copy)"


def check_file(path: Path, reader: SeekingReader, summary: Summary, cameras: tuple[str, ...]) -> None:
    """Header, chunking, indexes, metadata order and channels: everything the summary shows.

    Args:
        path: The episode file (for messages).
        reader: Its open reader.
        summary: Its summary section.
        cameras: The cameras the ``xr1.episode`` record names.
    """
    profile = reader.get_header().profile
    if profile != schemas.PROFILE:
        raise DataError(f"{path}: MCAP header profile is '{profile}', an episode's is '{schemas.PROFILE}'")
    stats = summary.statistics
    if stats is None:
        raise DataError(f"{path}: the MCAP summary has no statistics record; {REWRITE_HINT.format(path=path)}")
    chunks = summary.chunk_indexes
    if stats.message_count > 0 and not chunks:
        raise DataError(
            f"{path}: messages are not in chunks (indexed readers such as Foxglove's read 0 messages of it); "
            + REWRITE_HINT.format(path=path)
        )
    for chunk in chunks:
        if not chunk.message_index_offsets:
            raise DataError(f"{path}: a chunk has no message indexes; {REWRITE_HINT.format(path=path)}")
        if chunk.compression not in COMPRESSIONS:
            raise DataError(
                f"{path}: chunk compression '{chunk.compression}' is not one of none, lz4, zstd (the MCAP spec's)"
            )
    _check_metadata(path, summary)
    _check_channels(path, summary, cameras)


def _check_metadata(path: Path, summary: Summary) -> None:
    """Each record once, indexed, and ``xr1.episode`` before the first chunk of messages."""
    names = [m.name for m in summary.metadata_indexes]
    for record in (schemas.META_RECORD, schemas.RESULT_RECORD):
        if names.count(record) != 1:
            raise DataError(
                f"{path}: the summary indexes '{record}' metadata {names.count(record)} times (exactly once expected)"
            )
    start = next(m.offset for m in summary.metadata_indexes if m.name == schemas.META_RECORD)
    first_chunk = min((c.chunk_start_offset for c in summary.chunk_indexes), default=None)
    if first_chunk is not None and start > first_chunk:
        raise DataError(
            f"{path}: '{schemas.META_RECORD}' metadata is written after the messages (it must come first, "
            "so a reader of a partial file knows the episode)"
        )


def _check_channels(path: Path, summary: Summary, cameras: tuple[str, ...]) -> None:
    """Known topics have their message encoding and schema; one channel per topic; camera topics are cameras."""
    seen: set[str] = set()
    camera_topics = {schemas.camera_topic(c) for c in cameras}
    for channel in summary.channels.values():
        topic = channel.topic
        if topic in seen:
            raise DataError(f"{path}: two channels on topic '{topic}'")
        seen.add(topic)
        if topic.startswith(schemas.CAMERA_PREFIX):
            if topic not in camera_topics:
                raise DataError(f"{path}: topic '{topic}' is not a camera of the metadata: {', '.join(cameras)}")
            rule = IMAGE_RULE
        elif topic in CHANNEL_RULES:
            rule = CHANNEL_RULES[topic]
        else:
            continue  # other topics (diagnostics, logs) are allowed and ignored
        encoding, schema_name, schema_encoding = rule
        if channel.message_encoding != encoding:
            raise DataError(f"{path}: {topic} has message encoding '{channel.message_encoding}', expected '{encoding}'")
        schema = summary.schemas.get(channel.schema_id)
        if schema is None:
            raise DataError(f"{path}: {topic} has no schema (expected {schema_encoding} schema '{schema_name}')")
        if schema.name != schema_name or schema.encoding != schema_encoding:
            raise DataError(
                f"{path}: {topic} schema is {schema.encoding} '{schema.name}', expected {schema_encoding} "
                f"'{schema_name}'"
            )
        _check_schema_data(path, topic, schema)


def _check_schema_data(path: Path, topic: str, schema: Schema) -> None:
    """A protobuf schema is a FileDescriptorSet defining the message; a JSON schema is a JSON object."""
    import json

    try:
        if schema.encoding == _PROTOBUF:
            fds = FileDescriptorSet.FromString(schema.data)
            package, _, message = schema.name.rpartition(".")
            if not any(f.package == package and any(m.name == message for m in f.message_type) for f in fds.file):
                raise ValueError("message not defined")
        elif not isinstance(json.loads(schema.data), dict):
            raise ValueError("not an object")
    except Exception:  # noqa: BLE001 - any parse failure means the same thing here
        raise DataError(
            f"{path}: {topic} schema '{schema.name}' data is not a valid {schema.encoding} schema"
        ) from None


# -- message-level rules ---------------------------------------------------------------------------


def check_times(path: Path, topic: str, log: list[int], publish: list[int], stamped: list[int], fps: float) -> None:
    """Frame i's messages: log time within ``TOLERANCE_NS`` of i / fps, publish time = message timestamp = log time.

    Args:
        path: The episode file.
        topic: The topic the times belong to.
        log: Log times [ns] in time order, one per frame.
        publish: Publish times [ns], same order.
        stamped: The timestamps inside the messages [ns], same order.
        fps: The episode's frame rate [Hz].
    """
    for i, (t_log, t_pub, t_msg) in enumerate(zip(log, publish, stamped, strict=True)):
        nominal = schemas.frame_time_ns(i, fps)
        if abs(t_log - nominal) > TOLERANCE_NS:
            raise DataError(
                f"{path}: {topic} frame {i} has log time {t_log} ns, frame / fps is {nominal} ns "
                f"(1 us tolerance; timestamps are fixed, docs/episodes.md)"
            )
        if t_pub != t_log:
            raise DataError(f"{path}: {topic} frame {i} has publish time {t_pub} ns != log time {t_log} ns")
        if t_msg != t_log:
            raise DataError(f"{path}: {topic} frame {i} message timestamp {t_msg} ns != its log time {t_log} ns")


def jpeg_layout(data: bytes) -> tuple[int, int, int]:
    """(height, width, components) from a baseline or progressive JPEG's frame header, without decoding.

    Raises:
        ValueError: ``data`` is not a JPEG (the message says what it looks like instead).
    """
    if data[:8] == b"\x89PNG\r\n\x1a\n":
        raise ValueError("PNG bytes, not JPEG")
    if data[:3] != b"\xff\xd8\xff":
        raise ValueError("not JPEG bytes (no JPEG start marker)")
    i = 2
    while i + 4 <= len(data):
        if data[i] != 0xFF:
            raise ValueError("a corrupt JPEG header")
        marker = data[i + 1]
        if marker == 0xFF:  # fill byte
            i += 1
            continue
        length = int.from_bytes(data[i + 2 : i + 4], "big")
        # SOF0..SOF15 except DHT (C4), JPG (C8) and DAC (CC)
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
            if i + 10 > len(data):
                break
            height = int.from_bytes(data[i + 5 : i + 7], "big")
            width = int.from_bytes(data[i + 7 : i + 9], "big")
            return height, width, data[i + 9]
        i += 2 + length
    raise ValueError("a JPEG without a frame header")
