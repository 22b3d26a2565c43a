"""Leader arms: Piper arms in teaching-input mode, read from their own buses (xr1 never sends to them).

A leader arm (control mode 0x06, "linkage teaching input") does not obey commands: it *sends* the joint command
frames 0x155-0x157 (J1,J2 / J3,J4 / J5,J6, int32 [0.001 deg]) and the gripper frame 0x159 (stroke int32
[0.001 mm]) a follower would obey, about every 5 ms. :class:`LeaderState` decodes them (the codec of
:mod:`xr1cli.hardware.piper.protocol`) into the latest joint angles [rad] and stroke [m], with the time each field was last
heard; :class:`LeaderArm` feeds it from a python-can bus through the :class:`~xr1cli.hardware.bus.transport.Transport`
reader thread.

Frames that cannot be a real arm's — the wrong length, a gripper code the protocol does not define, an angle more
than :data:`~xr1cli.hardware.piper.feedback_state.ANGLE_MARGIN` past the documented limits, a stroke outside
:data:`~xr1cli.hardware.piper.feedback_state.STROKE_RANGE` — are ignored and counted (``bad_frames``): one corrupted frame
must not become a follower target. Other ids (a leader also reports its status and feedback) are counted in
``other_frames`` and otherwise ignored.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from dataclasses import dataclass, field

import can
import numpy as np

from xr1cli.errors import HardwareError
from xr1cli.hardware.bus.transport import Transport
from xr1cli.hardware.config import LeaderConfig
from xr1cli.hardware.piper import protocol as pp
from xr1cli.hardware.piper.feedback_state import ANGLE_MARGIN, STROKE_RANGE

LEADER_IDS = (*pp.JOINT_TARGET_IDS, pp.GRIPPER_ID)  # what a complete, fresh reading needs


@dataclass(frozen=True)
class LeaderReading:
    """A leader's latest joint angles and stroke, and how old the oldest of their frames is."""

    q: np.ndarray  # (6,) [rad] J1..J6
    stroke: float  # [m]
    age: float  # [s] since the oldest of 0x155, 0x156, 0x157, 0x159 was last heard (inf: one never was)


@dataclass
class LeaderState:
    """The decoded state of one leader; :meth:`take` is called for every frame (thread-safe)."""

    q: np.ndarray = field(default_factory=lambda: np.full(pp.N_JOINTS, np.nan))  # [rad]
    stroke: float = float("nan")  # [m]
    heard: dict[int, float] = field(default_factory=dict)  # frame id -> time.monotonic() it was last taken
    frames: int = 0  # leader frames taken (good and bad)
    bad_frames: int = 0  # leader frames that cannot be real: ignored
    other_frames: int = 0  # frames on other ids: ignored
    last_bad: str = ""

    def __post_init__(self) -> None:
        self._lock = threading.Lock()

    def take(self, arb: int, data: bytes, now: float) -> None:
        """Decode one frame received at ``now`` [s, time.monotonic()] into this state, or count it."""
        if arb not in LEADER_IDS:
            self.other_frames += 1
            return
        with self._lock:
            self.frames += 1
            try:
                if arb == pp.GRIPPER_ID:
                    stroke = pp.decode_gripper(data).stroke
                    if not STROKE_RANGE[0] <= stroke <= STROKE_RANGE[1]:
                        raise pp.PiperFrameError(f"gripper stroke {stroke * 1000:.1f} mm")
                    self.stroke = stroke
                else:
                    k = pp.JOINT_TARGET_IDS.index(arb)
                    angles = pp.decode_joint_pair(data)
                    for j, x in zip((2 * k, 2 * k + 1), angles, strict=True):
                        lo, hi = pp.DOCUMENTED_LIMITS.joints[j]
                        if not lo - ANGLE_MARGIN <= x <= hi + ANGLE_MARGIN:
                            raise pp.PiperFrameError(f"J{j + 1} angle {math.degrees(x):.1f} deg")
                    self.q[2 * k : 2 * k + 2] = angles
            except pp.PiperFrameError as e:
                self.bad_frames += 1
                self.last_bad = f"0x{arb:03X}: {e}"
                return
            self.heard[arb] = now

    def reading(self, now: float) -> LeaderReading:
        """The latest values at ``now`` [s, time.monotonic()]."""
        with self._lock:
            oldest = min((self.heard.get(i, -math.inf) for i in LEADER_IDS), default=-math.inf)
            return LeaderReading(self.q.copy(), self.stroke, now - oldest)

    def heard_since(self, t: float) -> bool:
        """Whether every leader frame id was taken after ``t`` [s, time.monotonic()]."""
        with self._lock:
            return all(self.heard.get(i, -math.inf) > t for i in LEADER_IDS)


class LeaderArm(Transport):
    """One leader on its bus: the transport's reader thread decodes every frame into :attr:`state`.

    Nothing is ever sent: a leader needs no command, and a frame sent here could only reach the leader.

    Raises:
        HardwareError: the bus cannot be opened (one line naming the leader and the bus).
    """

    def __init__(self, config: LeaderConfig, bus: can.BusABC | None = None) -> None:
        self.leader = config
        self.state = LeaderState()  # before the reader thread starts (Transport.__init__)
        try:
            super().__init__(config.bus, bus)
        except HardwareError as e:
            raise HardwareError(f"leader '{config.name}' (follows '{config.follows}'): {e}") from None

    def _on_frame(self, msg: can.Message) -> None:
        if msg.is_error_frame:
            super()._on_frame(msg)  # counted in the bus health
        elif not (msg.is_remote_frame or msg.is_extended_id):
            self.state.take(msg.arbitration_id, bytes(msg.data), time.monotonic())

    def reading(self, now: float | None = None) -> LeaderReading:
        return self.state.reading(time.monotonic() if now is None else now)

    def stale_line(self, reading: LeaderReading) -> str | None:
        """The one-line fault when ``reading`` is older than the leader's timeout, else None."""
        if reading.age <= self.leader.timeout:
            return None
        b = self.leader.bus
        heard = "no frames yet" if math.isinf(reading.age) else f"no complete set for {reading.age * 1000:.0f} ms"
        return (
            f"leader '{self.leader.name}' (follows '{self.leader.follows}', {b.interface}:{b.channel}) is stale:"
            f" {heard} of joint 0x155-0x157 + gripper 0x159 frames (timeout {self.leader.timeout * 1000:.0f} ms)"
        )

    def wait_fresh(self, since: float, timeout: float) -> None:
        """Block until every leader frame id was heard after ``since``; HardwareError after ``timeout`` [s]."""
        deadline = time.monotonic() + timeout
        while not self.state.heard_since(since):
            if time.monotonic() > deadline:
                b = self.leader.bus
                raise HardwareError(
                    f"leader '{self.leader.name}' ({b.interface}:{b.channel}): no joint 0x155-0x157 + gripper 0x159"
                    f" frames within {timeout:g} s; is it powered, and set up as a teaching-input (leader) arm?"
                )
            time.sleep(0.002)


def open_leaders(configs: tuple[LeaderConfig, ...]) -> list[LeaderArm]:
    """Open every leader's bus; on a failure close those already open and re-raise (one line)."""
    arms: list[LeaderArm] = []
    try:
        for c in configs:
            arms.append(LeaderArm(c))
    except BaseException:
        close_leaders(arms)
        raise
    return arms


def close_leaders(arms: list[LeaderArm]) -> None:
    for arm in arms:
        with contextlib.suppress(HardwareError):  # a bus that fails to close: nothing was ever sent on it
            arm.close()
