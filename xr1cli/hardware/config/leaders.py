"""``[[leaders]]`` of ``hardware.toml``: Piper arms in teaching-input mode that give the targets of an arm."""

from __future__ import annotations

from typing import Any

from xr1cli.errors import HardwareError
from xr1cli.hardware.config.schema import LEADER_KEYS, LeaderConfig
from xr1cli.hardware.config.tables import bus as read_bus
from xr1cli.hardware.config.tables import get, strict
from xr1cli.hardware.piper.fields import BITRATE, DOCUMENTED_LIMITS, N_JOINTS
from xr1cli.robots.description import RobotDescription


def leaders(
    raw: dict[str, Any], description: RobotDescription, taken: dict[tuple[str, str], str], where: str
) -> tuple[LeaderConfig, ...]:
    """``[[leaders]]``: each follows a distinct 6-joint arm, on a 1 Mbit/s bus that no follower arm uses (``taken``:
    (interface, channel) -> whose bus it is)."""
    arm_names = [a.name for a in description.arms]
    taken = dict(taken)
    found: list[LeaderConfig] = []
    for i, t in enumerate(get(raw, "leaders", list, where, [])):
        w = f"{where} leaders[{i}]"
        strict(t, LEADER_KEYS, w)
        name = get(t, "name", str, w)
        follows = get(t, "follows", str, w)
        if follows not in arm_names:
            raise HardwareError(
                f"{w}: follows '{follows}', not an arm of robot '{description.name}' (valid: {', '.join(arm_names)})"
            )
        if description.arm(follows).dof != N_JOINTS:
            raise HardwareError(
                f"{w}: a Piper leader has {N_JOINTS} joints; arm '{follows}' has {description.arm(follows).dof}"
            )
        b = read_bus(get(t, "bus", dict, w), f"{w} bus")
        if b.bitrate != BITRATE:
            raise HardwareError(f"{w} bus: a Piper leader's bus runs at {BITRATE} bit/s, not {b.bitrate}")
        if (b.interface, b.channel) in taken:
            raise HardwareError(
                f"{w}: bus {b.interface}:{b.channel} is already {taken[(b.interface, b.channel)]}'s;"
                " a leader needs a bus of its own"
            )
        taken[(b.interface, b.channel)] = f"leader '{name}'"
        timeout = get(t, "timeout", float, w, 0.1)
        if not 0 < timeout <= 10:
            raise HardwareError(f"{w}: timeout must be in (0, 10] s, got {timeout:g}")
        g_open = get(t, "gripper_open", float, w, 0.07)
        g_closed = get(t, "gripper_closed", float, w, 0.0)
        lo, hi = DOCUMENTED_LIMITS.gripper
        if g_open == g_closed or not all(lo <= g <= hi for g in (g_open, g_closed)):
            raise HardwareError(f"{w}: gripper_open and gripper_closed [m] must differ and lie in [{lo:g}, {hi:g}]")
        found.append(LeaderConfig(name, follows, b, timeout, g_open, g_closed))
    for key, what in (("name", "are named '{}'"), ("follows", "follow arm '{}'")):
        values = [getattr(x, key) for x in found]
        if dup := next((v for v in values if values.count(v) > 1), None):
            raise HardwareError(f"{where}: two leaders {what.format(dup)}")
    return tuple(sorted(found, key=lambda x: arm_names.index(x.follows)))
