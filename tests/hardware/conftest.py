"""Fixtures: the tiny_arm test robot, its hardware description, and emulators serving private virtual channels."""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path

import pytest

from xr1cli.hardware.config import HardwareDescription, load_hardware
from xr1cli.hardware.emulation.damiao_emulator import Emulator
from xr1cli.robots.description import RobotDescription, load_robot

TINY = Path(__file__).parent / "robots" / "tiny_arm"
_channels = itertools.count()


@pytest.fixture
def tiny() -> RobotDescription:
    return load_robot(TINY)


@pytest.fixture
def tiny_hw(tiny: RobotDescription) -> HardwareDescription:
    """The fixture's hardware.toml on a channel of its own (tests never share a virtual bus)."""
    hw = load_hardware(tiny)
    return replace(hw, bus=replace(hw.bus, channel=f"tiny-test-{next(_channels)}"))


@pytest.fixture
def tolerant_hw(tiny_hw: HardwareDescription) -> HardwareDescription:
    """Timeouts for a loaded 2-core machine, for tests about something else than timeouts (test_faults.py
    exercises the defaults)."""
    bus = replace(tiny_hw.bus, send_timeout=0.02, reply_timeout=0.02)
    motors = tuple(replace(m, can_timeout=20_000) for m in tiny_hw.motors)  # motor watchdogs: 1 s
    return replace(tiny_hw, feedback_timeout=1.0, bus=bus, motors=motors)


@pytest.fixture
def emulator(tiny: RobotDescription, tiny_hw: HardwareDescription) -> Iterator[Emulator]:
    emu = Emulator(tiny, tiny_hw)
    emu.start_virtual()
    yield emu
    emu.stop()


def physics_for(
    emulator: Emulator, seconds: float, each: Callable[[], object] | None = None, period: float = 0.005
) -> None:
    """Call ``each`` every ``period`` [s] until the emulator's physics clock advanced ``seconds``.

    The emulated motors' physics keeps up with the wall clock only when the machine lets it; on a loaded machine it
    falls behind (and skips ahead). Waiting on its clock makes "the arm had 0.5 s to get there" mean what it says.
    A wall-clock guard (60x) ends a hang.
    """
    start, wall_end = emulator.plant.time, time.monotonic() + 60 * seconds + 5
    while emulator.plant.time - start < seconds:
        if time.monotonic() > wall_end:
            raise AssertionError(f"the emulator's physics did not advance {seconds} s")
        if each is not None:
            each()
        time.sleep(period)
