"""EpisodeWriter with a robot description already loaded: a robot outside the search path records episodes."""

from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from xr1cli.data.episode import EpisodeWriter, read_episode
from xr1cli.errors import DataError
from xr1cli.robots.description import load_robot

ROBOTS = Path(__file__).parents[2] / "robots"


@pytest.fixture
def lab_robot(tmp_path):
    """ur5e as a lab keeps it: renamed, in a folder xr1 does not search; its wrist camera renamed 'hand'."""
    folder = tmp_path / "lab_ur5e"
    shutil.copytree(ROBOTS / "ur5e", folder)
    toml = folder / "robot.toml"
    text = toml.read_text().replace('name = "ur5e"', 'name = "lab_ur5e"', 1)
    toml.write_text(
        text.replace('name = "wrist"', 'name = "hand"').replace('wrist_camera = "wrist"', 'wrist_camera = "hand"')
    )
    return load_robot(folder)


def _frames(robot, writer: EpisodeWriter, n: int = 3) -> None:
    for t in range(n):
        images = {c: np.full((16, 16, 3), t, np.uint8) for c in writer.meta.cameras}
        writer.add_step(images, np.zeros(robot.action_dim), np.full(robot.action_dim, 0.1 * t))


def test_a_robot_object_writes_an_episode_the_search_path_does_not_know(lab_robot, tmp_path):
    with EpisodeWriter.for_robot(tmp_path / "eps", lab_robot, task="pick_place", instruction="go", seed=2) as w:
        _frames(lab_robot, w)
        path = w.finish(success=False)
    episode = read_episode(path)
    assert episode.meta.embodiment == "lab_ur5e" and episode.meta.seed == 2 and episode.meta.source == "policy"
    assert episode.meta.cameras == ("front", "hand") and episode.meta.camera_roles == ("external", "wrist")
    assert episode.meta.fps == lab_robot.control_hz and episode.meta.action_names == lab_robot.action_names
    np.testing.assert_allclose(episode.actions[:, 0], [0.0, 0.1, 0.2])


def test_without_the_object_the_same_episode_is_refused(lab_robot, tmp_path):
    meta = EpisodeWriter.for_robot(tmp_path, lab_robot, task="pick_place", instruction="go").meta
    with pytest.raises(DataError, match="unknown embodiment 'lab_ur5e'"):
        EpisodeWriter(tmp_path, meta).open()


def test_metadata_that_disagrees_with_the_robot_is_one_line(lab_robot, tmp_path):
    meta = EpisodeWriter.for_robot(tmp_path, lab_robot, task="pick_place", instruction="go").meta
    with pytest.raises(DataError, match="names embodiment 'ur5e'"):
        EpisodeWriter(tmp_path, replace(meta, embodiment="ur5e"), robot=lab_robot)
    with pytest.raises(DataError, match="action names"):
        EpisodeWriter(tmp_path, replace(meta, action_names=("a",) * 7), robot=lab_robot)
    with pytest.raises(DataError, match="unknown camera 'wrist'"):
        EpisodeWriter(tmp_path, replace(meta, cameras=("front", "wrist"), camera_roles=()), robot=lab_robot)
