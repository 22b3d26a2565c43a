"""Motor families: the one table that says which package drives an arm whose hardware.toml names a ``driver``.

A family is a package under ``xr1cli/hardware/`` (its protocol, feedback decoding, driver and bench tools; the
emulators of the shipped ones are in :mod:`xr1cli.hardware.emulation`) whose ``family.py`` holds a
:class:`MotorFamily`. :data:`FAMILIES` names each one as ``"module:attribute"``, and it is the only place a family
is picked: reading ``[[arms]]`` (:mod:`xr1cli.hardware.config.parse`), making a robot's drivers
(:mod:`xr1cli.hardware.robot.drivers`) and starting its emulator (:mod:`xr1cli.hardware.emulation.robots`) all
look the name up here. Names, not imports: importing this table imports no family (python-can's lazy backend
registry, as :mod:`xr1cli.robots.backends`). Adding a family: ``docs/hardware.md``, "Adding a motor family".
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from xr1cli.errors import HardwareError

if TYPE_CHECKING:
    from xr1cli.hardware.config.schema import BusConfig, HardwareDescription
    from xr1cli.hardware.robot.driver import ArmDriver
    from xr1cli.robots.description import Arm, RobotDescription

# driver name in hardware.toml -> "module:attribute" of its MotorFamily
FAMILIES: dict[str, str] = {
    "damiao": "xr1cli.hardware.damiao.family:FAMILY",
    "piper": "xr1cli.hardware.piper.family:FAMILY",
}


class MotorFamily:
    """What the rest of xr1 needs from a motor family. A family overrides what differs from these defaults.

    Attributes:
        name: Its ``driver`` name in hardware.toml (the key in :data:`FAMILIES`).
        title: How messages name its arms ("a Piper arm needs a bus of its own").
        arm_keys: Every key its ``[[arms]]`` table may hold (anything else is refused, "did you mean").
    """

    name: str = ""
    title: str = ""
    arm_keys: tuple[str, ...] = ("name", "driver")

    def parse_arm(self, raw: dict[str, Any], arm: Arm, where: str) -> Any | None:
        """Its ``[[arms]]`` table for ``arm`` (keys already checked against :attr:`arm_keys`) -> the arm's config,
        a frozen dataclass with ``arm`` (the arm's name), ``bus`` (a BusConfig of its own) and ``driver`` (this
        family's name); None where the family describes its arms elsewhere (Damiao: ``[[motors]]``).

        Raises:
            HardwareError: a field out of range (one line naming ``where`` and the field).
        """
        return None

    def bus_keys(self, hardware: HardwareDescription) -> dict[str, BusConfig]:
        """Each of its drivers' bus, by bus key (an arm's name: one bus per arm, as hardware.toml gives it)."""
        return {a.arm: a.bus for a in hardware.arms_of(self.name)}

    def make_drivers(
        self, description: RobotDescription, hardware: HardwareDescription, buses: dict[str, BusConfig]
    ) -> list[ArmDriver]:
        """Its drivers for the robot's arms of this family (none when it has none), on ``buses`` (bus key -> bus,
        the robot's overrides applied), each with its ``rows`` of the action vector."""
        raise NotImplementedError

    def emulate(
        self,
        description: RobotDescription,
        hardware: HardwareDescription,
        channels: dict[str, str],
        plant: Any = None,
        **options: Any,
    ) -> Any:
        """Its emulated hardware, started on the in-process virtual ``channels`` (bus key -> channel), physics in
        ``plant`` (None: the robot alone). The result has ``endpoints()``, ``stop()`` and ``plant``.

        Raises:
            HardwareError: the family has no emulator.
        """
        raise HardwareError(f"no emulator for {self.title or self.name} arms")


def family(name: str) -> MotorFamily:
    """The family registered as ``name``.

    Raises:
        HardwareError: no family of that name (one line listing those that exist).
    """
    if name not in FAMILIES:
        raise HardwareError(f"driver '{name}' is not one of {', '.join(FAMILIES)}")
    module, _, attribute = FAMILIES[name].partition(":")
    return getattr(importlib.import_module(module), attribute)


def families_of(hardware: HardwareDescription) -> list[MotorFamily]:
    """The families a robot's hardware uses, in :data:`FAMILIES` order (Damiao when it has motors)."""
    used = {a.driver for a in hardware.arms} | ({"damiao"} if hardware.motors else set())
    return [family(name) for name in FAMILIES if name in used]
