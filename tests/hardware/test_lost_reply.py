"""One lost feedback reply must not blind its motor for good.

Replies carry no sequence number, so the bus matches them to frames in order. After a lost reply every later reply
would answer the frame before the newest one (stale) forever, and the robot would disable itself for "no fresh
feedback". The bus resynchronizes: after two stale-with-backlog replies it skips that motor for one cycle, writes
its unanswered frames off, and matches again. A motor whose replies are really late stays stale (test_faults.py).
"""

from __future__ import annotations

import time

from xr1cli.hardware.robot.backend import CanRobot, SafeState


def test_an_isolated_lost_reply_is_recovered_from(tiny, tolerant_hw, emulator) -> None:
    with CanRobot(tiny, tolerant_hw, emulator=emulator) as robot:
        elbow = robot.bus.status[1]
        time.sleep(0.2)
        cid = elbow.config.can_id
        missed = robot.bus.stats.missed.get(cid, 0)
        emulator.faults.drop[cid] = 1.0
        while robot.bus.stats.missed.get(cid, 0) == missed:  # until one reply is lost
            time.sleep(0.0005)
        emulator.faults.drop.clear()
        time.sleep(0.3)
        stale_after_loss = robot.bus.stats.stale
        time.sleep(0.4)  # well under feedback_timeout (1 s): the motor must be fresh again by now
        # fresh within the last few cycles (counted, not timed: a stall of this process is not a blind motor)
        assert elbow.silent_cycles <= 3, f"{elbow.silent_cycles} cycles; stale replies: {robot.bus.stats.stale}"
        assert robot.state is not SafeState.DISABLED, robot.reason
        # matching again: not a stale reply every cycle (~40 in 0.4 s); a stall may make one or two late
        assert robot.bus.stats.stale - stale_after_loss <= 5


def test_five_percent_random_reply_loss_does_not_trip(tiny, tiny_hw, emulator) -> None:
    """Default host timeouts (feedback 50 ms), every motor losing 5 % of its replies at random for 3 s of physics:
    the robot keeps running (the 60 s figure is benchmarks/lossy_bus.py's; the property tests: test_silence_rule.py)."""
    from dataclasses import replace

    import numpy as np

    from .conftest import physics_for

    hw = replace(tiny_hw, motors=tuple(replace(m, can_timeout=20_000) for m in tiny_hw.motors))
    with CanRobot(tiny, hw, emulator=emulator) as robot:
        emulator.faults.drop.update({m.can_id: 0.05 for m in hw.motors})
        target = np.array([0.4, 0.2, 0.3])
        physics_for(emulator, 3.0, lambda: robot.act(target), period=robot.control_period / 2)
        assert robot.state is SafeState.RUNNING, robot.reason
        assert sum(robot.bus.stats.missed.values()) > 10  # replies were lost, and matched around
