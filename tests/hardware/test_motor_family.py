"""Adding a motor family walks the steps of docs/hardware.md, "Adding a motor family", with a toy protocol: a
package of its own (protocol, driver, emulator, family) written into a temporary folder, ONE registry line, and a
motor driven through the same bring-up path as every family (hardware.toml -> the family's [[arms]] table ->
its driver -> CanRobot's bring-up and servo thread), on python-can's ``virtual`` bus."""

from __future__ import annotations

import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from xr1cli.errors import HardwareError
from xr1cli.hardware.config import load_hardware
from xr1cli.hardware.emulation.robots import emulate_robot
from xr1cli.hardware.families import FAMILIES
from xr1cli.hardware.robot.backend import CanRobot, SafeState

from .test_faults import wait_for

PROTOCOL = '''
"""The toy protocol: motor n (1-based) takes id 0x100 + n: position float32 big-endian [rad], D4 1 = enabled;
it answers every frame on 0x180 + n: its position float32 [rad], D4 its state (0 disabled, 1 enabled)."""

import struct

COMMAND, FEEDBACK = 0x100, 0x180


def encode(motor, q, enable):
    return COMMAND + motor, struct.pack(">fB3x", q, int(enable))


def decode(arb, data):
    """(motor, position, enabled), or None for a frame that is not toy feedback."""
    if not FEEDBACK < arb <= FEEDBACK + 0x7F or len(data) != 8:
        return None
    q, state = struct.unpack(">fB3x", data)
    return arb - FEEDBACK, q, state == 1
'''

DRIVER = """
import time

import numpy as np

from xr1cli.errors import HardwareError
from xr1cli.hardware.robot.driver import ArmDriver, Fault

from toyfamily import protocol


class ToyDriver(ArmDriver):
    name = "toy"

    def __init__(self, config, bus, rows, feedback_timeout):
        self.config, self.bus_config, self.rows = config, bus, rows
        self.label = f"arm '{config.arm}' on {bus.interface}:{bus.channel}"
        self.q, self.t = np.full(len(rows), np.nan), np.zeros(len(rows))
        self.enabled = np.zeros(len(rows), dtype=bool)
        self.timeout, self._cycles, self._silent, self._heard = feedback_timeout, 0, 0, False

    def _read(self):
        while (msg := self.transport.recv(0)) is not None:
            if (fb := protocol.decode(msg.arbitration_id, bytes(msg.data))) is not None and fb[0] <= len(self.rows):
                motor, q, on = fb
                self.q[motor - 1], self.enabled[motor - 1], self.t[motor - 1] = q, on, time.monotonic()
                self._heard = True

    def _send(self, q, enable):
        for motor, x in enumerate(q, start=1):
            self.transport.send(*protocol.encode(motor, float(x), enable))

    def _await(self, done, timeout):
        deadline = time.monotonic() + timeout
        while not done():
            self.stop_requested()
            if time.monotonic() > deadline:
                return False
            time.sleep(0.002)
            self._read()
        return True

    def bring_up(self):
        since = time.monotonic()
        self._send(np.zeros(len(self.rows)), False)  # asks every motor where it is
        if not self._await(lambda: bool(np.all(self.t > since)), 1.0):
            raise HardwareError(f"{self.label}: a toy motor does not answer")
        self._send(self.q.copy(), True)
        if not self._await(lambda: bool(self.enabled.all()), 1.0):
            raise HardwareError(f"{self.label}: a toy motor does not enable")

    def confirm_running(self, since):
        if not self._await(lambda: bool(self.enabled.all() and np.all(self.t > since)), 1.0):
            raise HardwareError(f"{self.label}: not running")

    def measured(self):
        if not np.all(np.isfinite(self.q)):
            raise HardwareError(f"{self.label}: no feedback yet")
        return self.q.copy()

    def command(self, q, dq):
        self._read()
        self._send(q, True)
        self._cycles += 1
        self._silent = 0 if self._heard else self._silent + 1
        self._heard = False

    def refresh(self):
        self._read()

    def check(self, now, silent_cycles):
        if self._silent >= silent_cycles and now - self.oldest_feedback() > self.timeout:
            return Fault(f"arm '{self.config.arm}': no toy feedback", arm=self.config.arm)
        return None

    def oldest_feedback(self):
        return float(self.t.min())

    def answered_after(self, t):
        return bool(np.all(self.t > t))

    def accept_jump(self):
        pass

    def disable(self, timeout):
        if self.transport is None:
            return True
        self._send(np.nan_to_num(self.q), False)
        return self._await(lambda: not self.enabled.any(), timeout) if timeout > 0 else False

    def clear_faults(self):
        pass

    @property
    def cycles(self):
        return self._cycles
"""

EMULATOR = '''
import threading

import can

from xr1cli.hardware.bus.ports import VirtualPort

from toyfamily import protocol


class ToyMotors:
    """Toy motors that go where they are told at once and answer every frame."""

    plant = None

    def __init__(self, n, channel):
        self.q, self.enabled, self.frames = [0.1 * (i + 1) for i in range(n)], [False] * n, 0
        self.port, self.channel, self._running = VirtualPort(channel), channel, True
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()

    def _loop(self):
        while self._running:
            msg = self.port.recv(0.01)
            if msg is None or not protocol.COMMAND < msg.arbitration_id <= protocol.COMMAND + len(self.q):
                continue
            self.frames += 1
            i = msg.arbitration_id - protocol.COMMAND - 1
            q, on = protocol.decode(protocol.FEEDBACK + i + 1, bytes(msg.data))[1:]
            self.enabled[i] = on
            if on:
                self.q[i] = q
            arb, data = protocol.encode(i + 1, self.q[i], self.enabled[i])
            self.port.send(can.Message(arbitration_id=arb + protocol.FEEDBACK - protocol.COMMAND, data=data,
                                       is_extended_id=False))

    def endpoints(self):
        return {}

    def stop(self):
        self._running = False
        self._thread.join(timeout=1.0)
        self.port.close()
'''

FAMILY = """
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from xr1cli.hardware.config.schema import BusConfig
from xr1cli.hardware.config.tables import bus, get
from xr1cli.hardware.families import MotorFamily
from xr1cli.hardware.robot.driver import action_rows

from toyfamily.driver import ToyDriver
from toyfamily.emulator import ToyMotors


@dataclass(frozen=True)
class ToyArmConfig:
    arm: str
    bus: BusConfig
    driver: ClassVar[str] = "toy"


class ToyFamily(MotorFamily):
    name, title, arm_keys = "toy", "Toy", ("name", "driver", "bus")
    made = 0  # drivers made through the registry

    def parse_arm(self, raw, arm, where):
        return ToyArmConfig(arm.name, bus(get(raw, "bus", dict, where), f"{where} bus"))

    def make_drivers(self, description, hardware, buses):
        rows = action_rows(description)
        out = []
        for config in hardware.arms_of(self.name):
            arm = description.arm(config.arm)
            arm_rows = np.array([rows[j] for j in (*arm.joints, f"{arm.name}_gripper")])
            out.append(ToyDriver(config, buses[config.arm], arm_rows, hardware.feedback_timeout))
        ToyFamily.made += len(out)
        return out

    def emulate(self, description, hardware, channels, plant=None, **options):
        (config,) = hardware.arms_of(self.name)
        return ToyMotors(description.arm(config.arm).dof + 1, channels[config.arm])


FAMILY = ToyFamily()
"""

HARDWARE = """
[[arms]]
name = "arm"
driver = "toy"
[arms.bus]
interface = "virtual"
channel = "toy-family-test"

[control]
servo_hz = 100.0
feedback_timeout = 0.5
"""


@pytest.fixture
def toy_package(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Step 1: the family's package (here outside the project: any importable package will do)."""
    package = tmp_path / "toyfamily"
    package.mkdir()
    for name, text in (("__init__", '"""The toy motor family."""'), ("protocol", PROTOCOL), ("driver", DRIVER),
                       ("emulator", EMULATOR), ("family", FAMILY)):  # fmt: skip
        (package / f"{name}.py").write_text(textwrap.dedent(text).lstrip())
    monkeypatch.syspath_prepend(str(tmp_path))
    (tmp_path / "hardware.toml").write_text(HARDWARE)
    yield tmp_path / "hardware.toml"
    for module in [m for m in sys.modules if m == "toyfamily" or m.startswith("toyfamily.")]:
        del sys.modules[module]


def test_without_its_registry_line_the_family_does_not_exist(tiny, toy_package: Path) -> None:
    with pytest.raises(HardwareError, match=r"arms\[0\]: unknown key 'bus' \(valid: name, driver\)$"):
        load_hardware(tiny, toy_package)  # nothing knows the toy table's keys
    toy_package.write_text('[[arms]]\nname = "arm"\ndriver = "toy"\n')
    with pytest.raises(HardwareError, match=r"arms\[0\]: driver 'toy' is not one of damiao, piper$"):
        load_hardware(tiny, toy_package)
    assert "toyfamily.family" not in sys.modules  # no path reaches the package but the registry


def test_a_registered_family_drives_its_motors_through_the_bring_up(tiny, toy_package, monkeypatch) -> None:
    monkeypatch.setitem(FAMILIES, "toy", "toyfamily.family:FAMILY")  # step 2: the one registry line
    hw = load_hardware(tiny, toy_package)
    assert hw.driver_of("arm") == "toy" and hw.motors == () and hw.bus is None
    motors = emulate_robot(tiny, hw, {"arm": "toy-family-test"})  # its emulator, found through the registry
    family = sys.modules["toyfamily.family"].ToyFamily
    try:
        assert type(motors).__module__ == "toyfamily.emulator"
        with CanRobot(tiny, hw) as robot:  # the bring-up path of every family: registry -> driver -> servo
            assert family.made == 1 and type(robot.drivers[0]).__module__ == "toyfamily.driver"
            assert all(motors.enabled) and robot.state is SafeState.HOLD
            target = np.array([0.4, -0.3, 0.5])
            deadline = time.monotonic() + 5.0
            while np.abs(np.array(motors.q) - target).max() > 1e-3 and time.monotonic() < deadline:
                robot.act(target)
                time.sleep(robot.control_period)
            assert np.allclose(motors.q, target, atol=1e-3), motors.q
            wait_for(lambda: np.allclose(robot.observe().state(tiny), target, atol=1e-3))
        assert not any(motors.enabled)  # closing the robot disabled them through the toy driver
    finally:
        motors.stop()


def test_its_arms_table_is_read_strictly_like_every_other(tiny, toy_package, monkeypatch) -> None:
    monkeypatch.setitem(FAMILIES, "toy", "toyfamily.family:FAMILY")
    toy_package.write_text(HARDWARE.replace('driver = "toy"', 'driver = "toy"\nbuss = 1'))
    with pytest.raises(HardwareError, match=r"unknown key 'buss' \(did you mean 'bus'\? valid: name, driver, bus\)"):
        load_hardware(tiny, toy_package)
