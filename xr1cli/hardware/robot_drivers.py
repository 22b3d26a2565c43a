"""Which drivers a robot has: one for its Damiao motors (if any), one per Piper arm, from its hardware.toml.

Kept apart from :mod:`xr1cli.hardware.driver` (the seam), which every driver module imports."""

from __future__ import annotations

import numpy as np

from xr1cli.hardware.config import BusConfig, HardwareDescription
from xr1cli.hardware.damiao_driver import DamiaoDriver
from xr1cli.hardware.driver import ArmDriver
from xr1cli.hardware.piper_driver import PiperDriver
from xr1cli.robots.description import RobotDescription


def make_drivers(
    description: RobotDescription, hardware: HardwareDescription, buses: dict[str, BusConfig]
) -> list[ArmDriver]:
    """The drivers of a robot, in action order: one for its Damiao motors (if any), one per Piper arm.

    ``buses`` maps a driver's bus key (``damiao``, or a Piper arm's name) to the bus it uses (overrides applied).
    """
    drivers: list[ArmDriver] = []
    rows = action_rows(description)
    if hardware.motors:
        damiao_rows = np.array([rows[m.joint] for m in hardware.motors])
        drivers.append(DamiaoDriver(description, hardware, buses["damiao"], damiao_rows))
    for arm in hardware.piper_arms:
        a = description.arm(arm.arm)
        arm_rows = np.array([rows[j] for j in (*a.joints, f"{a.name}_gripper")])
        drivers.append(PiperDriver(arm, buses[arm.arm], arm_rows, hardware, a))
    return drivers


def bus_keys(hardware: HardwareDescription) -> dict[str, BusConfig]:
    """Each driver's bus as hardware.toml gives it: ``damiao`` (the motors' ``[bus]``) and each Piper arm's."""
    out: dict[str, BusConfig] = {}
    if hardware.motors and hardware.bus is not None:
        out["damiao"] = hardware.bus
    for arm in hardware.piper_arms:
        out[arm.arm] = arm.bus
    return out


def action_rows(description: RobotDescription) -> dict[str, int]:
    """Action-vector row of every joint and ``<arm>_gripper``."""
    return {name: i for i, name in enumerate(description.action_names)}
