"""The ``damiao`` motor family: Damiao DM-J motors in MIT mode, every Damiao arm's joints on the one ``[bus]``.

Its arms are not ``[[arms]]`` tables (one may only name the arm and ``driver = "damiao"``): their motors are the
file's ``[[motors]]`` (:mod:`xr1cli.hardware.config.schema`), served by one :class:`DamiaoDriver` on bus key
``damiao``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from xr1cli.hardware.config.schema import BusConfig, HardwareDescription
from xr1cli.hardware.damiao.driver import DamiaoDriver
from xr1cli.hardware.families import MotorFamily
from xr1cli.hardware.robot.driver import ArmDriver, action_rows
from xr1cli.robots.description import RobotDescription

BUS_KEY = "damiao"


class DamiaoFamily(MotorFamily):
    name, title = "damiao", "Damiao"

    def bus_keys(self, hardware: HardwareDescription) -> dict[str, BusConfig]:
        return {BUS_KEY: hardware.bus} if hardware.motors and hardware.bus is not None else {}

    def make_drivers(
        self, description: RobotDescription, hardware: HardwareDescription, buses: dict[str, BusConfig]
    ) -> list[ArmDriver]:
        if not hardware.motors:
            return []
        rows = action_rows(description)
        return [DamiaoDriver(description, hardware, buses[BUS_KEY], np.array([rows[m.joint] for m in hardware.motors]))]

    def emulate(
        self,
        description: RobotDescription,
        hardware: HardwareDescription,
        channels: dict[str, str],
        plant: Any = None,
        **options: Any,
    ) -> Any:
        from xr1cli.hardware.emulation.damiao_emulator import Emulator

        emulator = Emulator(description, hardware, plant=plant, **options)
        emulator.start_virtual(channels[BUS_KEY])
        return emulator


FAMILY = DamiaoFamily()
