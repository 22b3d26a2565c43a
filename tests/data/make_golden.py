"""Regenerate tests/data/golden/v1_episode.mcap (only when the format version changes on purpose).

.venv/bin/python -m tests.data.make_golden
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from xr1cli.data.episode import EpisodeMeta, EpisodeWriter

GOLDEN = Path(__file__).parent / "golden"


def golden_steps() -> list[tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, dict[str, np.ndarray]]]:
    steps = []
    for i in range(4):
        img = np.zeros((8, 12, 3), np.uint8)
        img[:, : 3 * (i + 1)] = (200, 40, 10)
        state = np.array([0.1 * i, -0.25, 1.0 / 3.0, 0.5])
        action = state + 0.125
        pose = np.array([0.5, 0.0, 0.1 * i, 1.0, 0.0, 0.0, 0.0])
        steps.append(({"front": img}, state, action, {"arm": pose}))
    return steps


def main() -> None:
    meta = EpisodeMeta(
        embodiment="golden_arm", task="golden", instruction="do the golden thing", seed=7, fps=10.0,
        source="scripted", cameras=("front",), state_names=("a", "b", "c", "g"), action_names=("a", "b", "c", "g"),
        camera_roles=("external",),
    )  # fmt: skip
    GOLDEN.mkdir(exist_ok=True)
    (GOLDEN / "v1_episode.mcap").unlink(missing_ok=True)
    with EpisodeWriter(GOLDEN, meta, name="v1_episode", require_robot=False) as w:
        for images, state, action, poses in golden_steps():
            w.add_step(images, state, action, poses)
        print(w.finish(success=True, note="golden"))


if __name__ == "__main__":
    main()
