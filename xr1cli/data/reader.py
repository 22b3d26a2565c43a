"""Read and check one episode MCAP. Every problem becomes one :class:`DataError` line naming the file."""

from __future__ import annotations

import contextlib
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from google.protobuf.message import DecodeError
from mcap.exceptions import McapError
from mcap.reader import SeekingReader, make_reader
from mcap.summary import Summary

from xr1cli.data import rules, schemas
from xr1cli.data.meta import EpisodeMeta
from xr1cli.errors import DataError


@dataclass
class Episode:
    """One episode in memory. Images stay JPEG until :meth:`frames` decodes them."""

    path: Path
    meta: EpisodeMeta
    timestamps: np.ndarray  # (T,) [s], frame i at i / fps
    states: np.ndarray  # (T, D_state) float64; D_state = 0 for human video
    actions: np.ndarray  # (T, D_action) float64; D_action = 0 for human video
    ee_poses: dict[str, np.ndarray] = field(default_factory=dict)  # arm -> (T, 7) world_T_ee xyz + wxyz
    jpeg: dict[str, list[bytes]] = field(default_factory=dict)  # camera -> T JPEG images
    phases: list[str] = field(default_factory=list)  # T phase labels (/phase), or [] where the episode has none

    @property
    def n_frames(self) -> int:
        return int(self.timestamps.shape[0])

    @property
    def has_actions(self) -> bool:
        return self.actions.shape[1] > 0

    def frames(self, camera: str) -> np.ndarray:
        """(T, H, W, 3) uint8 RGB frames of one camera, decoded from JPEG."""
        if camera not in self.jpeg:
            raise DataError(f"{self.path}: no camera '{camera}'. Valid: {', '.join(self.meta.cameras)}")
        return np.stack([decode_jpeg(b, f"{self.path} /camera/{camera}") for b in self.jpeg[camera]])


def decode_jpeg(data: bytes, where: str = "image") -> np.ndarray:
    """JPEG bytes -> (H, W, 3) uint8 RGB."""
    if _IMREAD_RGB is not None:  # OpenCV >= 4.10 decodes straight to RGB
        img = cv2.imdecode(np.frombuffer(data, np.uint8), _IMREAD_RGB)
    else:
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        img = None if img is None else cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    if img is None:
        raise DataError(f"{where}: an image is not a valid JPEG")
    return img


_IMREAD_RGB = getattr(cv2, "IMREAD_COLOR_RGB", None)


# Corrupt input surfaces as any of these from mcap, struct, protobuf or json.
_READ_ERRORS = (
    McapError, struct.error, DecodeError, ValueError, KeyError, IndexError, EOFError, UnicodeDecodeError, OverflowError,
)  # fmt: skip


@contextlib.contextmanager
def _opened(path: Path, validate_crcs: bool = False) -> Iterator[tuple[SeekingReader, Summary]]:
    """Open an episode for indexed reading; a file without a summary (truncated, unfinished) is refused."""
    if not path.is_file():
        raise DataError(f"{path}: no such file")
    with open(path, "rb") as f:
        try:
            reader = make_reader(f, validate_crcs=validate_crcs)
        except _READ_ERRORS:
            raise DataError(f"{path}: not an MCAP file") from None
        assert isinstance(reader, SeekingReader)
        try:
            summary = reader.get_summary()
        except _READ_ERRORS:
            summary = None
        if summary is None:
            raise DataError(
                f"{path}: truncated or unfinished MCAP (no summary); salvage it with `xr1 data recover {path}`"
            )
        yield reader, summary


def _read_meta(path: Path, reader: SeekingReader, summary: Summary) -> EpisodeMeta:
    """The two metadata records, parsed and checked, then the file-level rules (``rules.check_file``)."""
    records: dict[str, dict[str, str]] = {}
    try:
        for m in reader.iter_metadata():
            records[m.name] = m.metadata
    except _READ_ERRORS as e:
        raise DataError(f"{path}: corrupt metadata ({type(e).__name__})") from None
    if schemas.META_RECORD not in records:
        raise DataError(f"{path}: missing '{schemas.META_RECORD}' metadata (not an xr1 episode)")
    if schemas.RESULT_RECORD not in records:
        raise DataError(f"{path}: missing '{schemas.RESULT_RECORD}' metadata (unfinished episode)")
    try:
        meta = EpisodeMeta.from_records(records[schemas.META_RECORD], records[schemas.RESULT_RECORD])
    except (KeyError, ValueError, TypeError) as e:
        raise DataError(f"{path}: malformed episode metadata ({type(e).__name__}: {e})") from None
    if meta.format_version > schemas.FORMAT_VERSION:
        raise DataError(f"{path}: format_version {meta.format_version} is newer than this xr1 reads")
    meta = meta.check(str(path))
    try:
        rules.check_file(path, reader, summary, meta.cameras)
    except _READ_ERRORS as e:
        raise DataError(f"{path}: corrupt MCAP header or summary ({type(e).__name__})") from None
    return meta


def _check_counts(path: Path, meta: EpisodeMeta, counts: dict[str, int]) -> None:
    """Every stream has n_frames messages (optional ones: 0 or n_frames): the first thing a count mismatch shows."""
    t = meta.n_frames
    for cam in meta.cameras:
        n = counts.get(schemas.camera_topic(cam), 0)
        if n != t:
            raise DataError(f"{path}: camera '{cam}' has {n} images, n_frames is {t}")
    for topic in (schemas.STATE_TOPIC, schemas.ACTION_TOPIC):
        n = counts.get(topic, 0)
        if meta.is_human_video and n:
            raise DataError(f"{path}: a human-video episode must not have {topic} messages")
        if not meta.is_human_video and n != t:
            raise DataError(f"{path}: {topic} has {n} messages, n_frames is {t}")
    for topic in (schemas.TF_TOPIC, schemas.PHASE_TOPIC):
        n = counts.get(topic, 0)
        if n not in (0, t):
            raise DataError(f"{path}: {topic} has {n} messages, n_frames is {t} (a frame's message is missing)")


def inspect_episode(path: str | Path) -> tuple[EpisodeMeta, dict[str, int]]:
    """Metadata and per-topic message counts from the MCAP summary alone (no message is read)."""
    path = Path(path)
    with _opened(path) as (reader, summary):
        meta = _read_meta(path, reader, summary)
        try:
            assert summary.statistics is not None  # rules.check_file requires it
            counts = {
                ch.topic: summary.statistics.channel_message_counts.get(ch_id, 0)
                for ch_id, ch in summary.channels.items()
            }
        except _READ_ERRORS as e:
            raise DataError(f"{path}: corrupt MCAP summary ({type(e).__name__})") from None
    _check_counts(path, meta, counts)
    return meta, counts


# A message as read: (log time [ns], publish time [ns], payload)
_Raw = tuple[int, int, bytes]


def read_episode(path: str | Path, *, images: bool = True) -> Episode:
    """Read and check a whole episode (``images=False`` skips the camera payloads, e.g. for statistics)."""
    path = Path(path)
    with _opened(path, validate_crcs=True) as (reader, summary):
        meta = _read_meta(path, reader, summary)
        topics = [schemas.STATE_TOPIC, schemas.ACTION_TOPIC, schemas.TF_TOPIC, schemas.PHASE_TOPIC]
        if images:
            topics += [schemas.camera_topic(c) for c in meta.cameras]
        raw: dict[str, list[_Raw]] = {topic: [] for topic in topics}
        try:
            # File order, then a stable sort by log time per topic: far cheaper than the reader's chunk merge.
            for _, channel, message in reader.iter_messages(topics=topics, log_time_order=False):
                raw[channel.topic].append((message.log_time, message.publish_time, message.data))
        except _READ_ERRORS as e:
            raise DataError(f"{path}: corrupt message data ({type(e).__name__})") from None
    for rows in raw.values():
        rows.sort(key=lambda r: r[0])
    counts = {topic: len(rows) for topic, rows in raw.items()}
    if not images:  # the cameras were not read: their counts are checked by inspect_episode
        counts |= {schemas.camera_topic(c): meta.n_frames for c in meta.cameras}
    _check_counts(path, meta, counts)
    try:
        vectors = {
            topic: _vectors(path, topic, raw[topic], meta) for topic in (schemas.STATE_TOPIC, schemas.ACTION_TOPIC)
        }
        ee = _poses(path, raw[schemas.TF_TOPIC], meta)
        phases = _phases(path, raw[schemas.PHASE_TOPIC], meta)
        jpeg = {c: _images(path, c, raw[schemas.camera_topic(c)], meta) for c in meta.cameras} if images else {}
    except _READ_ERRORS as e:
        raise DataError(f"{path}: corrupt message data ({type(e).__name__}: {e})") from None
    states = _as_matrix(path, schemas.STATE_TOPIC, vectors[schemas.STATE_TOPIC], meta.state_names, meta)
    actions = _as_matrix(path, schemas.ACTION_TOPIC, vectors[schemas.ACTION_TOPIC], meta.action_names, meta)
    t = meta.n_frames
    return Episode(path, meta, np.arange(t) / meta.fps, states, actions, ee, jpeg, phases)


def _times(path: Path, topic: str, rows: list[_Raw], stamps: list[int], meta: EpisodeMeta) -> None:
    rules.check_times(path, topic, [r[0] for r in rows], [r[1] for r in rows], stamps, meta.fps)


def _vectors(path: Path, topic: str, rows: list[_Raw], meta: EpisodeMeta) -> list[list[float]]:
    decoded = [schemas.parse_vector(data) for _, _, data in rows]
    if [f for f, _, _ in decoded] != list(range(len(decoded))):
        raise DataError(f"{path}: {topic} frame numbers are not 0..{len(decoded) - 1} in time order")
    _times(path, topic, rows, [ts for _, ts, _ in decoded], meta)
    return [pos for _, _, pos in decoded]


def _phases(path: Path, rows: list[_Raw], meta: EpisodeMeta) -> list[str]:
    decoded = [schemas.parse_phase(data) for _, _, data in rows]
    if decoded and [f for f, _, _ in decoded] != list(range(meta.n_frames)):
        raise DataError(f"{path}: /phase frame numbers are not 0..{meta.n_frames - 1} in time order")
    _times(path, schemas.PHASE_TOPIC, rows, [ts for _, ts, _ in decoded], meta)
    return [p for _, _, p in decoded]


def _images(path: Path, camera: str, rows: list[_Raw], meta: EpisodeMeta) -> list[bytes]:
    topic, out, stamps = schemas.camera_topic(camera), [], []
    for i, (_, _, data) in enumerate(rows):
        t_ns, frame_id, fmt, jpeg = schemas.parse_image(data)
        if frame_id != camera:
            raise DataError(f"{path}: {topic} frame {i} has frame_id '{frame_id}', expected the camera name '{camera}'")
        if fmt != "jpeg":
            raise DataError(f"{path}: {topic} frame {i} has format '{fmt}', expected 'jpeg'")
        if jpeg[:3] != b"\xff\xd8\xff":
            kind = "PNG bytes" if jpeg[:4] == b"\x89PNG" else "not JPEG bytes"
            raise DataError(f"{path}: {topic} frame {i} is labelled jpeg but holds {kind}")
        out.append(jpeg)
        stamps.append(t_ns)
    _times(path, topic, rows, stamps, meta)
    return out


def _poses(path: Path, rows: list[_Raw], meta: EpisodeMeta) -> dict[str, np.ndarray]:
    """arm -> (T, 7) world_T_ee; every message has the same arms, parent ``world``, child ``<arm>/ee``."""
    poses: dict[str, list[np.ndarray]] = {}
    stamps: list[int] = []
    arms: list[str] | None = None
    for i, (log_time, _, data) in enumerate(rows):
        transforms = schemas.parse_tf(data)
        names = []
        for t_ns, parent, child, pose in transforms:
            arm = child.removesuffix(schemas.EE_SUFFIX)
            if parent != schemas.WORLD_FRAME or not child.endswith(schemas.EE_SUFFIX) or not arm:
                raise DataError(
                    f"{path}: /tf frame {i} has a transform '{parent}' -> '{child}', expected "
                    f"'{schemas.WORLD_FRAME}' -> '<arm>{schemas.EE_SUFFIX}'"
                )
            if t_ns != log_time:
                raise DataError(f"{path}: /tf frame {i} transform timestamp {t_ns} ns != its log time {log_time} ns")
            if not np.all(np.isfinite(pose)):
                raise DataError(f"{path}: /tf pose of '{arm}' contains NaN or inf (frame {i})")
            names.append(arm)
            poses.setdefault(arm, []).append(pose)
        if arms is None:
            arms = names
        if sorted(names) != sorted(arms) or len(set(names)) != len(names):
            raise DataError(f"{path}: /tf frame {i} has arms {names}, frame 0 has {arms} (the same arms every frame)")
        stamps.append(log_time)
    _times(path, schemas.TF_TOPIC, rows, stamps, meta)
    return {arm: np.stack(p) for arm, p in poses.items()}


def read_jpeg(path: str | Path, cameras: tuple[str, ...] | list[str]) -> dict[str, list[bytes]]:
    """Only the JPEG payloads of some cameras (checked in ``read_episode`` already): camera -> T images."""
    path = Path(path)
    timed: dict[str, list[tuple[int, bytes]]] = {c: [] for c in cameras}
    topics = [schemas.camera_topic(c) for c in cameras]
    with _opened(path, validate_crcs=True) as (reader, _):
        try:
            # File order, then a sort by log time: much cheaper than the reader's merge of all chunks.
            for _, channel, message in reader.iter_messages(topics=topics, log_time_order=False):
                timed[channel.topic.removeprefix(schemas.CAMERA_PREFIX)].append(
                    (message.log_time, schemas.decode_image(message.data)[1])
                )
        except _READ_ERRORS as e:
            raise DataError(f"{path}: corrupt message data ({type(e).__name__})") from None
    return {c: [data for _, data in sorted(rows, key=lambda r: r[0])] for c, rows in timed.items()}


def _as_matrix(
    path: Path, topic: str, rows: list[list[float]], names: tuple[str, ...], meta: EpisodeMeta
) -> np.ndarray:
    """Rows of one joint stream -> (T, D) float64, checked against the metadata."""
    if not rows:
        if names:
            raise DataError(f"{path}: {topic} has no messages, but the metadata names {len(names)} values")
        return np.zeros((meta.n_frames, 0))
    dims = {len(r) for r in rows}
    if len(dims) != 1:
        raise DataError(f"{path}: {topic} vectors have mismatched dimensions {sorted(dims)}")
    if names and len(rows[0]) != len(names):
        raise DataError(f"{path}: {topic} has {len(rows[0])} values per frame, the metadata names {len(names)}")
    mat = np.asarray(rows, dtype=np.float64)
    if not np.all(np.isfinite(mat)):
        frame = int(np.argwhere(~np.isfinite(mat))[0, 0])
        raise DataError(f"{path}: {topic} contains NaN or inf (first at frame {frame})")
    return mat
