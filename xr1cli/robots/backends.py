"""The backend registry. Lazy: importing xr1cli never imports MuJoCo or python-can until a backend is made."""

from __future__ import annotations

import importlib
from typing import Any

from xr1cli.errors import unknown_choice
from xr1cli.robots.description import RobotDescription, load_robot
from xr1cli.robots.interface import Robot

# name -> "module:class"; each class takes (description, **options).
BACKENDS: dict[str, str] = {
    "sim": "xr1cli.sim.backend:SimRobot",
    "can": "xr1cli.hardware.robot.backend:CanRobot",
}


def make_robot(backend: str, robot: str | RobotDescription, **options: Any) -> Robot:
    """Build (but do not connect) a robot of the named backend.

    Args:
        backend: One of :data:`BACKENDS`.
        robot: A robot name, folder, or an already loaded description.
        **options: Backend-specific options (e.g. ``task=``, ``camera_size=`` for ``sim``).
    """
    if backend not in BACKENDS:
        raise unknown_choice("backend", backend, BACKENDS)
    description = robot if isinstance(robot, RobotDescription) else load_robot(robot)
    module, cls = BACKENDS[backend].split(":")
    return getattr(importlib.import_module(module), cls)(description, **options)


def backend_names() -> list[str]:
    return sorted(BACKENDS)
