"""A Piper arm's ``[[arms]]`` table of ``hardware.toml``: its bus and what bring-up sets on the controller.

Read by the ``piper`` family (:mod:`~xr1cli.hardware.piper.family`) with the schema's strict table reader, so a
misspelt key is refused as everywhere else in the file.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from xr1cli.errors import HardwareError
from xr1cli.hardware.config.schema import BusConfig, command_of, stroke_of
from xr1cli.hardware.config.tables import bus as read_bus
from xr1cli.hardware.config.tables import get
from xr1cli.hardware.piper.fields import (
    BITRATE,
    COLLISION_LEVEL_MAX,
    DOCUMENTED_LIMITS,
    GRIPPER_EFFORT_MAX,
    N_JOINTS,
    PiperLimits,
)

PIPER_ARM_KEYS = ("name", "driver", "bus", "speed_percent", "collision_levels", "gripper_open", "gripper_closed",
                  "gripper_effort", "joint_limits")  # fmt: skip


@dataclass(frozen=True)
class PiperArmConfig:
    """One arm driven by its AgileX Piper controller, on a bus of its own."""

    arm: str  # an arm name of robot.toml
    bus: BusConfig
    limits: PiperLimits  # the description's joint limits within the documented ones (never wider)
    gripper_open: float = 0.07  # [m] stroke when open (c = 0)
    gripper_closed: float = 0.0  # [m] stroke when closed (c = 1)
    gripper_effort: float = 1.0  # [N·m] gripping effort, 0..5
    collision_levels: tuple[int, ...] = (5,) * N_JOINTS  # per joint 0..8 (0 = collision detection off)
    speed_percent: int = 100  # [%] the controller's own speed cap on joint moves (the host ramps the targets)
    driver: ClassVar[str] = "piper"  # its family in xr1cli.hardware.families

    def stroke(self, c: float) -> float:
        """Normalized gripper command -> stroke [m]."""
        return stroke_of(c, self.gripper_open, self.gripper_closed)

    def from_stroke(self, stroke: float) -> float:
        return command_of(stroke, self.gripper_open, self.gripper_closed)


def parse_piper_arm(raw: dict[str, Any], arm: Any, where: str) -> PiperArmConfig:
    """An ``[[arms]]`` table with ``driver = "piper"``: its bus and what bring-up sets on the controller."""
    bus = read_bus(get(raw, "bus", dict, where), f"{where} bus")
    if bus.bitrate != BITRATE:
        raise HardwareError(f"{where} bus: a Piper controller's bus runs at {BITRATE} bit/s, not {bus.bitrate}")
    if arm.dof != N_JOINTS:
        raise HardwareError(f"{where}: a Piper arm has {N_JOINTS} joints; arm '{arm.name}' has {arm.dof}")
    joints = [tuple(x) for x in get(raw, "joint_limits", list, where, [list(lim) for lim in arm.position_limits])]
    if len(joints) != N_JOINTS or any(len(x) != 2 for x in joints):
        raise HardwareError(f"{where}: joint_limits are {N_JOINTS} pairs [lower, upper] [rad]")
    # never wider than robot.toml's limits nor than the documented ones (PiperLimits.narrowed refuses those)
    joints = [(max(lo, dlo), min(hi, dhi)) for (lo, hi), (dlo, dhi) in zip(joints, arm.position_limits, strict=True)]
    g_open = get(raw, "gripper_open", float, where, 0.07)
    g_closed = get(raw, "gripper_closed", float, where, 0.0)
    if g_open == g_closed:
        raise HardwareError(f"{where}: gripper_open and gripper_closed [m] must differ")
    try:
        limits = DOCUMENTED_LIMITS.narrowed(joints, (min(g_open, g_closed), max(g_open, g_closed)))
    except ValueError as e:  # PiperRangeError: wider than the documented limits, or not finite
        raise HardwareError(f"{where}: {e}") from None
    effort = get(raw, "gripper_effort", float, where, 1.0)
    if not 0 <= effort <= GRIPPER_EFFORT_MAX:
        raise HardwareError(f"{where}: gripper_effort must be in [0, {GRIPPER_EFFORT_MAX:g}] N·m")
    levels = tuple(get(raw, "collision_levels", list, where, [5] * N_JOINTS))
    if len(levels) != N_JOINTS or not all(isinstance(v, int) and 0 <= v <= COLLISION_LEVEL_MAX for v in levels):
        raise HardwareError(f"{where}: collision_levels are {N_JOINTS} integers 0..{COLLISION_LEVEL_MAX} (0 = off)")
    speed = get(raw, "speed_percent", int, where, 100)
    if not 1 <= speed <= 100:
        raise HardwareError(f"{where}: speed_percent must be in 1..100")
    return PiperArmConfig(arm.name, bus, limits, g_open, g_closed, effort, levels, speed)
