"""What ``xr1 deploy`` runs on: a connected robot, the scene of its episodes, and (sim) the world to film.

| backend | robot | scene |
| --- | --- | --- |
| ``sim`` | SimRobot | SimScene: the MuJoCo task the robot lives in |
| ``can --emulate`` | CanRobot on a private virtual bus | EmulatedScene: the task simulated behind the in-process emulator |
| ``can --emulator-control`` | CanRobot on any bus (slcan over ``socket://``) | EmulatedScene over the emulator's side channel |
| ``can`` (real hardware) | CanRobot | OperatorScene: the operator sets each episode up and (``--judge manual``) judges it |
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from xr1cli.errors import UsageError, unknown_choice
from xr1cli.robots.interface import Robot
from xr1cli.robots.scene import Scene


@dataclass(frozen=True)
class Target:
    robot: Robot  # connected
    scene: Scene
    film: Any = None  # the MuJoCo world videos are filmed from (a SimRobot), or None


@dataclass(frozen=True)
class CanOptions:
    """``--backend can``'s options; none of them means: the robot's hardware.toml, on real hardware."""

    hardware: Path | None = None
    interface: str | None = None
    channel: str | None = None
    emulate: bool = False
    emulator_control: str | None = None  # 127.0.0.1:PORT of `xr1 hw emulate --task T --control-port P`
    judge: str | None = None  # real hardware: none | manual


def require_can_backend(backend: str, **given: object) -> None:
    """UsageError naming the first ``--backend can`` option that was given (not None) on another backend."""
    if backend != "can" and (used := [name for name, value in given.items() if value is not None]):
        raise UsageError(f"--{used[0].replace('_', '-')} is a --backend can option")


@contextlib.contextmanager
def sim_target(
    robot: str, task: str, *, camera_size: tuple[int, int], cameras: tuple[str, ...] | None, perturb: tuple[str, ...]
) -> Iterator[Target]:
    from xr1cli.robots.backends import make_robot
    from xr1cli.sim.task_scene import SimScene

    with make_robot("sim", robot, task=task, camera_size=camera_size, cameras=cameras, perturb=perturb) as sim:
        yield Target(sim, SimScene(sim), film=sim)  # type: ignore[arg-type]


@contextlib.contextmanager
def can_target(
    robot: str,
    task: str,
    options: CanOptions,
    *,
    camera_size: tuple[int, int] = (96, 96),
    cameras: tuple[str, ...] | None = None,
    ask: Callable[[str], str] = input,
) -> Iterator[Target]:
    """Connect the CAN robot and its scene; on exit the robot closes first (every motor disabled), then the rest.

    Raises:
        UsageError: contradicting options (``--emulate`` with another bus, a judge on an emulated scene, ...).
    """
    from xr1cli.deploy.operator import JUDGES, OperatorScene
    from xr1cli.hardware.config import INTERFACES, load_hardware
    from xr1cli.hardware.emulation.emulated_scene import EmulatedScene
    from xr1cli.hardware.robot.backend import CanRobot
    from xr1cli.robots.description import load_robot

    o = options
    if o.interface is not None and o.interface not in INTERFACES:
        raise unknown_choice("CAN interface", o.interface, INTERFACES)
    if o.judge is not None and o.judge not in JUDGES:
        raise unknown_choice("judge", o.judge, JUDGES)
    if o.emulate and o.emulator_control is not None:
        raise UsageError("give --emulate (in-process emulator) or --emulator-control (another process), not both")
    if o.emulate and o.interface not in (None, "virtual"):
        raise UsageError(f"--emulate runs on a private virtual bus; drop --interface {o.interface} or --emulate")
    if (o.emulate or o.emulator_control is not None) and o.judge is not None:
        raise UsageError("--judge is for real hardware: an emulated scene scores itself")
    description = load_robot(robot)
    hardware = load_hardware(description, o.hardware)
    bus = dict(interface=o.interface, channel=o.channel, camera_size=camera_size, cameras=cameras)
    with contextlib.ExitStack() as stack:
        if o.emulate:
            from xr1cli.hardware.emulation.robots import emulate_scene
            from xr1cli.hardware.emulation.scene_control import SceneOracle
            from xr1cli.sim.backend import SimRobot

            world = stack.enter_context(SimRobot(description, task=task, camera_size=camera_size, render=False))
            world.reset(None)
            emulator = emulate_scene(world, hardware, o.channel)
            stack.callback(emulator.stop)
            oracle = SceneOracle(world, emulator)
            stack.callback(oracle.close)
            can = CanRobot(description, hardware, emulator=emulator, camera_size=camera_size, cameras=cameras)
            scene: Scene = EmulatedScene(can, oracle, task, "the in-process emulator")
        elif o.emulator_control is not None:
            from xr1cli.hardware.emulation.scene_control import SceneClient

            client = SceneClient(o.emulator_control)
            stack.callback(client.close)
            can = CanRobot(description, hardware, emulator_control=client, **bus)
            scene = EmulatedScene(can, client, task, f"the emulator at {o.emulator_control}")
        else:
            can = CanRobot(description, hardware, **bus)
            scene = OperatorScene(task, description.control_hz, o.judge or "none", ask)
        yield Target(stack.enter_context(can), scene)


def reserve_core() -> int:
    """Leave one CPU core to rendering, the servo and bus (and in-process emulator) threads: policy inference
    uses the rest.

    On a busy 2-core machine torch's default of one thread per core made a tiny policy's inference ~50x slower
    (oversubscribed) and starved the bus threads. Returns torch's thread count now.
    """
    import os

    import torch

    torch.set_num_threads(max(1, (os.cpu_count() or 2) - 1))
    return torch.get_num_threads()
