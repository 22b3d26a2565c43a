"""Write one episode as one MCAP file, crash-safely.

The file is written as ``<name>.mcap.part`` and renamed to ``<name>.mcap`` only by :meth:`EpisodeWriter.finish`.
Every ``chunk_seconds`` of recording [s] the open MCAP chunk is closed, written, flushed and fsync'ed, so a
crash (even ``kill -9``) loses at most that much; ``xr1 data recover`` salvages the rest of a ``.part`` file.
A write that fails (disk full, permission denied, read-only folder, a file in the way) raises a one-line
:class:`~xr1cli.errors.StorageError`; the ``.part`` keeps every frame up to the last chunk that reached the disk
(:attr:`EpisodeWriter.durable_frames`), or is removed when it holds none.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import threading
import uuid
from dataclasses import replace
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from mcap.writer import CompressionType, Writer

from xr1cli.data import schemas
from xr1cli.data.meta import EpisodeMeta
from xr1cli.errors import DataError, StorageError, XR1Error, writing

if TYPE_CHECKING:
    from xr1cli.robots.description import RobotDescription

log = logging.getLogger(__name__)
PART_SUFFIX = ".mcap.part"


def _require_finite(what: str, values: np.ndarray) -> None:
    if not np.all(np.isfinite(values)):
        raise DataError(f"{what} contains NaN or inf: {values}")


def encode_jpeg(image: np.ndarray, quality: int = 90) -> bytes:
    """(H, W, 3) uint8 RGB -> JPEG bytes."""
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(image, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise DataError(f"could not encode an image of shape {image.shape} as JPEG")
    return buf.tobytes()


class EpisodeWriter:
    """Writes an episode step by step. Use as a context manager; end with :meth:`finish` or :meth:`discard`.

    Leaving the ``with`` block without either (an exception, Ctrl-C) keeps the ``.part`` file, valid up to the
    last flushed chunk, and logs where it is (also in :attr:`partial_path`).
    """

    def __init__(
        self,
        out_dir: str | Path,
        meta: EpisodeMeta,
        *,
        name: str | None = None,
        jpeg_quality: int = 90,
        chunk_seconds: float = 1.0,
        require_robot: bool = True,
        robot: RobotDescription | None = None,
    ) -> None:
        """``require_robot``: a robot episode's embodiment must be a robot xr1 knows (checked at :meth:`open`, so
        a typo fails before any frame is recorded, not when training later refuses the data). Off for copies of
        episodes that exist already (recovery, import) and for tests of how readers treat unknown robots.

        ``robot``: the embodiment's description, already loaded (``load_robot(folder)``, a folder anywhere): the
        episode is checked against it (its name, its action layout, its cameras' roles) instead of being looked up
        on the robot search path. :meth:`for_robot` builds the metadata from it.

        Raises:
            DataError: ``meta`` does not match ``robot``.
        """
        self.out_dir = Path(out_dir)
        self.require_robot = require_robot
        self.robot = robot
        if robot is not None:
            meta = _matched(meta, robot, self.out_dir)
        if name is None:
            stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
            name = f"{meta.task}-{meta.embodiment}-s{meta.seed}-{stamp}-{uuid.uuid4().hex[:6]}"
        self.name = name
        self.meta = meta.check(str(self.out_dir / (name + PART_SUFFIX)))
        self.jpeg_quality = jpeg_quality
        self.frames_per_chunk = max(1, int(self.meta.fps * chunk_seconds))
        self.partial_path = self.out_dir / (name + PART_SUFFIX)
        self.final_path = self.out_dir / (name + ".mcap")
        self.n_frames = 0
        self.durable_frames = 0  # frames in chunks fsync'ed to disk: what a crash or a full disk keeps
        self._file = None
        self._mcap: Writer | None = None
        self._channels: dict[str, int] = {}
        self._shapes: dict[str, tuple[int, ...]] = {}
        self._done = False

    @classmethod
    def for_robot(
        cls,
        out_dir: str | Path,
        robot: RobotDescription,
        *,
        task: str,
        instruction: str,
        seed: int = 0,
        source: str = "policy",
        cameras: tuple[str, ...] | None = None,
        **options: Any,
    ) -> EpisodeWriter:
        """A writer for an episode of ``robot``: frame rate, state/action layout and camera roles from its
        description. ``cameras``: the ones recorded (default: all of the robot's); ``source``: ``scripted``,
        ``teleop`` or ``policy``; ``options``: the other keyword arguments of the constructor."""
        names = tuple(cameras) if cameras is not None else robot.camera_names
        meta = EpisodeMeta(
            embodiment=robot.name,
            task=task,
            instruction=instruction,
            seed=seed,
            fps=robot.control_hz,
            source=source,
            cameras=names,
            state_names=robot.state_names,
            action_names=robot.action_names,
        )
        return cls(out_dir, meta, robot=robot, **options)

    # -- lifecycle -------------------------------------------------------------------------------
    def open(self) -> EpisodeWriter:
        if self._file is not None:
            return self
        if self.require_robot and self.robot is None and not self.meta.is_human_video:
            from xr1cli.robots.description import ROBOT_PATH_HINT, robot_names

            if self.meta.embodiment not in robot_names():
                raise DataError(
                    f"{self.partial_path}: unknown embodiment '{self.meta.embodiment}' ({ROBOT_PATH_HINT}; "
                    "`xr1 robots list` shows them)"
                )
        if self.final_path.exists():
            raise DataError(f"{self.final_path}: an episode with this name exists already")
        if self.partial_path.exists():  # an earlier crash: never overwrite what could still be recovered
            raise DataError(
                f"{self.partial_path}: an unfinished episode with this name exists; "
                f"`xr1 data recover {self.partial_path}` or delete it"
            )
        with writing("creating the episode folder", self.out_dir):
            self.out_dir.mkdir(parents=True, exist_ok=True)
        with writing("creating episode", self.partial_path):
            self._file = open(self.partial_path, "wb")  # noqa: SIM115 - closed by finish/discard/__exit__
        try:
            self._start()
        except BaseException:
            self._abandon()  # not even the header reached the disk: nothing to recover
            raise
        return self

    def _start(self) -> None:
        assert self._file is not None
        # JPEG does not compress further; the joint streams are small. Chunks stay uncompressed (fast reads).
        self._mcap = Writer(self._file, chunk_size=32 * 2**20, compression=CompressionType.NONE)
        self._mcap.start(profile=schemas.PROFILE, library="xr1")
        image_schema = _register_protobuf(self._mcap, CompressedImage)
        tf_schema = _register_protobuf(self._mcap, FrameTransforms)
        vec_schema = self._mcap.register_schema(
            name=schemas.JOINT_VECTOR_SCHEMA_NAME,
            encoding="jsonschema",
            data=schemas.json_schema_bytes(),
        )
        for cam in self.meta.cameras:
            topic = schemas.camera_topic(cam)
            self._channels[topic] = self._mcap.register_channel(topic, "protobuf", image_schema)
        for topic in (schemas.STATE_TOPIC, schemas.ACTION_TOPIC):
            self._channels[topic] = self._mcap.register_channel(topic, "json", vec_schema)
        self._channels[schemas.TF_TOPIC] = self._mcap.register_channel(schemas.TF_TOPIC, "protobuf", tf_schema)
        self._mcap.add_metadata(schemas.META_RECORD, self.meta.start_record())
        self._sync()

    def __enter__(self) -> EpisodeWriter:
        return self.open()

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._done or self._file is None:
            return
        try:
            self._sync()
        except XR1Error:
            if exc is None:
                raise
            # already failing (the disk is full?): what reached the disk is what there is
        finally:
            with contextlib.suppress(OSError):
                self._file.close()
            self._done = True
        if self.durable_frames == 0 and isinstance(exc, StorageError):
            with contextlib.suppress(OSError):
                self.partial_path.unlink(missing_ok=True)  # a full disk left a header only: nothing to salvage
            return
        log.warning(
            "episode not finished (%s frames kept): partial file %s — salvage it with `xr1 data recover %s`",
            self.n_frames,
            self.partial_path,
            self.partial_path,
        )

    def finish(self, success: bool, note: str = "") -> Path:
        """Write the outcome and the summary, fsync, rename to ``<name>.mcap``; return that path."""
        self._require_open()
        assert self._mcap is not None and self._file is not None
        if self.n_frames == 0:
            raise DataError(f"{self.partial_path}: no frames recorded; discard() an empty episode instead")
        outcome = replace(self.meta, success=bool(success), n_frames=self.n_frames, note=note)
        with writing("finishing episode", self.partial_path):
            self._mcap.add_metadata(schemas.RESULT_RECORD, outcome.result_record())
            self._mcap.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
            os.replace(self.partial_path, self.final_path)
            _fsync_dir(self.out_dir)
        self._done = True
        return self.final_path

    def discard(self) -> None:
        """Close and delete the partial file."""
        if self._file is not None and not self._done:
            with contextlib.suppress(OSError):  # a full disk cannot flush the buffer: the file goes anyway
                self._file.close()
        self.partial_path.unlink(missing_ok=True)
        self._done = True

    def _abandon(self) -> None:
        """Opening failed half-way: close and remove the partial file, keeping the error that got here."""
        with contextlib.suppress(OSError):
            self.discard()

    # -- steps -----------------------------------------------------------------------------------
    def add_step(
        self,
        images: dict[str, np.ndarray | bytes],
        state: np.ndarray | None,
        action: np.ndarray | None,
        ee_poses: dict[str, np.ndarray] | None = None,
        phase: str | None = None,
    ) -> None:
        """Append frame ``n_frames`` at t = n_frames / fps.

        Args:
            images: camera -> (H, W, 3) uint8 RGB, one per camera of the metadata (or JPEG bytes, kept as is).
            state: (len(state_names),) float, or None for human video.
            action: (len(action_names),) float, or None for human video.
            ee_poses: arm -> (7,) world_T_ee, xyz [m] + quaternion wxyz; optional.
            phase: the phase label of this frame (a scripted expert's segment name) on ``/phase``; optional, but
                given on every frame or on none.
        """
        self._require_open()
        assert self._mcap is not None
        if set(images) != set(self.meta.cameras):
            raise DataError(f"{self.partial_path}: step gives cameras {sorted(images)}, expected {self.meta.cameras}")
        i, t_ns = self.n_frames, schemas.frame_time_ns(self.n_frames, self.meta.fps)
        vectors = {
            schemas.STATE_TOPIC: (state, self.meta.state_names),
            schemas.ACTION_TOPIC: (action, self.meta.action_names),
        }
        encoded: list[tuple[str, bytes]] = []
        for topic, (value, names) in vectors.items():
            if value is None:
                self._check_shape(topic, None)
                continue
            vec = np.asarray(value, dtype=np.float64).reshape(-1)
            if names and vec.shape[0] != len(names):
                raise DataError(f"{self.partial_path}: {topic} has {vec.shape[0]} values, names give {len(names)}")
            self._check_shape(topic, vec.shape)
            _require_finite(f"{self.partial_path}: {topic} at frame {i}", vec)
            encoded.append((topic, schemas.encode_vector(i, t_ns, vec)))
        for cam in self.meta.cameras:
            if isinstance(images[cam], bytes):  # already JPEG (recovery, imports): kept byte for byte
                encoded.append((schemas.camera_topic(cam), schemas.encode_image(t_ns, cam, images[cam])))
                continue
            img = np.asarray(images[cam])
            if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
                raise DataError(
                    f"{self.partial_path}: camera '{cam}' needs (H, W, 3) uint8, got {img.shape} {img.dtype}"
                )
            self._check_shape(cam, img.shape)
            jpeg = encode_jpeg(img, self.jpeg_quality)
            encoded.append((schemas.camera_topic(cam), schemas.encode_image(t_ns, cam, jpeg)))
        self._check_shape(schemas.PHASE_TOPIC, None if phase is None else ())
        if phase is not None:
            if not isinstance(phase, str):
                raise DataError(f"{self.partial_path}: phase at frame {i} must be a string, got {phase!r}")
            encoded.append((schemas.PHASE_TOPIC, schemas.encode_phase(i, t_ns, phase)))
            if schemas.PHASE_TOPIC not in self._channels:
                self._channels[schemas.PHASE_TOPIC] = self._phase_channel()
        if ee_poses:
            poses = {arm: np.asarray(p, dtype=np.float64).reshape(7) for arm, p in ee_poses.items()}
            for arm, p in poses.items():
                _require_finite(f"{self.partial_path}: ee pose of '{arm}' at frame {i}", p)
            encoded.append((schemas.TF_TOPIC, schemas.encode_tf(t_ns, poses)))
        with _sigint_deferred():  # a frame is all its messages or none (Ctrl-C once left /state without /action)
            for topic, data in encoded:
                self._mcap.add_message(self._channels[topic], log_time=t_ns, data=data, publish_time=t_ns, sequence=i)
            self.n_frames += 1
            if self.n_frames % self.frames_per_chunk == 0:
                self._sync()

    def add_observation(
        self, obs: object, state: np.ndarray | None, action: np.ndarray | None, phase: str | None = None
    ) -> None:
        """Append a step from an :class:`xr1cli.robots.interface.Observation` (images and ee poses)."""
        ee = getattr(obs, "ee_poses", None) or None
        self.add_step(obs.images, state, action, ee, phase)  # type: ignore[attr-defined]

    # -- internals -------------------------------------------------------------------------------
    def _phase_channel(self) -> int:
        """Registered on the first labelled frame: episodes without phases have no ``/phase`` channel at all."""
        assert self._mcap is not None
        schema = self._mcap.register_schema(
            name=schemas.PHASE_SCHEMA_NAME, encoding="jsonschema", data=schemas.json_schema_bytes(schemas.PHASE_SCHEMA)
        )
        return self._mcap.register_channel(schemas.PHASE_TOPIC, "json", schema)

    def _check_shape(self, key: str, shape: tuple[int, ...] | None) -> None:
        """Every frame of a stream has the shape of the first (None: the stream is absent)."""
        first = self._shapes.setdefault(key, shape)  # type: ignore[arg-type]
        if first != shape:
            raise DataError(
                f"{self.partial_path}: '{key}' changed shape from {first} to {shape} at frame {self.n_frames}"
            )

    def _sync(self) -> None:
        """Close the open chunk and make everything written so far durable."""
        assert self._mcap is not None and self._file is not None
        with writing("writing episode", self.partial_path):
            self._mcap.flush()
            os.fsync(self._file.fileno())
        self.durable_frames = self.n_frames

    def _require_open(self) -> None:
        if self._done:
            raise XR1Error(f"{self.partial_path}: episode writer is closed already")
        if self._file is None:
            self.open()


def _matched(meta: EpisodeMeta, robot: RobotDescription, out_dir: Path) -> EpisodeMeta:
    """``meta`` checked against ``robot``, with camera roles from its description where ``meta`` gives none."""
    where = f"{out_dir}: episode of robot '{robot.name}'"
    if meta.embodiment != robot.name:
        raise DataError(f"{where}: the metadata names embodiment '{meta.embodiment}'")
    if not meta.is_human_video and meta.action_names != robot.action_names:
        raise DataError(f"{where}: action names {list(meta.action_names)}, the robot's are {list(robot.action_names)}")
    if not meta.is_human_video and meta.state_names != robot.state_names:
        raise DataError(f"{where}: state names {list(meta.state_names)}, the robot's are {list(robot.state_names)}")
    known = {c.name: c.role for c in robot.cameras}
    unknown = [c for c in meta.cameras if c not in known]
    if unknown:
        raise DataError(f"{where}: unknown camera '{unknown[0]}' (the robot's: {', '.join(known) or 'none'})")
    if meta.camera_roles:
        return meta
    return replace(meta, camera_roles=tuple(known[c] for c in meta.cameras))


def _register_protobuf(writer: Writer, message_class: object) -> int:
    name, data = schemas.protobuf_schema(message_class)
    return writer.register_schema(name=name, encoding="protobuf", data=data)


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def _sigint_deferred():
    """Hold a SIGINT (Ctrl-C) that arrives inside the block until it ends, then act on it as the handler in place
    would (KeyboardInterrupt by default). Signals only reach the main thread; elsewhere this does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[tuple[int, object]] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append((signum, frame)))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.SIG_DFL if previous is None else previous)  # None: not set from Python
        if caught:
            if callable(previous):
                previous(*caught[0])
            elif previous == signal.SIG_DFL:
                raise KeyboardInterrupt
