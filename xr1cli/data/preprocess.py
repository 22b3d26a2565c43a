"""One preprocessing for training windows and inference: camera frames and joint state in, network inputs out.

Training (:mod:`xr1cli.data.windows`) and inference (:mod:`xr1cli.policy`) both build their tensors with the
functions here, from what a policy checkpoint stores: the image size and padding (``config.json`` ``model``), each
embodiment's :class:`InputLayout` (``robots``) and the normalization statistics (``stats.json``). A checkpoint is
therefore self-contained, and inference cannot drift from training.

- Images: each camera's (H0, W0, 3) uint8 RGB frame is resized to (H, W) with ``cv2.INTER_AREA``
  (:func:`fit_frame`) and put in its camera slot: the embodiment's external cameras first, then its wrist
  cameras (:attr:`InputLayout.cameras`). A camera a frame set lacks is a zero image and is masked
  (:func:`camera_mask`). The network sees float32 x / 127.5 - 1 in [-1, 1], masked slots all zero
  (:func:`image_tensor`).
- State: the raw (D,) vector, per arm its joints [rad] (a data-only robot: its declared state values) then its
  gripper [0, 1] (an observation is laid out with :attr:`InputLayout.arm_dofs` and ``free_values``), normalized with the statistics and zero-padded to ``max_dim``
  (:func:`state_features`); ``dim_mask`` marks the embodiment's ``action_dim`` entries and ``state_mask`` its
  state's (:func:`dim_mask` of each: a data-only robot's state may be longer or shorter than its action).
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
import torch

from xr1cli.errors import CheckpointError, UsageError, XR1Error

if TYPE_CHECKING:
    from xr1cli.data.meta import EpisodeMeta
    from xr1cli.data.stats import DatasetStats
    from xr1cli.robots.interface import Observation


@dataclass(frozen=True)
class Meaning:
    """What the robot description says the values are (a checkpoint carries it; absent: no description)."""

    state_units: tuple[str, ...]
    action_units: tuple[str, ...]
    action_space: str  # one of xr1cli.robots.description.ACTION_SPACES
    action_frame: str = ""  # the frame of Cartesian actions; "" where not stated or not Cartesian

    def to_config(self) -> dict[str, Any]:
        return {
            "state_units": list(self.state_units),
            "action_units": list(self.action_units),
            "action_space": self.action_space,
            "action_frame": self.action_frame,
        }

    @staticmethod
    def from_config(d: dict[str, Any]) -> Meaning | None:
        if "action_space" not in d:
            return None  # a checkpoint written before the description was carried
        units = (tuple(d["state_units"]), tuple(d["action_units"]))
        return Meaning(*units, d["action_space"], d.get("action_frame", ""))


@dataclass(frozen=True)
class InputLayout:
    """How one embodiment's frames and state map to network inputs; a checkpoint's ``robots[embodiment]``."""

    embodiment: str
    cameras: tuple[str, ...]  # the camera of each slot: external cameras first, then wrist cameras
    camera_is_wrist: tuple[bool, ...]  # per slot
    state_names: tuple[str, ...]  # the raw state's values, in order
    action_names: tuple[str, ...]
    action_dim: int  # 0 for human video (no state, no actions)
    arm_dofs: tuple[int, ...] | None  # joints per arm: how an Observation becomes the state; None: no description
    free_values: int = 0  # state values after the arms, with no gripper (a data-only robot without one)
    meaning: Meaning | None = None  # units, action space and frame from the description; None: no description

    def to_config(self) -> dict[str, Any]:
        """The JSON a checkpoint stores (the embodiment is its key)."""
        out: dict[str, Any] = {
            "action_dim": self.action_dim,
            "action_names": list(self.action_names),
            "state_names": list(self.state_names),
            "cameras": list(self.cameras),
            "camera_is_wrist": list(self.camera_is_wrist),
        }
        if self.arm_dofs is not None:
            out["arm_dofs"] = list(self.arm_dofs)
            out["free_values"] = self.free_values
        if self.meaning is not None:
            out.update(self.meaning.to_config())
        return out

    @staticmethod
    def from_config(embodiment: str, d: dict[str, Any]) -> InputLayout:
        return InputLayout(
            embodiment,
            tuple(d["cameras"]),
            tuple(bool(w) for w in d["camera_is_wrist"]),
            tuple(d["state_names"]),
            tuple(d["action_names"]),
            int(d["action_dim"]),
            tuple(int(n) for n in d["arm_dofs"]) if "arm_dofs" in d else None,
            int(d.get("free_values", 0)),
            Meaning.from_config(d),
        )

    def observation_state(self, observation: Observation) -> np.ndarray:
        """(D,) float64 raw state of an observation, laid out as the recorded episodes were.

        Raises:
            CheckpointError: the checkpoint stores no arm layout for this embodiment.
            UsageError: the observation has another number of joints and grippers.
        """
        if self.arm_dofs is None:
            raise CheckpointError(
                f"the checkpoint stores no state layout (arm_dofs) for embodiment '{self.embodiment}': it was "
                "trained without a robot description for it, so an observation cannot be laid out"
            )
        n_joints, n_arms = len(observation.joint_positions), len(observation.gripper)
        joints = sum(self.arm_dofs) + self.free_values
        if (n_joints, n_arms) != (joints, len(self.arm_dofs)):
            raise UsageError(
                f"observation has {n_joints} joints and {n_arms} gripper(s), '{self.embodiment}' has "
                f"{joints} joints and {len(self.arm_dofs)} gripper(s) ({len(self.state_names)} values)"
            )
        return observation.state_of_arms(self.arm_dofs, self.free_values)


def described_layout(
    meta: EpisodeMeta, cameras: tuple[str, ...], camera_is_wrist: tuple[bool, ...], action_dim: int
) -> InputLayout:
    """The layout of an embodiment's episodes, with what its robot description says of them (how an observation
    becomes the state, units, action space) where there is a description of the episodes' dimensions."""
    from xr1cli.robots.description import load_robot

    layout = InputLayout(
        meta.embodiment, cameras, camera_is_wrist, meta.state_names, meta.action_names, action_dim, None
    )
    if meta.is_human_video:
        return layout
    try:
        d = load_robot(meta.embodiment)
    except XR1Error:
        return layout
    if (len(d.state_names), d.action_dim) != (len(meta.state_names), len(meta.action_names)):
        return layout  # another layout than the episodes' (trained without the robot check)
    meaning = Meaning(d.state_units, d.action_units, d.action_space, d.action_frame)
    return replace(layout, arm_dofs=d.state.arm_dofs, free_values=d.state.free_values, meaning=meaning)


def fit_frame(frame: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(H0, W0, 3) uint8 -> (H, W, 3) uint8 for ``size`` = (H, W): area interpolation (anti-aliased shrinking)."""
    h, w = size
    if frame.shape[:2] == (h, w):
        return frame
    return cv2.resize(frame, (w, h), interpolation=cv2.INTER_AREA)


def camera_mask(cameras: Sequence[str], available: Collection[str], slots: int) -> np.ndarray:
    """(slots,) bool: the slot's camera is among ``available``; slots past the embodiment's cameras are False."""
    return np.array([c in available for c in cameras] + [False] * (slots - len(cameras)), dtype=bool)


def wrist_mask(camera_is_wrist: Sequence[bool], slots: int) -> np.ndarray:
    """(slots,) bool, False past the embodiment's cameras."""
    return np.array(list(camera_is_wrist) + [False] * (slots - len(camera_is_wrist)), dtype=bool)


def slot_frames(frames: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(P, H, W, 3) uint8 frames of the present cameras, in slot order -> (K, H, W, 3), zeros in the other slots.

    ``mask`` is the (K,) :func:`camera_mask`, with P True entries."""
    out = np.zeros((mask.shape[0], *frames.shape[1:]), np.uint8)
    out[mask] = frames
    return out


def image_tensor(frames: np.ndarray, mask: torch.Tensor) -> torch.Tensor:
    """(B, K, H, W, 3) uint8 slotted frames -> (B, K, 3, H, W) float32 in [-1, 1]; a masked slot is all zero.

    ``mask``: (B, K) bool."""
    # Transpose while still uint8 (a quarter of the bytes), then convert in place: measured 1.1-1.5x faster than
    # converting the permuted float view.
    u8 = np.ascontiguousarray(frames.transpose(0, 1, 4, 2, 3))
    img = torch.from_numpy(u8).float().div_(127.5).sub_(1.0)
    img[~mask] = 0.0  # a missing camera is an all-zero image
    return img


def state_features(stats: DatasetStats, embodiment: str, state: np.ndarray, max_dim: int) -> np.ndarray:
    """(..., D) raw state -> (..., max_dim) float32, normalized with ``stats`` and zero-padded."""
    out = np.zeros((*state.shape[:-1], max_dim), np.float32)
    out[..., : state.shape[-1]] = stats.normalize(embodiment, "state", state)
    return out


def dim_mask(dim: int, max_dim: int) -> np.ndarray:
    """(max_dim,) bool: the first ``dim`` entries, a vector's own (the action's: ``dim_mask``, the state's:
    ``state_mask``); the rest is padding."""
    return np.arange(max_dim) < dim


def observation_inputs(
    observation: Observation, layout: InputLayout, stats: DatasetStats, image_size: tuple[int, int], max_dim: int
) -> dict[str, torch.Tensor]:
    """The one-sample network inputs of a robot observation: the tensors of a training batch of one window.

    Only the embodiment's own camera slots are built (K = ``len(layout.cameras)``): the slots a training batch
    has past them are always masked, and the network ignores masked slots."""
    k = len(layout.cameras)
    present = [c for c in layout.cameras if observation.images.get(c) is not None]
    mask = camera_mask(layout.cameras, present, k)
    frames = [fit_frame(observation.images[c], image_size) for c in present]
    slotted = slot_frames(np.stack(frames) if frames else np.zeros((0, *image_size, 3), np.uint8), mask)
    raw, emb = layout.observation_state(observation), layout.embodiment
    mask_t = torch.from_numpy(mask[None])
    return {
        "image_t": image_tensor(slotted[None], mask_t),
        "camera_mask": mask_t,
        "camera_is_wrist": torch.from_numpy(wrist_mask(layout.camera_is_wrist, k)[None]),
        "state": torch.from_numpy(state_features(stats, emb, raw, max_dim)[None]),
        "dim_mask": torch.from_numpy(dim_mask(layout.action_dim, max_dim)[None]),
        "state_mask": torch.from_numpy(dim_mask(len(raw), max_dim)[None]),
    }
