"""A robot's emulated hardware, whatever its motor families: started on in-process virtual channels, physics in
a plant of the robot alone or of a scene (a reset SimRobot with its task) behind the motors.

Each family starts its own emulator (:meth:`xr1cli.hardware.families.MotorFamily.emulate`): the Damiao motors'
:class:`~xr1cli.hardware.emulation.damiao_emulator.Emulator`, the Piper arms'
:class:`~xr1cli.hardware.emulation.piper_station.PiperStation`.
"""

from __future__ import annotations

import itertools
from typing import Any

from xr1cli.errors import HardwareError
from xr1cli.hardware.config import HardwareDescription, load_hardware
from xr1cli.hardware.emulation.plant import MujocoPlant
from xr1cli.hardware.families import families_of
from xr1cli.robots.description import RobotDescription

_scenes = itertools.count()


def emulate_robot(
    description: RobotDescription,
    hardware: HardwareDescription,
    channels: dict[str, str],
    plant: MujocoPlant | None = None,
    piper_controller: Any = None,
) -> Any:
    """The emulator of a robot's drivers, started on the in-process virtual ``channels`` (by driver bus key:
    ``damiao``, or an arm's name): its family's emulator (Damiao motors, Piper arm controllers, ...), physics in
    ``plant`` (default: the robot alone); ``piper_controller``: the emulated Piper controller class (default:
    PiperStation's).

    Raises:
        HardwareError: a robot that mixes families (no emulator serves two yet), or a family without an emulator.
    """
    used = families_of(hardware)
    if len(used) > 1:
        kinds = " and ".join(f.title for f in used)
        raise HardwareError(f"robot '{description.name}' mixes {kinds} arms: the emulators serve one kind")
    if not used:
        raise HardwareError(f"robot '{description.name}' has no motors to emulate")
    options = {"controller": piper_controller} if piper_controller is not None and used[0].name == "piper" else {}
    return used[0].emulate(description, hardware, channels, plant, **options)


def emulate_scene(sim: Any, hardware: HardwareDescription | None = None, channel: str | None = None) -> Any:
    """Emulated hardware in front of a simulation (e.g. a reset SimRobot with its task scene), served on
    virtual channels of its own (``channel``: the Damiao bus's). Pass the result as ``CanRobot(description,
    emulator=...)``; read the scene's data (task success, keypoints) under ``emulator.plant.lock``.
    """
    description = sim.description
    hardware = hardware or load_hardware(description)
    tag = f"xr1-scene-{next(_scenes)}"
    channels = {"damiao": channel or tag, **{p.arm: f"{tag}-{p.arm}" for p in hardware.arms}}
    return emulate_robot(description, hardware, channels, MujocoPlant.from_sim(sim, description, hardware))
