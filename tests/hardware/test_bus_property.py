"""Property: whatever the policy outputs, no MIT command outside the limits reaches the bus — positions, velocities,
per-step changes, gains, and the feed-forward torque (``min(torque_limit, TMAX)``).

Frames are captured by a third node on the virtual bus and decoded, as a bus analyser would see them. The tiny arm
(vertical joint axes) has no weight to carry; the ur5e rig has, with torque limits below its gravity torques, so
the feed-forward must be clipped on the bus.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import replace

import can
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from xr1cli.errors import SafetyError
from xr1cli.hardware.config import load_hardware
from xr1cli.hardware.damiao import protocol as dm
from xr1cli.hardware.robot.backend import CanRobot
from xr1cli.robots.description import load_robot


class Sniffer:
    def __init__(self, channel: str) -> None:
        self.bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
        self.reader = can.BufferedReader()
        self.notifier = can.Notifier(self.bus, [self.reader], timeout=0.05)

    def frames(self) -> list[can.Message]:
        out = []
        while (msg := self.reader.get_message(0)) is not None:
            out.append(msg)
        return out

    def close(self) -> None:
        self.notifier.stop()
        self.bus.shutdown()


@pytest.fixture
def rig(tiny, tolerant_hw, emulator):
    sniffer = Sniffer(tolerant_hw.bus.channel)
    with CanRobot(tiny, tolerant_hw, emulator=emulator) as robot:
        yield robot, sniffer
    sniffer.close()


LIMITED = {"shoulder_lift": 8.0, "elbow": 6.0}  # [N·m] below the ~18-22 N·m their gravity needs at home


@pytest.fixture(scope="module")
def ur5e_rig():
    d = load_robot("ur5e")
    hw = load_hardware(d)
    motors = tuple(replace(m, can_timeout=20_000, torque_limit=LIMITED.get(m.joint)) for m in hw.motors)
    bus = replace(hw.bus, send_timeout=0.02, reply_timeout=0.02)
    hw = replace(hw, motors=motors, bus=bus, feedback_timeout=1.0)
    with CanRobot(d, hw, emulate=True, cameras=()) as robot:
        sniffer = Sniffer(robot.bus_config.channel)  # its private virtual channel
        yield robot, sniffer
        sniffer.close()


values = st.one_of(
    st.floats(-3, 3),
    st.sampled_from([np.nan, np.inf, -np.inf, 1e9, -1e9, 1e300]),
    st.floats(allow_nan=True, allow_infinity=True),
)


def _send(robot: CanRobot, sniffer: Sniffer, actions: list[np.ndarray]) -> list[can.Message]:
    """Act, then return what the sniffer saw: at least 3 servo cycles after the last action, waited for by count
    (a loaded machine can leave this process unscheduled for 100 ms: a fixed sleep may see no cycle at all)."""
    for a in actions:
        with contextlib.suppress(SafetyError):
            robot.act(a)
        time.sleep(0.012)
    cycles, deadline = robot.bus.stats.cycles + 3, time.monotonic() + 5.0
    while robot.bus.stats.cycles < cycles and time.monotonic() < deadline:
        time.sleep(0.002)
    frames = sniffer.frames()
    ids = {m.can_id for m in robot.hardware.motors}
    while not any(f.arbitration_id in ids for f in frames) and time.monotonic() < deadline:  # the sniffer's reader
        time.sleep(0.005)
        frames += sniffer.frames()
    return frames


def _check_frames(robot: CanRobot, frames: list[can.Message]) -> dict[int, list[float]]:
    """Every MIT command on the bus within the limits; returns the torques sent, per motor index."""
    space, hw = robot.action_space, robot.hardware
    step = space.max_velocity * robot.control_period  # setpoints move no faster than the velocity limits
    by_id = {m.can_id: (i, m) for i, m in enumerate(hw.motors)}
    last: dict[int, float] = {}
    torques: dict[int, list[float]] = {}
    for msg in frames:
        if msg.arbitration_id not in by_id or dm.parse_special(bytes(msg.data)) is not None:
            continue  # feedback, refresh/parameter frames, enable/disable
        i, m = by_id[msg.arbitration_id]
        limits = robot.bus.status[i].limits
        cmd = dm.unpack_mit(bytes(msg.data), limits)
        q = m.from_motor(cmd.q)
        tol = 2 * limits.pmax / 65535 / abs(m.to_motor(1.0) - m.to_motor(0.0))
        assert space.low[i] - tol <= q <= space.high[i] + tol, f"{m.joint}: {q}"
        assert abs(cmd.dq) <= abs(m.velocity_to_motor(space.max_velocity[i])) + 0.02
        assert cmd.kp == pytest.approx(m.kp, abs=0.2) and cmd.kd == pytest.approx(m.kd, abs=0.01)
        tau_max = min(m.torque_limit or limits.tmax, limits.tmax)
        assert abs(cmd.tau) <= tau_max + 2 * limits.tmax / 4095, f"{m.joint}: tau {cmd.tau:+.3f} N·m"
        torques.setdefault(i, []).append(cmd.tau)
        if i in last:
            assert abs(q - last[i]) <= step[i] + tol, f"{m.joint} jumped {q - last[i]:+.4f}"
        last[i] = q
    assert robot.state.value in ("running", "hold")
    assert torques
    return torques


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(arrays(np.float64, 3, elements=values), min_size=1, max_size=6))
def test_no_command_outside_the_limits_reaches_the_bus(rig, actions: list[np.ndarray]) -> None:
    robot, sniffer = rig
    _check_frames(robot, _send(robot, sniffer, actions))


@settings(max_examples=15, deadline=None)
@given(st.lists(arrays(np.float64, 7, elements=values), min_size=1, max_size=5))
def test_no_torque_outside_the_limits_reaches_the_bus(ur5e_rig, actions: list[np.ndarray]) -> None:
    robot, sniffer = ur5e_rig
    _check_frames(robot, _send(robot, sniffer, actions))  # that the limit is reached (clipped): test_feedforward.py
