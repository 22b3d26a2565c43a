"""The ``piper`` motor family: an AgileX Piper arm's own controller, one ``[[arms]]`` table and bus per arm."""

from __future__ import annotations

from typing import Any

import numpy as np

from xr1cli.hardware.config.schema import BusConfig, HardwareDescription
from xr1cli.hardware.families import MotorFamily
from xr1cli.hardware.piper.arm_config import PIPER_ARM_KEYS, PiperArmConfig, parse_piper_arm
from xr1cli.hardware.piper.driver import PiperDriver
from xr1cli.hardware.robot.driver import ArmDriver, action_rows
from xr1cli.robots.description import Arm, RobotDescription


class PiperFamily(MotorFamily):
    name, title, arm_keys = "piper", "Piper", PIPER_ARM_KEYS

    def parse_arm(self, raw: dict[str, Any], arm: Arm, where: str) -> PiperArmConfig:
        return parse_piper_arm(raw, arm, where)

    def make_drivers(
        self, description: RobotDescription, hardware: HardwareDescription, buses: dict[str, BusConfig]
    ) -> list[ArmDriver]:
        rows = action_rows(description)
        drivers: list[ArmDriver] = []
        for config in hardware.piper_arms:
            a = description.arm(config.arm)
            arm_rows = np.array([rows[j] for j in (*a.joints, f"{a.name}_gripper")])
            drivers.append(PiperDriver(config, buses[config.arm], arm_rows, hardware, a))
        return drivers

    def emulate(
        self,
        description: RobotDescription,
        hardware: HardwareDescription,
        channels: dict[str, str],
        plant: Any = None,
        **options: Any,
    ) -> Any:
        from xr1cli.hardware.emulation.piper_station import PiperStation

        station = PiperStation(description, hardware, plant=plant, **options)
        station.start_virtual({p.arm: channels[p.arm] for p in hardware.piper_arms})
        return station


FAMILY = PiperFamily()
