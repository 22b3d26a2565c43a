"""Read and check one episode MCAP. Every problem becomes one :class:`DataError` line naming the file."""

from __future__ import annotations

import contextlib
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import cv2
import numpy as np
from google.protobuf.message import DecodeError
from mcap.exceptions import McapError
from mcap.reader import SeekingReader, make_reader

from xr1cli.data import schemas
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
_READ_ERRORS = (McapError, struct.error, DecodeError, ValueError, KeyError, IndexError, EOFError, UnicodeDecodeError)


@contextlib.contextmanager
def _opened(path: Path, validate_crcs: bool = False) -> Iterator[tuple[SeekingReader, IO[bytes]]]:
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
        yield reader, f


def _read_meta(path: Path, reader: SeekingReader) -> EpisodeMeta:
    records = {m.name: m.metadata for m in reader.iter_metadata()}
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
    return meta.check(str(path))


def inspect_episode(path: str | Path) -> tuple[EpisodeMeta, dict[str, int]]:
    """Metadata and per-topic message counts from the MCAP summary alone (no message is read)."""
    path = Path(path)
    with _opened(path) as (reader, _):
        try:
            summary = reader.get_summary()
            assert summary is not None
            meta = _read_meta(path, reader)
            counts = {
                ch.topic: summary.statistics.channel_message_counts.get(ch_id, 0) if summary.statistics else 0
                for ch_id, ch in summary.channels.items()
            }
        except _READ_ERRORS as e:
            raise DataError(f"{path}: corrupt MCAP summary ({type(e).__name__})") from None
    for cam in meta.cameras:
        if counts.get(schemas.camera_topic(cam), 0) != meta.n_frames:
            raise DataError(
                f"{path}: camera '{cam}' has {counts.get(schemas.camera_topic(cam), 0)} images, "
                f"n_frames is {meta.n_frames}"
            )
    return meta, counts


def read_episode(path: str | Path, *, images: bool = True) -> Episode:
    """Read and check a whole episode (``images=False`` skips the camera payloads, e.g. for statistics)."""
    path = Path(path)
    with _opened(path, validate_crcs=True) as (reader, _):
        meta = _read_meta(path, reader)
        topics = [schemas.STATE_TOPIC, schemas.ACTION_TOPIC, schemas.TF_TOPIC, schemas.PHASE_TOPIC]
        if images:
            topics += [schemas.camera_topic(c) for c in meta.cameras]
        raw: dict[str, list[tuple[int, bytes]]] = {topic: [] for topic in topics}
        try:
            # File order, then a stable sort by log time per topic: far cheaper than the reader's chunk merge.
            for _, channel, message in reader.iter_messages(topics=topics, log_time_order=False):
                raw[channel.topic].append((message.log_time, message.data))
        except _READ_ERRORS as e:
            raise DataError(f"{path}: corrupt message data ({type(e).__name__})") from None
    for rows in raw.values():
        rows.sort(key=lambda r: r[0])
    t = meta.n_frames
    expected = np.array([schemas.frame_time_ns(i, meta.fps) for i in range(t)], dtype=np.int64)
    for topic, rows in raw.items():
        times = np.array([r[0] for r in rows], dtype=np.int64)
        # 1 us of slack for writers that round i / fps differently
        if len(times) > t or np.any(np.abs(times - expected[: len(times)]) > 1000):
            raise DataError(f"{path}: {topic} log times are not frame / fps (fixed timestamps, docs/episodes.md)")
    try:
        vectors: dict[str, list[list[float]]] = {}
        for topic in (schemas.STATE_TOPIC, schemas.ACTION_TOPIC):
            decoded = [schemas.decode_vector(data) for _, data in raw[topic]]
            if [f for f, _ in decoded] != list(range(len(decoded))):
                raise DataError(f"{path}: {topic} frame numbers are not 0..{len(decoded) - 1} in time order")
            vectors[topic] = [pos for _, pos in decoded]
        poses: dict[str, list[np.ndarray]] = {}
        for _, data in raw[schemas.TF_TOPIC]:
            for arm, pose in schemas.decode_tf(data)[1].items():
                poses.setdefault(arm, []).append(pose)
        n_tf = len(raw[schemas.TF_TOPIC])
        phased = [schemas.decode_phase(data) for _, data in raw[schemas.PHASE_TOPIC]]
        jpeg = (
            {c: [schemas.decode_image(d)[1] for _, d in raw[schemas.camera_topic(c)]] for c in meta.cameras}
            if images
            else {}
        )
    except _READ_ERRORS as e:
        raise DataError(f"{path}: corrupt message data ({type(e).__name__}: {e})") from None
    states = _as_matrix(path, schemas.STATE_TOPIC, vectors[schemas.STATE_TOPIC], meta.state_names, meta)
    actions = _as_matrix(path, schemas.ACTION_TOPIC, vectors[schemas.ACTION_TOPIC], meta.action_names, meta)
    for cam, frames in jpeg.items():
        if len(frames) != t:
            raise DataError(f"{path}: camera '{cam}' has {len(frames)} images, n_frames is {t}")
    ee = {arm: np.stack(p) for arm, p in poses.items()}
    if ee and (n_tf != t or any(p.shape[0] != t for p in ee.values())):
        raise DataError(f"{path}: /tf has {n_tf} messages (or an arm is missing in some), n_frames is {t}")
    for arm, p in ee.items():
        if not np.all(np.isfinite(p)):
            raise DataError(f"{path}: /tf pose of '{arm}' contains NaN or inf")
    if phased and [f for f, _ in phased] != list(range(t)):
        raise DataError(f"{path}: /phase has {len(phased)} messages (frames 0..{t - 1} in order expected)")
    phases = [p for _, p in phased]
    return Episode(path, meta, np.arange(t) / meta.fps, states, actions, ee, jpeg, phases)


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
    if meta.is_human_video:
        raise DataError(f"{path}: a human-video episode must not have {topic} messages")
    if len(rows) != meta.n_frames:
        raise DataError(f"{path}: {topic} has {len(rows)} messages, n_frames is {meta.n_frames}")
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
