"""CAN hardware: arms on python-can buses, each driven by its motor family, and emulators of them.

Packages, by concept: ``bus`` (python-can transport, SLCAN, an emulator's ports, loopback servers), ``config``
(the hardware.toml schema), ``damiao`` and ``piper`` (one per motor family: protocol, feedback, driver, bench
tools), ``robot`` (``CanRobot``, the arm-driver seam, the servo thread and safe states, bring-up, host watchdog,
e-stop, cameras), ``emulation`` (emulated motors and controllers behind a MuJoCo plant, the emulated scene and its
side channel), ``diagnostics`` (bus sniffer, fault campaign). :mod:`~xr1cli.hardware.families` is the one table
that maps a hardware.toml ``driver`` to its family's package. Drivers and emulation only: nothing here imports
``xr1cli.deploy``.

Importing this package imports none of them; the names most callers use are here, each loaded when first used
(``from xr1cli.hardware import CanRobot, load_hardware``).
"""

from __future__ import annotations

import importlib
from typing import Any

# public name -> the module that defines it (loaded on first use: python-can and MuJoCo stay unimported until then)
_NAMES = {
    "CanRobot": "xr1cli.hardware.robot.backend",
    "SafeState": "xr1cli.hardware.robot.servo",
    "Trip": "xr1cli.hardware.robot.servo",
    "ArmDriver": "xr1cli.hardware.robot.driver",
    "Fault": "xr1cli.hardware.robot.driver",
    "KeyEstop": "xr1cli.hardware.robot.estop",
    "HardwareDescription": "xr1cli.hardware.config",
    "hardware_template": "xr1cli.hardware.config",
    "load_hardware": "xr1cli.hardware.config",
    "parse_hardware": "xr1cli.hardware.config",
    "FAMILIES": "xr1cli.hardware.families",
    "MotorFamily": "xr1cli.hardware.families",
    "emulate_robot": "xr1cli.hardware.emulation.robots",
    "emulate_scene": "xr1cli.hardware.emulation.robots",
    "Emulator": "xr1cli.hardware.emulation.damiao_emulator",
    "PiperStation": "xr1cli.hardware.emulation.piper_station",
    "EmulatedScene": "xr1cli.hardware.emulation.emulated_scene",
    "SceneClient": "xr1cli.hardware.emulation.scene_control",
    "SceneOracle": "xr1cli.hardware.emulation.scene_control",
    "SceneServer": "xr1cli.hardware.emulation.scene_control",
}
__all__ = sorted(_NAMES)


def __getattr__(name: str) -> Any:
    if name not in _NAMES:
        raise AttributeError(f"module 'xr1cli.hardware' has no attribute '{name}'")
    return getattr(importlib.import_module(_NAMES[name]), name)
