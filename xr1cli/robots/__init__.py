"""Embodiment descriptions, the one robot interface, the backend registry, scenes (the episode's oracle,
``scene``) and the safety filter in front of every robot (``safety``)."""

from xr1cli.robots.description import RobotDescription, load_robot, robot_names
from xr1cli.robots.interface import ActionSpace, Observation, ObservationSpace, Robot

__all__ = [
    "ActionSpace",
    "Observation",
    "ObservationSpace",
    "Robot",
    "RobotDescription",
    "load_robot",
    "robot_names",
]
