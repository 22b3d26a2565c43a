"""Write the LeRobot fixtures beside this file with the real `lerobot` package (NOT run in CI: lerobot is multi-GB).

    python3.11 -m venv /tmp/lerobot-venv && /tmp/lerobot-venv/bin/pip install lerobot==0.4.4
    /tmp/lerobot-venv/bin/python tests/data/lerobot/make_fixture.py

- ``v30_two_cams``: two episodes (5 and 7 frames at 10 Hz), two 24x32 cameras as AV1 videos (lerobot's default
  codec, libsvtav1), a 4-d state and action with per-value names, a different task string per episode, and a
  ``next.success`` column (true on the last frame of episode 0 only).
- ``v30_h264_image``: one episode of 4 frames, camera ``front`` as an H.264 video (``vcodec="h264"``) and camera
  ``wrist`` as an image column (PNG bytes in the data parquet, dtype ``image``).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
from lerobot.datasets.lerobot_dataset import LeRobotDataset

HERE = Path(__file__).parent
NAMES = ["x", "y", "z", "gripper"]
H, W = 24, 32


def frame_image(episode: int, i: int, camera: int) -> np.ndarray:
    """A bar whose position moves with the frame: easy to check after video compression."""
    img = np.full((H, W, 3), 30 + 60 * camera, np.uint8)
    x = 2 + 3 * i
    img[:, x : x + 4] = (220, 40 + 100 * episode, 30)
    return img


def two_cams() -> None:
    out = HERE / "v30_two_cams"
    shutil.rmtree(out, ignore_errors=True)
    features = {
        "observation.state": {"dtype": "float32", "shape": (4,), "names": NAMES},
        "action": {"dtype": "float32", "shape": (4,), "names": NAMES},
        "next.success": {"dtype": "bool", "shape": (1,), "names": None},
        "observation.images.front": {"dtype": "video", "shape": (H, W, 3), "names": ["height", "width", "channels"]},
        "observation.images.wrist": {"dtype": "video", "shape": (H, W, 3), "names": ["height", "width", "channels"]},
    }
    ds = LeRobotDataset.create(
        "xr1/fixture", fps=10, features=features, root=out, robot_type="toy_arm", use_videos=True
    )
    tasks = ["pick up the red cube", "push the block left"]
    for ep, n in enumerate((5, 7)):
        for i in range(n):
            state = np.array([0.1 * i, -0.2 * ep, 0.05 * i * i, i / n], np.float32)
            ds.add_frame(
                {
                    "observation.state": state,
                    "action": state + np.float32(0.125),
                    "next.success": np.array([ep == 0 and i == n - 1]),
                    "observation.images.front": frame_image(ep, i, 0),
                    "observation.images.wrist": frame_image(ep, i, 1),
                    "task": tasks[ep],
                }
            )
        ds.save_episode()
    ds.finalize()
    print("wrote", out)


def h264_image() -> None:
    out = HERE / "v30_h264_image"
    shutil.rmtree(out, ignore_errors=True)
    features = {
        "observation.state": {"dtype": "float32", "shape": (4,), "names": NAMES},
        "action": {"dtype": "float32", "shape": (4,), "names": NAMES},
        "observation.images.front": {"dtype": "video", "shape": (H, W, 3), "names": ["height", "width", "channels"]},
        "observation.images.wrist": {"dtype": "image", "shape": (H, W, 3), "names": ["height", "width", "channels"]},
    }
    ds = LeRobotDataset.create(
        "xr1/fixture-h264", fps=15, features=features, root=out, robot_type="toy_arm", use_videos=True, vcodec="h264"
    )
    for i in range(4):
        state = np.array([0.1 * i, 0.2, -0.3, 1.0], np.float32)
        ds.add_frame(
            {
                "observation.state": state,
                "action": state * 2,
                "observation.images.front": frame_image(0, i, 0),
                "observation.images.wrist": frame_image(1, i, 1),
                "task": "stack the cups",
            }
        )
    ds.save_episode()
    ds.finalize()
    print("wrote", out)


def main() -> None:
    two_cams()
    h264_image()


if __name__ == "__main__":
    main()
