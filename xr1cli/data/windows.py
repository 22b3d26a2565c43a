"""Training windows: a torch dataset of (episode, t) samples and the batch dict every training stage uses.

Batch (from :func:`collate_windows`), with B samples, K = ``max_cameras`` slots, H x W = ``image_size``:

- ``image_t`` (B, K, 3, H, W) float32 in [-1, 1]: frame t; ``image_h`` the same for frame t + gap (clamped to the
  last frame; gap = ``frame_gap_s``, or ``human_frame_gap_s`` for human video, in frames at the episode's fps).
  Only the keys of :attr:`WindowDataset.images` (both by default).
- ``camera_mask`` (B, K) bool: slot holds a camera (a missing camera is an all-zero image, masked);
  ``camera_is_wrist`` (B, K) bool. Slots are fixed per embodiment: external cameras first, then wrist cameras,
  in description order (see :func:`embodiment_slots`); a camera one episode lacks is a masked zero slot.
- ``state`` (B, max_dim) float32 normalized, zero-padded; ``actions`` (B, chunk, max_dim) a_t .. a_{t+chunk-1}
  normalized, zero past the episode end and past the embodiment's dimension; ``action_time_mask`` (B, chunk)
  bool; ``dim_mask`` (B, max_dim) bool: the action's dims; ``state_mask`` (B, max_dim) bool: the state's (a
  data-only robot's state may be longer or shorter than its action); ``has_actions`` (B,) bool (False for human
  video: state/actions zero, both masks all False).
- ``instruction`` list[str]; ``embodiment`` list[str]; ``dataset`` (B,) int64: index of the mixed dataset.

An episode's JPEG payloads are read once and kept compressed in an LRU cache bounded by ``cache_bytes`` (one per
process, shared by the folders of a mix; each DataLoader worker holds its own); a window decodes only its frames,
resized to ``image_size``. Resizing, camera
slots and masks, image conversion, state normalization and padding are :mod:`xr1cli.data.preprocess`, which
inference (``xr1cli/policy.py``) uses too; :meth:`WindowDataset.robots` is the layout a checkpoint stores for it.
"""

from __future__ import annotations

import logging
import math
from collections import OrderedDict
from collections.abc import Callable, Hashable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from xr1cli.data.dataset import DatasetIndex, EpisodeInfo, index_dataset, validate_episode
from xr1cli.data.mixing import MixedWindows
from xr1cli.data.preprocess import (
    camera_mask,
    described_layout,
    dim_mask,
    fit_frame,
    image_tensor,
    slot_frames,
    state_features,
    wrist_mask,
)
from xr1cli.data.reader import decode_jpeg, read_episode, read_jpeg
from xr1cli.data.stats import DatasetStats, dataset_stats
from xr1cli.errors import DataError, UsageError, XR1Error
from xr1cli.sample_layout import CHUNK, FRAME_GAP_S, HUMAN_FRAME_GAP_S, MAX_CAMERAS, MAX_DIM

log = logging.getLogger(__name__)
IMAGE_KEYS = ("image_t", "image_h")


@dataclass(frozen=True)
class WindowConfig:
    chunk: int = CHUNK  # actions per sample
    frame_gap_s: float = FRAME_GAP_S  # time between image_t and image_h (robot episodes) [s]
    human_frame_gap_s: float = HUMAN_FRAME_GAP_S  # the same for human video [s]
    image_size: tuple[int, int] = (96, 96)  # (H, W) [px]
    max_dim: int = MAX_DIM  # state/action padding
    max_cameras: int = MAX_CAMERAS  # camera slots K
    cache_bytes: int = 4 << 30  # compressed-image cache per process [bytes]: 1,080 episodes of 2-3 cameras ~ 1.7 GB
    decode_threads: int = 2  # threads decoding one episode's JPEGs

    def gap_frames(self, fps: float, human_video: bool = False) -> int:
        """The gap between image_t and image_h in frames of an episode at ``fps`` [Hz], rounded half up."""
        return math.floor((self.human_frame_gap_s if human_video else self.frame_gap_s) * fps + 0.5)


class FrameCache:
    """LRU of episodes' compressed images: key -> one list of JPEG payloads per present camera, bounded by bytes.

    Compressed, because a cross-embodiment mix does not fit decoded: 1,080 episodes here are ~25 GB as 96-px uint8
    frames but ~1.7 GB as JPEG, so the whole mix stays cached and a window decodes only its own frames (4 JPEGs for
    two cameras, ~0.17 ms each here: ~2.5 % of a stage-3 step at batch 16). One cache serves every dataset of a mix (:func:`mix_datasets`), so
    ``cache_bytes`` bounds the process, not each folder. Always keeps the most recent entry."""

    def __init__(self, max_bytes: int) -> None:
        self.max_bytes = max_bytes
        self._items: OrderedDict[Hashable, tuple[list[list[bytes]], int]] = OrderedDict()
        self.nbytes = 0
        self.misses = 0

    def get(self, key: Hashable, load: Callable[[], list[list[bytes]]]) -> list[list[bytes]]:
        if key in self._items:
            self._items.move_to_end(key)
            return self._items[key][0]
        self.misses += 1
        value = load()
        size = sum(len(b) for cam in value for b in cam)
        self._items[key] = (value, size)
        self.nbytes += size
        while self.nbytes > self.max_bytes and len(self._items) > 1:
            _, (_, old) = self._items.popitem(last=False)
            self.nbytes -= old
        return value


@dataclass
class _Episode:
    info: EpisodeInfo
    slots: tuple[str, ...]  # the embodiment's camera per slot (len <= K), external first then wrist
    present: np.ndarray  # (K,) bool: the slot's camera is in this episode (else a masked zero image)
    wrist: np.ndarray  # (K,) bool
    state: np.ndarray  # (T, max_dim) float32, normalized, zero-padded
    actions: np.ndarray  # (T, max_dim) float32, normalized, zero-padded
    dim: int  # action dimension (0: human video)
    state_dim: int  # state dimension (0: human video); a data-only robot's may differ from the action's
    gap: int
    phases: tuple[str, ...] = ()  # (T,) /phase labels, or () where unknown

    def __post_init__(self) -> None:
        # the present cameras' names in slot order: the columns of the cached JPEG lists, named by every decode
        self.cameras = tuple(c for k, c in enumerate(self.slots) if self.present[k])


def embodiment_slots(infos: list[EpisodeInfo], max_cameras: int) -> dict[str, tuple[tuple[str, bool], ...]]:
    """embodiment -> ((camera, is_wrist) per slot): external cameras first, then wrist cameras.

    The order is the robot description's where the robot is known, else the order the episodes name them.
    Human video: its one camera in slot 0, external.
    """
    from xr1cli.robots.description import load_robot, robot_names

    known = set(robot_names())
    out: dict[str, tuple[tuple[str, bool], ...]] = {}
    seen: dict[str, dict[str, bool]] = {}
    for info in infos:
        meta = info.meta
        if meta.is_human_video:
            seen.setdefault(meta.embodiment, {}).setdefault(meta.cameras[0], False)
            continue
        cams = seen.setdefault(meta.embodiment, {})
        for c in meta.cameras:
            cams.setdefault(c, meta.role(c) == "wrist")
    for emb, cams in seen.items():
        order = list(cams)
        if emb in known:
            try:
                desc_order = [c.name for c in load_robot(emb).cameras]
                order = [c for c in desc_order if c in cams] + [c for c in cams if c not in desc_order]
            except XR1Error:
                pass  # an invalid description: keep the episodes' order
        slots = [(c, False) for c in order if not cams[c]] + [(c, True) for c in order if cams[c]]
        if len(slots) > max_cameras:
            names = ", ".join(c for c, _ in slots)
            raise UsageError(f"embodiment '{emb}' has {len(slots)} cameras ({names}), but max_cameras is {max_cameras}")
        out[emb] = tuple(slots)
    return out


def no_valid_episodes(root: Path, reasons: list[str], of: str = "") -> DataError:
    """One line for a folder with nothing to train on: each invalid file with the validator's reason (first 3)."""
    what = f"no valid episode{' of ' + of if of else ''} to train on"
    if not reasons:
        return DataError(f"{root}: {what}")
    more = f"; and {len(reasons) - 3} more (`xr1 data validate {root}`)" if len(reasons) > 3 else ""
    n = len(reasons)
    return DataError(f"{root}: {what}: {n} invalid episode file{'' if n == 1 else 's'}: {'; '.join(reasons[:3])}{more}")


def _invalid_reasons(paths: list[Path], embodiment_check: bool) -> list[str]:
    """The validator's reason for each of ``paths`` that is invalid."""
    reasons = []
    for path in paths:
        try:
            validate_episode(path, embodiment_check=embodiment_check, decode_images=False)
        except DataError as e:
            reasons.append(str(e))
    return reasons


class WindowDataset(Dataset):
    """Every (episode, t) of one dataset folder (or index) as a training window."""

    def __init__(
        self,
        source: str | Path | DatasetIndex,
        config: WindowConfig | None = None,
        *,
        stats: DatasetStats | None = None,
        dataset_id: int = 0,
        embodiment_check: bool = True,
        cache: FrameCache | None = None,
    ) -> None:
        self.config = config or WindowConfig()
        self.index = (
            source if isinstance(source, DatasetIndex) else index_dataset(source, embodiment_check=embodiment_check)
        )
        if not self.index.episodes:
            raise no_valid_episodes(self.index.root, self.index.errors)
        if stats is not None:  # e.g. from a checkpoint: it must cover every embodiment here
            missing = {e.meta.embodiment for e in self.index.episodes if not e.meta.is_human_video}
            missing -= set(stats.per_embodiment)
            if missing:
                # the statistics skip episodes whose streams are invalid: if that is why, say which and why
                paths = [e.path for e in self.index.episodes if e.meta.embodiment in missing]
                reasons = _invalid_reasons(paths, embodiment_check)
                if len(reasons) == len(paths):
                    raise no_valid_episodes(self.index.root, reasons, f"embodiment(s) {', '.join(sorted(missing))}")
                have = ", ".join(sorted(stats.per_embodiment)) or "(none)"
                raise DataError(
                    f"{self.index.root}: no statistics for embodiment(s) {', '.join(sorted(missing))}; have {have}"
                )
        self.stats = stats if stats is not None else dataset_stats(self.index)
        self.dataset_id = dataset_id
        # the frames a window decodes: stages that need no future frame (or no image at all, with a frozen
        # stem's output computed once: train/image_features.py) leave them out and skip their JPEG decoding
        self.images: tuple[str, ...] = IMAGE_KEYS
        self.cache = cache if cache is not None else FrameCache(self.config.cache_bytes)
        self.slots = embodiment_slots(self.index.episodes, self.config.max_cameras)
        self.episodes: list[_Episode] = []
        bad: list[str] = []
        for info in self.index.episodes:
            try:
                self.episodes.append(self._load(info))
            except DataError as e:  # e.g. NaN in a stream: the summary could not tell
                bad.append(str(e))
        if bad:
            self.index.errors.extend(bad)
            log.warning("skipped %d invalid episode file(s):\n  %s", len(bad), "\n  ".join(bad))
        if not self.episodes:
            raise no_valid_episodes(self.index.root, bad)
        lengths = [e.info.n_frames for e in self.episodes]
        # (N, 2) int: sample i is (episode index, frame t)
        self.samples = np.concatenate([np.stack([np.full(n, i), np.arange(n)], 1) for i, n in enumerate(lengths)])

    def _load(self, info: EpisodeInfo) -> _Episode:
        cfg = self.config
        layout = self.slots[info.meta.embodiment]
        slots = tuple(c for c, _ in layout)
        present = camera_mask(slots, info.meta.cameras, cfg.max_cameras)
        wrist = wrist_mask([w for _, w in layout], cfg.max_cameras)
        t = info.n_frames
        state = np.zeros((t, cfg.max_dim), np.float32)
        actions = np.zeros((t, cfg.max_dim), np.float32)
        dim = state_dim = 0
        phases: tuple[str, ...] = ()
        if not info.meta.is_human_video:
            ep = read_episode(info.path, images=False)
            phases = tuple(ep.phases)
            dim, state_dim = ep.actions.shape[1], ep.states.shape[1]
            if max(dim, state_dim) > cfg.max_dim:
                raise UsageError(f"{info.path}: dimension {max(dim, state_dim)} exceeds max_dim {cfg.max_dim}")
            emb = info.meta.embodiment
            state = state_features(self.stats, emb, ep.states, cfg.max_dim)
            actions[:, :dim] = self.stats.normalize(emb, "action", ep.actions)
        gap = cfg.gap_frames(info.meta.fps, info.meta.is_human_video)
        return _Episode(info, slots, present, wrist, state, actions, dim, state_dim, gap, phases)

    def __len__(self) -> int:
        return int(self.samples.shape[0])

    def robots(self) -> dict[str, dict[str, Any]]:
        """A checkpoint's ``robots`` section: per embodiment its :class:`InputLayout` (from its first episode),
        ``fps`` and ``human_video``. The arm layout comes from the robot description, where there is one."""
        out: dict[str, dict[str, Any]] = {}
        for ep in self.episodes:
            meta = ep.info.meta
            if meta.embodiment in out:
                continue
            wrist = tuple(bool(w) for w in ep.wrist[: len(ep.slots)])
            layout = described_layout(meta, ep.slots, wrist, ep.dim)
            out[meta.embodiment] = {**layout.to_config(), "fps": meta.fps, "human_video": meta.is_human_video}
        return out

    def labels(self) -> tuple[list[str], list[str]]:
        """(task, phase) of every window, in sample order: the episode's task and the ``/phase`` label of the
        window's first frame t ("" where the episode has no phase labels)."""
        tasks = [self.episodes[int(e)].info.meta.task for e in self.samples[:, 0]]
        phases = [self.episodes[int(e)].phases[int(t)] if self.episodes[int(e)].phases else "" for e, t in self.samples]
        return tasks, phases

    def _jpeg(self, e: int) -> list[list[bytes]]:
        """Episode ``e``'s JPEG payloads, one list per present camera (slot order), from the cache."""
        return self.cache.get((str(self.index.root), e), lambda: self._read(self.episodes[e]))

    def _read(self, ep: _Episode) -> list[list[bytes]]:
        jpeg = read_jpeg(ep.info.path, ep.cameras)
        for cam in ep.cameras:
            if len(jpeg[cam]) != ep.info.n_frames:
                raise DataError(
                    f"{ep.info.path}: camera '{cam}' has {len(jpeg[cam])} images, expected {ep.info.n_frames}"
                )
        return [jpeg[c] for c in ep.cameras]

    def _decode(self, e: int, cam: int, data: bytes) -> np.ndarray:
        ep = self.episodes[e]
        return fit_frame(decode_jpeg(data, f"{ep.info.path} /camera/{ep.cameras[cam]}"), self.config.image_size)

    def frames(self, e: int) -> np.ndarray:
        """(T, P, H, W, 3) uint8: every frame of episode ``e``'s P present cameras (in slot order), decoded."""
        jpeg = self._jpeg(e)
        h, w = self.config.image_size
        out = np.zeros((self.episodes[e].info.n_frames, len(jpeg), h, w, 3), np.uint8)
        jobs = [(t, k) for k in range(len(jpeg)) for t in range(len(jpeg[k]))]

        def work(part: list[tuple[int, int]]) -> None:
            for t, k in part:
                out[t, k] = self._decode(e, k, jpeg[k][t])

        # cv2 releases the GIL while decoding: a few threads use the cores even without DataLoader workers.
        n = max(1, min(self.config.decode_threads, len(jobs) // 64))
        if n == 1:
            work(jobs)
        else:
            with ThreadPoolExecutor(n) as pool:
                list(pool.map(work, [jobs[i::n] for i in range(n)]))
        return out

    def slot_frames(self, e: int, t: int) -> np.ndarray:
        """(K, H, W, 3) uint8: frame ``t`` of episode ``e`` in its K camera slots (zeros where none)."""
        jpeg = self._jpeg(e)
        h, w = self.config.image_size
        frame = (
            np.stack([self._decode(e, k, cam[t]) for k, cam in enumerate(jpeg)])
            if jpeg
            else np.zeros((0, h, w, 3), np.uint8)
        )
        return slot_frames(frame, self.episodes[e].present)

    def __getitem__(self, i: int) -> dict[str, Any]:
        e, t = (int(v) for v in self.samples[i])
        ep, cfg = self.episodes[e], self.config
        n = ep.info.n_frames
        steps = np.arange(t, t + cfg.chunk)
        time_mask = steps < n
        has_actions = ep.dim > 0
        actions = np.where(time_mask[:, None], ep.actions[np.minimum(steps, n - 1)], 0.0).astype(np.float32)
        frame = {"image_t": t, "image_h": min(t + ep.gap, n - 1)}
        return {
            **{k: self.slot_frames(e, frame[k]) for k in self.images},
            "camera_mask": ep.present,
            "camera_is_wrist": ep.wrist,
            "state": ep.state[t],
            "actions": actions,
            "action_time_mask": time_mask & has_actions,
            "dim_mask": dim_mask(ep.dim, cfg.max_dim),
            "state_mask": dim_mask(ep.state_dim, cfg.max_dim),
            "has_actions": has_actions,
            "instruction": ep.info.meta.instruction,
            "embodiment": ep.info.meta.embodiment,
            "dataset": self.dataset_id,
        }


def collate_windows(samples: list[dict[str, Any]]) -> dict[str, Any]:
    """Stack samples into the batch dict described in the module docstring."""
    out: dict[str, Any] = {}
    mask = torch.from_numpy(np.stack([s["camera_mask"] for s in samples]))
    for key in IMAGE_KEYS:
        if key in samples[0]:
            out[key] = image_tensor(np.stack([s[key] for s in samples]), mask)
    out["camera_mask"] = mask
    for key in ("camera_is_wrist", "state", "actions", "action_time_mask", "dim_mask", "state_mask"):
        out[key] = torch.from_numpy(np.stack([s[key] for s in samples]))
    out["has_actions"] = torch.tensor([s["has_actions"] for s in samples], dtype=torch.bool)
    out["instruction"] = [s["instruction"] for s in samples]
    out["embodiment"] = [s["embodiment"] for s in samples]
    out["dataset"] = torch.tensor([s["dataset"] for s in samples], dtype=torch.int64)
    return out


def mix_datasets(
    roots: list[str | Path], weights: list[float], config: WindowConfig | None = None, *, embodiment_check: bool = True
) -> MixedWindows:
    """Window datasets for several folders, normalized with their pooled per-embodiment statistics."""
    indexes = [index_dataset(r, embodiment_check=embodiment_check, warn=False) for r in roots]
    for ix in indexes:
        if not ix.episodes:  # one line naming every invalid file, not a warning listing them and then an error
            raise no_valid_episodes(ix.root, ix.errors)
        if ix.errors:
            log.warning("skipped %d invalid episode file(s):\n  %s", len(ix.errors), "\n  ".join(ix.errors))
        if ix.partial:
            log.warning("ignored %d unfinished *.part file(s) (see `xr1 data recover`)", len(ix.partial))
    stats = DatasetStats.merge([dataset_stats(ix) for ix in indexes if ix.episodes])
    cache = FrameCache((config or WindowConfig()).cache_bytes)  # one per process, shared by the folders
    datasets = [
        WindowDataset(ix, config, stats=stats, cache=cache, embodiment_check=embodiment_check) for ix in indexes
    ]
    return MixedWindows(datasets, weights)


__all__ = [
    "FrameCache",
    "MixedWindows",
    "WindowConfig",
    "WindowDataset",
    "collate_windows",
    "embodiment_slots",
    "mix_datasets",
]
