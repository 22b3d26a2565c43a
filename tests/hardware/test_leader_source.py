"""Leader arms on a real python-can virtual bus: frames -> angles, implausible frames ignored and counted, stale
leaders, the emulated leader's replay, and the `[[leaders]]` entries of hardware.toml."""

from __future__ import annotations

import itertools
import math
import struct
import time
import tomllib
from pathlib import Path

import can
import numpy as np
import pytest

from xr1cli.errors import HardwareError
from xr1cli.hardware.config import BusConfig, LeaderConfig, load_hardware, parse_hardware
from xr1cli.hardware.emulation.piper_leader import LeaderTrajectory, PiperLeaderEmulator
from xr1cli.hardware.piper import protocol as pp
from xr1cli.hardware.piper.leader import LeaderArm, LeaderState
from xr1cli.robots.description import load_robot

_channels = itertools.count()
MAGIC_HW = Path(__file__).parents[2] / "robots" / "agilex_dual" / "hardware.toml"


def _config(timeout: float = 0.1) -> LeaderConfig:
    return LeaderConfig("left_leader", "left", BusConfig("virtual", f"leader-test-{next(_channels)}"), timeout)


def _wait(predicate, timeout: float = 5.0) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.005)


@pytest.fixture
def wire():
    """A leader's bus: (the source reading it, the other end to send leader frames from)."""
    config = _config()
    arm = LeaderArm(config)
    sender = can.Bus(interface="virtual", channel=config.bus.channel, receive_own_messages=False)
    yield arm, lambda arb, data: sender.send(can.Message(arbitration_id=arb, data=data, is_extended_id=False))
    sender.shutdown()
    arm.close()


def test_leader_frames_round_trip_through_the_source(wire) -> None:
    arm, send = wire
    lim = pp.DOCUMENTED_LIMITS
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = [rng.uniform(lo, hi) for lo, hi in lim.joints]
        stroke = float(rng.uniform(*lim.gripper))
        for arb, data in (*pp.encode_joint_targets(q), pp.encode_gripper(pp.GripperCommand(stroke=stroke))):
            send(arb, data)
        _wait(lambda q=q: np.allclose(arm.reading().q, q, atol=1e-5))  # the codes are 0.001 deg
        r = arm.reading()
        assert abs(r.stroke - stroke) <= 1e-6 and r.age < 1.0
    assert arm.state.bad_frames == 0 and arm.state.frames == 80


def test_implausible_frames_are_ignored_and_counted(wire) -> None:
    arm, send = wire
    q = [0.1, 1.0, -1.0, 0.2, -0.3, 0.4]
    for arb, data in (*pp.encode_joint_targets(q), pp.encode_gripper(pp.GripperCommand(stroke=0.03))):
        send(arb, data)
    _wait(lambda: arm.state.frames == 4)
    deg = 1000  # codes per degree
    bad = [
        (0x155, struct.pack(">ii", 200 * deg, 0)),  # J1 at 200 deg: past the +-150 deg stop by far more than 0.2 rad
        (0x156, struct.pack(">ii", 0, -130 * deg)),  # J4 at -130 deg (limit +-100)
        (0x157, struct.pack(">ii", 0, 2**31 - 1)),  # J6 at the int32 edge
        (0x159, struct.pack(">iHBB", 100_000, 1000, 1, 0)),  # a 100 mm stroke (the jaws open 70)
        (0x159, struct.pack(">iHBB", 30_000, 1000, 9, 0)),  # gripper code 9 does not exist
        (0x155, bytes(7)),  # DLC 7
    ]
    for arb, data in bad:
        send(arb, data)
    send(0x2A1, bytes(8))  # a leader's own status report: not a leader frame, not garbage either
    _wait(lambda: arm.state.frames == 4 + len(bad) and arm.state.other_frames == 1)
    assert arm.state.bad_frames == len(bad)
    r = arm.reading()
    np.testing.assert_allclose(r.q, q, atol=1e-5)  # nothing of the bad frames got through
    assert abs(r.stroke - 0.03) < 1e-6
    # just past the limit (within 0.2 rad: a real arm's encoder at its stop) is still taken
    send(0x155, struct.pack(">ii", 155 * deg, 0))
    _wait(lambda: arm.state.frames == 4 + len(bad) + 1)
    assert arm.state.bad_frames == len(bad) and math.isclose(arm.reading().q[0], math.radians(155), abs_tol=1e-5)


def test_a_leader_is_stale_when_one_frame_id_stops() -> None:
    config = _config(timeout=0.1)
    state = LeaderState()
    for arb in (0x155, 0x156, 0x157):
        state.take(arb, struct.pack(">ii", 0, 0), now=10.0)
    state.take(0x159, struct.pack(">iHBB", 0, 0, 1, 0), now=10.0)
    assert state.reading(10.05).age == pytest.approx(0.05)
    state.take(0x155, struct.pack(">ii", 0, 0), now=10.2)  # 0x156, 0x157, 0x159 stopped
    state.take(0x159, struct.pack(">iHBB", 0, 0, 1, 0), now=10.2)
    state.take(0x157, struct.pack(">ii", 0, 0), now=10.2)
    arm = LeaderArm.__new__(LeaderArm)  # the fault line only needs the config
    arm.leader = config
    assert arm.stale_line(state.reading(10.09)) is None
    line = arm.stale_line(state.reading(10.21))
    assert line is not None and "\n" not in line
    assert f"leader 'left_leader' (follows 'left', virtual:{config.bus.channel}) is stale" in line
    assert "no complete set for 210 ms" in line and "timeout 100 ms" in line
    assert "no frames yet" in (arm.stale_line(LeaderState().reading(0.0)) or "")


def test_the_emulated_leader_replays_its_trajectory_and_can_go_silent() -> None:
    config = _config(timeout=0.1)
    t = np.linspace(0.0, 1.0, 21)
    q = np.stack([0.5 * np.sin(2 * np.pi * t + j) for j in range(6)], 1) + np.array([0, 1.5, -1.5, 0, 0, 0])
    trajectory = LeaderTrajectory(t, q, 0.035 + 0.03 * np.sin(2 * np.pi * t))
    with PiperLeaderEmulator(silent_after=1.5) as emulator:
        emulator.start_virtual(config.bus.channel)
        arm = LeaderArm(config)
        try:
            started = emulator.play(trajectory)
            arm.wait_fresh(started, 2.0)
            errors = []
            while not emulator.done:
                now = time.monotonic()
                r = arm.reading(now)
                expect, _ = trajectory.at(now - started)
                # a frame is at most a period (5 ms) old plus scheduling: the trajectory moves <= 3.2 rad/s
                errors.append(np.abs(r.q - expect).max())
                time.sleep(0.01)
            assert np.median(errors) < 0.05, errors
            assert arm.stale_line(arm.reading()) is None
            time.sleep(0.8)  # past silent_after + timeout
            line = arm.stale_line(arm.reading())
            assert line is not None and "is stale" in line
            assert arm.state.bad_frames == 0 and emulator.errors == 0
        finally:
            arm.close()


def test_a_silent_bus_fails_the_start_in_one_line() -> None:
    arm = LeaderArm(_config())
    try:
        with pytest.raises(HardwareError, match=r"^leader 'left_leader' \(virtual:leader-test-\d+\): no joint"):
            arm.wait_fresh(time.monotonic(), 0.1)
    finally:
        arm.close()


# -- hardware.toml ---------------------------------------------------------------------------------
def test_the_cobot_magic_has_two_leaders_on_can2_and_can3() -> None:
    hw = load_hardware(load_robot("agilex_dual"))
    assert [(x.name, x.follows, x.bus.interface, x.bus.channel) for x in hw.leaders] == [
        ("left_leader", "left", "socketcan", "can2"),
        ("right_leader", "right", "socketcan", "can3"),
    ]
    assert all(x.timeout == 0.1 and x.command(0.07) == 0.0 and x.command(0.0) == 1.0 for x in hw.leaders)


def _leader(**over) -> dict:
    entry = {
        "name": "left_leader",
        "follows": "left",
        "bus": {"interface": "socketcan", "channel": "can2", "bitrate": 1_000_000},
    }
    return {k: v for k, v in {**entry, **over}.items() if v is not None}


@pytest.mark.parametrize(
    ("leaders", "needle"),
    [
        (
            [_leader(follows="middle")],
            "leaders[0]: follows 'middle', not an arm of robot 'agilex_dual' (valid: left, right)",
        ),
        ([_leader(bus=None)], "leaders[0]: missing field 'bus'"),
        ([_leader(name=None)], "leaders[0]: missing field 'name'"),
        ([_leader(bus={"interface": "socketcan", "channel": "can0"})], "bus socketcan:can0 is already arm 'left''s"),
        ([_leader(bus={"interface": "bogus", "channel": "x"})], "interface 'bogus' is not one of socketcan"),
        ([_leader(bus={"interface": "socketcan", "channel": "can2", "bitrate": 500_000})], "runs at 1000000 bit/s"),
        ([_leader(timeout=0.0)], "timeout must be in (0, 10] s"),
        ([_leader(gripper_open=0.1)], "gripper_open and gripper_closed [m] must differ and lie in [0, 0.07]"),
        (
            [_leader(), _leader(name="other", bus={"interface": "socketcan", "channel": "can3"})],
            "two leaders follow arm 'left'",
        ),
        (
            [_leader(), _leader(follows="right", bus={"interface": "socketcan", "channel": "can2"})],
            "leaders[1]: bus socketcan:can2 is already leader 'left_leader''s",
        ),
    ],
)
def test_bad_leader_entries_are_one_line_errors(leaders: list[dict], needle: str) -> None:
    raw = tomllib.loads(MAGIC_HW.read_text())
    raw["leaders"] = leaders
    with pytest.raises(HardwareError) as e:
        parse_hardware(raw, load_robot("agilex_dual"), MAGIC_HW)
    assert needle in str(e.value) and "\n" not in str(e.value)
