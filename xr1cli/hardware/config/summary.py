"""One line saying what a valid ``hardware.toml`` describes (``xr1 hw check --hardware FILE``): its arms and
their drivers, the Damiao motors, the buses, leaders and cameras. Reading the file opens no bus."""

from __future__ import annotations

from xr1cli.hardware.config.schema import HardwareDescription
from xr1cli.robots.description import RobotDescription


def _count(n: int, what: str) -> str:
    return f"{n} {what}" if n == 1 else f"{n} {what}s"


def summary(description: RobotDescription, hw: HardwareDescription) -> str:
    """``PATH OK: robot 'R', 2 arms (left: piper, right: piper), 0 Damiao motors, 2 buses (socketcan:can0, ...)``."""
    arms = ", ".join(f"{a.name}: {hw.driver_of(a.name)}" for a in description.arms)
    buses = ([hw.bus] if hw.motors and hw.bus is not None else []) + [a.bus for a in hw.arms]
    parts = [
        f"{_count(len(description.arms), 'arm')} ({arms})",
        _count(len(hw.motors), "Damiao motor"),
        f"{len(buses)} bus{'' if len(buses) == 1 else 'es'} ({', '.join(f'{b.interface}:{b.channel}' for b in buses)})",
    ]
    if hw.leaders:
        parts.append(
            f"{_count(len(hw.leaders), 'leader')} ({', '.join(f'{x.name} -> {x.follows}' for x in hw.leaders)})"
        )
    if hw.cameras:
        parts.append(_count(len(hw.cameras), "camera"))
    return f"{hw.path} OK: robot '{description.name}', " + ", ".join(parts) + " (no bus opened)"
