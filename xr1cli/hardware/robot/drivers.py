"""Which drivers a robot has, from its hardware.toml: each motor family's (:mod:`xr1cli.hardware.families`).

Kept apart from :mod:`xr1cli.hardware.robot.driver` (the seam), which every driver module imports."""

from __future__ import annotations

from xr1cli.hardware.config.schema import BusConfig, HardwareDescription
from xr1cli.hardware.families import families_of
from xr1cli.hardware.robot.driver import ArmDriver
from xr1cli.robots.description import RobotDescription


def make_drivers(
    description: RobotDescription, hardware: HardwareDescription, buses: dict[str, BusConfig]
) -> list[ArmDriver]:
    """The drivers of a robot, family by family: one for its Damiao motors (if any), one per Piper arm, ...

    ``buses`` maps a driver's bus key (``damiao``, or an arm's name) to the bus it uses (overrides applied).
    """
    return [d for f in families_of(hardware) for d in f.make_drivers(description, hardware, buses)]


def bus_keys(hardware: HardwareDescription) -> dict[str, BusConfig]:
    """Each driver's bus as hardware.toml gives it: ``damiao`` (the motors' ``[bus]``) and each other arm's."""
    return {k: b for f in families_of(hardware) for k, b in f.bus_keys(hardware).items()}
