"""The preprocessing training windows and inference share: slots, resizing, conversion, state layout."""

import cv2
import numpy as np
import pytest
import torch

from xr1cli.data.preprocess import InputLayout, camera_mask, fit_frame, image_tensor, slot_frames
from xr1cli.errors import CheckpointError, UsageError
from xr1cli.robots.interface import Observation

LAYOUT = InputLayout(
    "two_arms",
    ("top", "left_wrist", "right_wrist"),
    (False, True, True),
    tuple(f"s{i}" for i in range(8)),
    tuple(f"a{i}" for i in range(8)),
    8,
    (3, 3),
)


def test_layout_survives_the_checkpoint_config():
    assert InputLayout.from_config("two_arms", LAYOUT.to_config()) == LAYOUT
    no_arms = InputLayout("h", ("ego",), (False,), (), (), 0, None)
    assert "arm_dofs" not in no_arms.to_config() and InputLayout.from_config("h", no_arms.to_config()) == no_arms


def test_frames_go_to_their_slots_and_missing_cameras_are_zero_and_masked():
    mask = camera_mask(LAYOUT.cameras, {"top", "right_wrist"}, 4)
    assert mask.tolist() == [True, False, True, False]
    frames = np.stack([np.full((2, 2, 3), 10, np.uint8), np.full((2, 2, 3), 255, np.uint8)])
    slotted = slot_frames(frames, mask)
    assert slotted.shape == (4, 2, 2, 3) and slotted[0].min() == 10 and slotted[2].min() == 255
    img = image_tensor(slotted[None], torch.from_numpy(mask[None]))
    assert img.shape == (1, 4, 3, 2, 2) and img.dtype == torch.float32
    assert float(img[0, 2].min()) == 1.0 and float(img[0, 0].max()) == pytest.approx(10 / 127.5 - 1)
    assert not img[0, 1].any() and not img[0, 3].any()  # masked: zero, not -1


def test_frames_shrink_with_area_interpolation():
    rng = np.random.default_rng(0)
    frame = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    small = fit_frame(frame, (20, 28))
    assert np.array_equal(small, cv2.resize(frame, (28, 20), interpolation=cv2.INTER_AREA))
    assert not np.array_equal(small, cv2.resize(frame, (28, 20), interpolation=cv2.INTER_LINEAR))
    assert fit_frame(frame, (48, 64)) is frame


def test_observation_state_is_laid_out_per_arm():
    obs = Observation({}, np.array([1.0, 2, 3, 4, 5, 6]), np.array([0.1, 0.9]), 0.0)
    assert LAYOUT.observation_state(obs).tolist() == [1, 2, 3, 0.1, 4, 5, 6, 0.9]
    with pytest.raises(UsageError, match="observation has 3 joints and 1 gripper"):
        LAYOUT.observation_state(Observation({}, np.zeros(3), np.zeros(1), 0.0))
    unknown = InputLayout("x", (), (), ("s0",), ("a0",), 1, None)
    with pytest.raises(CheckpointError, match="no state layout"):
        unknown.observation_state(obs)
