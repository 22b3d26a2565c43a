"""A simulated CAN bus on a simulated clock: the real :class:`MotorBus` and silence rule, no threads, no sleeping.

Each motor answers every frame after ``latency`` [s] — unless its ``lost(k)`` says its k-th reply is lost, or
``delay`` is set — so hours of servo cycles with a chosen loss pattern run in seconds and reproduce exactly. It is
for the matching and silence logic only; the emulator (threads, a virtual bus, physics) covers the rest.
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Callable
from dataclasses import dataclass, field
from types import SimpleNamespace

import can

from xr1cli.hardware.config import MotorConfig
from xr1cli.hardware.damiao import protocol as dm
from xr1cli.hardware.damiao.driver import silence
from xr1cli.hardware.damiao.motorbus import MotorBus

SERVO_HZ = 100.0
FEEDBACK_TIMEOUT = 0.05  # [s] the defaults of hardware.toml
REPLY_TIMEOUT = 0.008  # [s]
MAX_REPLY_AGE = 0.025  # [s] what CanRobot derives from the two above


def motors(n: int) -> tuple[MotorConfig, ...]:
    return tuple(MotorConfig(f"j{i}", i + 1, i + 0x11, "DM4310") for i in range(n))


@dataclass
class SimMotor:
    config: MotorConfig
    lost: Callable[[int], bool] = lambda k: False  # is reply k (0, 1, ...) lost?
    delay: float = 0.0  # [s] extra latency from reply ``delay_from`` on
    delay_from: int = 0
    muted_from: int | None = None  # reply index from which it answers nothing
    replies: int = 0  # replies it was asked for so far


@dataclass
class SimTransport:
    """The subset of :class:`~xr1cli.hardware.bus.transport.Transport` that MotorBus uses, on a simulated clock."""

    motors: list[SimMotor]
    latency: float = 0.0003  # [s] frame + reply on a 1 Mbit/s bus
    now: float = 0.0  # [s] the simulated clock
    config: SimpleNamespace = field(default_factory=lambda: SimpleNamespace(reply_timeout=REPLY_TIMEOUT))
    _inbox: list = field(default_factory=list)
    _seq: itertools.count = field(default_factory=itertools.count)

    def clock(self) -> float:
        return self.now

    def send(self, arbitration_id: int, data: bytes) -> bool:
        can_id = (data[0] | data[1] << 8) if arbitration_id == dm.PARAM_ID else arbitration_id  # refresh: in data
        m = next(m for m in self.motors if m.config.can_id == can_id)
        k, m.replies = m.replies, m.replies + 1
        if m.lost(k) or (m.muted_from is not None and k >= m.muted_from):
            return True
        fb = dm.Feedback(can_id & 0xF, dm.MotorState.ENABLED, 0.0, 0.0, 0.0, 30, 30)
        msg = can.Message(arbitration_id=m.config.master_id, data=dm.pack_feedback(fb, m.config.expected_limits))
        at = self.now + self.latency + (m.delay if k >= m.delay_from else 0.0)
        heapq.heappush(self._inbox, (at, next(self._seq), msg))
        return True

    def recv(self, timeout: float) -> can.Message | None:
        if self._inbox and self._inbox[0][0] <= self.now + max(timeout, 0.0):
            at, _, msg = heapq.heappop(self._inbox)
            self.now = max(self.now, at)
            return msg
        self.now += max(timeout, 0.0)
        return None

    def drain(self) -> int:
        n = 0
        while self.recv(0) is not None:
            n += 1
        return n


@dataclass
class Trip:
    cycle: int  # servo cycle (0-based) in which the rule fired
    time: float  # [s] simulated
    motor: int
    why: str


def run(
    sim: list[SimMotor], cycles: int, on_cycle: Callable[[int, MotorBus], None] | None = None
) -> tuple[MotorBus, Trip | None]:
    """Servo cycles at SERVO_HZ: one MIT frame per motor, then the silence rule; stop at the first trip."""
    transport = SimTransport(sim)
    bus = MotorBus(transport, tuple(m.config for m in sim), MAX_REPLY_AGE, clock=transport.clock)  # type: ignore[arg-type]
    period, limit = 1.0 / SERVO_HZ, round(FEEDBACK_TIMEOUT * SERVO_HZ)
    bus.refresh_all(0.05)  # bring-up: every motor seen once
    hold = dm.MitCommand(0.0, 0.0, 10.0, 1.0, 0.0)
    start = transport.now
    for c in range(cycles):
        transport.now = max(transport.now, start + c * period)
        if on_cycle is not None:
            on_cycle(c, bus)
        bus.command([hold] * len(sim))
        for i, s in enumerate(bus.status):
            if (why := silence(s, transport.now, FEEDBACK_TIMEOUT, limit)) is not None:
                return bus, Trip(c, transport.now - start, i, why)
    return bus, None
