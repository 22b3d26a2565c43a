"""Embodiment descriptions: ``robots/<name>/robot.toml`` validated into frozen dataclasses.

Adding a robot is adding a folder (format: ``docs/robots.md``; the schema: :mod:`xr1cli.robots.robot_toml`).
Robots are searched in ``$XR1_ROBOT_PATH`` (``:``-separated folders) and then in the project's ``robots/``.

Two kinds of folder:

- a **simulated** robot: an MJCF beside the ``robot.toml``, whose ``[[arms]]`` name its joints, actuators and
  limits; state and action are both per arm its joint positions [rad], then its gripper in [0, 1].
- a **data-only** robot (no ``mjcf``): its ``[state]`` and ``[action]`` tables declare the values of each vector
  (names, units, grippers; the action's space and frame), and its ``[[cameras]]`` the cameras. Everything that
  needs only data works with it (datasets, training, policies); what needs a model (simulation, IK, the physics
  of a deploy) meets :attr:`RobotDescription.mjcf`, which says in one line that there is none.
"""

from __future__ import annotations

import os
from functools import cache
from pathlib import Path

from xr1cli.errors import unknown_choice
from xr1cli.robots.robot_toml import read_robot_toml
from xr1cli.robots.spec import (
    ACTION_SPACES,
    CAMERA_ROLES,
    DELTA_SPACES,
    EE_SPACES,
    FRAMES,
    Arm,
    Camera,
    Gripper,
    RobotDescription,
    Values,
    Workspace,
)

PROJECT_ROBOTS = Path(__file__).resolve().parents[2] / "robots"
ROBOT_PATH_HINT = "robots are searched in $XR1_ROBOT_PATH, then the project's robots/"


def search_path() -> list[Path]:
    extra = [Path(p) for p in os.environ.get("XR1_ROBOT_PATH", "").split(os.pathsep) if p]
    return [*extra, PROJECT_ROBOTS]


def robot_folders() -> dict[str, Path]:
    """Every robot folder on the search path, by name. Earlier folders win."""
    found: dict[str, Path] = {}
    for root in search_path():
        if not root.is_dir():
            continue
        for folder in sorted(root.iterdir()):
            if (folder / "robot.toml").is_file():
                found.setdefault(folder.name, folder)
    return found


def robot_names() -> list[str]:
    return sorted(robot_folders())


def load_robot(name_or_path: str | Path) -> RobotDescription:
    """Load a robot by name (searched on the robot path) or by folder path.

    Raises:
        UsageError: no such robot (the message lists the robots that exist).
        RobotDescriptionError: the folder's description is invalid (one line per problem, each naming the file,
            the table and the field).
    """
    path = Path(name_or_path)
    if path.is_dir():
        return _load_folder(path.resolve())
    folders = robot_folders()
    if str(name_or_path) not in folders:
        raise unknown_choice("robot", str(name_or_path), folders)
    return _load_folder(folders[str(name_or_path)])


@cache
def _load_folder(folder: Path) -> RobotDescription:
    return read_robot_toml(folder)


__all__ = [
    "Gripper",
    "Arm",
    "Camera",
    "Workspace",
    "Values",
    "RobotDescription",
    "CAMERA_ROLES",
    "ACTION_SPACES",
    "DELTA_SPACES",
    "EE_SPACES",
    "FRAMES",
    "PROJECT_ROBOTS",
    "ROBOT_PATH_HINT",
    "load_robot",
    "robot_folders",
    "robot_names",
    "search_path",
]
