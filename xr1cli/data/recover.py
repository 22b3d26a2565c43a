"""Salvage a partial (``.mcap.part``) or truncated episode into a valid one.

The file is read record by record, as far as it is intact; the frames complete at that point (every camera,
and state/action/tf/phase where the episode has them) are rewritten as a new episode whose outcome is
``success = false`` with a note saying it was recovered. JPEG payloads are copied byte for byte.

The original is then moved aside to ``<name>.salvaged`` (``x.mcap.part`` -> ``x.mcap.part.salvaged``): no longer
an episode or an unfinished one, so ``xr1 data validate`` stops reporting a recovery already done, while its
bytes are kept until the user deletes them.
"""

from __future__ import annotations

import os
import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mcap.records import Channel, Message, Metadata
from mcap.stream_reader import StreamReader

from xr1cli.data import schemas
from xr1cli.data.meta import EpisodeMeta
from xr1cli.data.reader import _READ_ERRORS
from xr1cli.data.writer import PART_SUFFIX, EpisodeWriter
from xr1cli.errors import DataError


@dataclass(frozen=True)
class Recovery:
    path: Path  # the new, valid episode
    n_frames: int  # frames salvaged
    reason: str  # where reading stopped
    original: Path  # where the damaged file was moved aside to


SALVAGED_SUFFIX = ".salvaged"


def default_output(path: Path) -> Path:
    """``x.mcap.part`` -> ``x.mcap``; ``x.mcap`` -> ``x.recovered.mcap``."""
    if path.name.endswith(PART_SUFFIX):
        return path.with_name(path.name.removesuffix(PART_SUFFIX) + ".mcap")
    return path.with_name(path.name.removesuffix(".mcap") + ".recovered.mcap")


def _scan(path: Path) -> tuple[dict[str, dict[str, str]], dict[str, dict[int, bytes]], str]:
    """Metadata records and messages by topic and log time [ns], as far as the file is readable, and why it ended."""
    records: dict[str, dict[str, str]] = {}
    messages: dict[str, dict[int, bytes]] = {}
    channels: dict[int, str] = {}
    reason = "the file ended cleanly"
    with open(path, "rb") as f:
        reader = StreamReader(f, record_size_limit=2**30)
        try:
            for record in reader.records:
                if isinstance(record, Metadata):
                    records[record.name] = record.metadata
                elif isinstance(record, Channel):
                    channels[record.id] = record.topic
                elif isinstance(record, Message) and record.channel_id in channels:
                    messages.setdefault(channels[record.channel_id], {})[record.log_time] = record.data
        except _READ_ERRORS as e:
            size = path.stat().st_size
            reason = f"readable up to byte {f.tell()} of {size}, no summary ({type(e).__name__})"
    if not channels and not records:
        raise DataError(f"{path}: not an MCAP file, or nothing in it can be read")
    return records, messages, reason


def recover_episode(path: str | Path, out: str | Path | None = None) -> Recovery:
    """Rewrite the readable part of ``path`` as a valid episode at ``out`` (default: :func:`default_output`)."""
    path = Path(path)
    aside = path.with_name(path.name + SALVAGED_SUFFIX)
    if not path.is_file() and aside.is_file():
        raise DataError(f"{path}: recovered already (the original is kept as {aside})")
    if not path.is_file():
        raise DataError(f"{path}: no such file")
    out = Path(out) if out is not None else default_output(path)
    if out.exists():
        raise DataError(f"{out}: exists already; choose another --out")
    records, messages, reason = _scan(path)
    if schemas.META_RECORD not in records:
        raise DataError(f"{path}: no '{schemas.META_RECORD}' metadata to rebuild an episode from ({reason})")
    try:
        meta = EpisodeMeta.from_records(records[schemas.META_RECORD], None).check(str(path))
    except (KeyError, ValueError, TypeError) as e:
        raise DataError(f"{path}: malformed episode metadata ({type(e).__name__}: {e})") from None

    # Frames are identified by their fixed timestamps i / fps.
    messages = {
        topic: {round(t_ns * meta.fps / 1e9): data for t_ns, data in by_time.items()}
        for topic, by_time in messages.items()
    }
    cams = [schemas.camera_topic(c) for c in meta.cameras]
    streams = (schemas.STATE_TOPIC, schemas.ACTION_TOPIC, schemas.TF_TOPIC, schemas.PHASE_TOPIC)
    optional = [t for t in streams if messages.get(t)]
    n = 0
    while all(n in messages.get(t, {}) for t in cams + optional):
        n += 1

    if n == 0:
        raise DataError(f"{path}: no complete frame to salvage ({reason})")
    # A temporary name: the output must not reuse (and truncate) the .part being salvaged.
    name = f"{out.name.removesuffix('.mcap')}.recovering-{uuid.uuid4().hex[:8]}"
    note = f"recovered from {path.name}: {n} complete frames kept; {reason}; outcome unknown"
    with EpisodeWriter(out.parent, meta, name=name, require_robot=False) as w:
        try:
            for i in range(n):
                images = {c: schemas.decode_image(messages[schemas.camera_topic(c)][i])[1] for c in meta.cameras}
                state = _vector(messages, schemas.STATE_TOPIC, i)
                action = _vector(messages, schemas.ACTION_TOPIC, i)
                tf = schemas.decode_tf(messages[schemas.TF_TOPIC][i])[1] if schemas.TF_TOPIC in optional else None
                phase = (
                    schemas.decode_phase(messages[schemas.PHASE_TOPIC][i])[1]
                    if schemas.PHASE_TOPIC in optional
                    else None
                )
                w.add_step(images, state, action, tf, phase)
        except (*_READ_ERRORS, DataError) as e:
            w.discard()
            raise DataError(f"{path}: frame {i} cannot be salvaged ({e})") from None
        tmp = w.finish(success=False, note=note)
    os.replace(tmp, out)
    os.replace(path, aside)  # after the recovered episode is in place: a crash in between keeps both
    return Recovery(out, n, reason, aside)


def _vector(messages: dict[str, dict[int, bytes]], topic: str, frame: int) -> np.ndarray | None:
    if not messages.get(topic):
        return None
    return np.array(schemas.decode_vector(messages[topic][frame])[1])
