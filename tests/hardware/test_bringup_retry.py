"""Bring-up retries its idempotent frames (parameter reads and writes, refresh, enable) a bounded number of times:
an emulator that loses the first two answers of a kind still connects; one that loses every answer is named."""

from __future__ import annotations

import pytest

from xr1cli.errors import HardwareError
from xr1cli.hardware.damiao.motorbus import TRIES
from xr1cli.hardware.robot.backend import CanRobot, SafeState


@pytest.mark.parametrize("kind", ["read", "write", "refresh", "enable"])
def test_the_first_two_answers_lost_still_connects(tiny, tiny_hw, emulator, kind: str) -> None:
    emulator.faults.drop_first[(2, kind)] = 2
    with CanRobot(tiny, tiny_hw, emulator=emulator) as robot:
        assert robot.state is SafeState.HOLD
        assert all(m.enabled for m in emulator.motors)
    assert emulator.faults.drop_first[(2, kind)] == 0  # both were asked for again, and answered the third time


@pytest.mark.parametrize(
    ("kind", "message"),
    [
        ("read", rf"motor 'elbow' \(CAN id 0x02\) does not answer a parameter read of register 21 \({TRIES} tries"),
        ("write", rf"motor 'elbow' \(CAN id 0x02\) does not acknowledge a parameter write of register 9 \({TRIES}"),
        ("refresh", rf"no answer to refresh from motor\(s\) 'elbow' \(0x02\) on virtual:\S+ after {TRIES} tries$"),
        ("enable", rf"no answer to enable from motor\(s\) 'elbow' \(0x02\) on virtual:\S+ after {TRIES} tries$"),
    ],
)
def test_answers_lost_every_try_end_in_one_clear_error(tiny, tiny_hw, emulator, kind: str, message: str) -> None:
    emulator.faults.drop_first[(2, kind)] = TRIES
    with pytest.raises(HardwareError, match=message):
        CanRobot(tiny, tiny_hw, emulator=emulator).connect()
    assert not any(m.enabled for m in emulator.motors)
