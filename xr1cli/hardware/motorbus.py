"""A set of Damiao motors on one transport: parameter access, enable/disable, and the command cycle.

A cycle sends one MIT frame per motor and then collects replies for at most ``reply_timeout``. Damiao motors
answer every frame once, but replies carry no sequence number; so each motor keeps the send times of its
unanswered frames, and a reply answers the oldest of them (FIFO; entries older than ``max_reply_age`` are written
off as lost). Feedback is *fresh* — used, and counted as "seen" — only when it answers the newest frame sent;
anything else is a late answer (``stale``, ignored). A lost reply would leave every later reply one frame behind
(stale forever): after a stale reply with frames still waiting, the motor is *resynchronized* — command cycles skip
it until its unanswered frames are answered (stale) or older than ``max_reply_age``, then matching starts clean.
A motor whose replies are really late stays stale through that (and its robot disables). Replies are matched by master id *and* the id nibble in the
frame; a mismatch is counted as ``wrong_id`` and ignored, as are frames on unknown ids and positions that moved
faster than VMAX since the last reply (``garbage``).
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field

from xr1cli.errors import HardwareError
from xr1cli.hardware import damiao as dm
from xr1cli.hardware.config import MotorConfig
from xr1cli.hardware.transport import Transport

JUMP_SLACK = 0.05  # [rad] feedback may move VMAX * elapsed plus this between two replies


@dataclass
class MotorStatus:
    config: MotorConfig
    limits: dm.MotorLimits
    feedback: dm.Feedback | None = None
    last_seen: float = 0.0  # [s] time.monotonic() of the last accepted feedback
    answered_sent: float = 0.0  # [s] time.monotonic() when the frame that feedback answers was sent
    accept_jump: bool = False  # accept the next reply however far it moved (after an emulated scene reset)
    resync: bool = False  # one frame behind (a lost reply?): command cycles skip it until nothing is unanswered
    silent_cycles: int = 0  # exchanges in a row (sent to it, or skipped in resync) without its fresh feedback


@dataclass
class BusStats:
    cycles: int = 0
    stale: int = 0
    wrong_id: int = 0
    garbage: int = 0
    missed: dict[int, int] = field(default_factory=dict)  # can_id -> cycles without a reply


class MotorBus:
    def __init__(self, transport: Transport, motors: tuple[MotorConfig, ...], max_reply_age: float = 0.025) -> None:
        self.transport = transport
        self.max_reply_age = max_reply_age  # [s]
        self.status = [MotorStatus(m, m.expected_limits) for m in motors]
        self._unanswered: list[deque[float]] = [deque() for _ in motors]  # send times [s], oldest first
        self._by_master = {m.master_id: i for i, m in enumerate(motors)}
        self.stats = BusStats()

    # -- parameters --------------------------------------------------------------------------------
    def read_param(self, i: int, register: int, timeout: float = 0.1, tries: int = 3) -> float | int:
        """Read a register of motor ``i``; HardwareError when it never answers."""
        m = self.status[i].config
        for _ in range(tries):
            self.transport.drain()
            if not self.transport.send(dm.PARAM_ID, dm.read_param(m.can_id, register)):
                continue
            reply = self._await(m, dm.ParamOp.READ, register, timeout)
            if reply is not None:
                return reply.value
        raise HardwareError(f"motor '{m.joint}' (CAN id 0x{m.can_id:02X}) does not answer a parameter read")

    def write_param(self, i: int, register: int, value: float | int, timeout: float = 0.1) -> None:
        m = self.status[i].config
        for _ in range(3):
            self.transport.drain()
            sent = self.transport.send(dm.PARAM_ID, dm.write_param(m.can_id, register, value))
            if sent and self._await(m, dm.ParamOp.WRITE, register, timeout) is not None:
                return
        raise HardwareError(f"motor '{m.joint}' (CAN id 0x{m.can_id:02X}) does not acknowledge a parameter write")

    def _await(self, m: MotorConfig, op: dm.ParamOp, register: int, timeout: float) -> dm.ParamReply | None:
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            msg = self.transport.recv(left)
            if msg is None or msg.arbitration_id != m.master_id:
                continue
            reply = dm.parse_param_reply(bytes(msg.data))
            if reply and reply.can_id == m.can_id and reply.op == op and reply.register == register:
                return reply
        return None

    def read_limits(self) -> None:
        """Read PMAX/VMAX/TMAX of every motor: the ranges its MIT frames are scaled by."""
        for i in range(len(self.status)):
            self.read_limits_of(i)

    def read_limits_of(self, i: int) -> None:
        s = self.status[i]
        p, v, t = (float(self.read_param(i, r)) for r in (dm.Register.PMAX, dm.Register.VMAX, dm.Register.TMAX))
        if not all(math.isfinite(x) and x > 0 for x in (p, v, t)):
            raise HardwareError(f"motor '{s.config.joint}' reports invalid PMAX/VMAX/TMAX ({p}, {v}, {t})")
        s.limits = dm.MotorLimits(p, v, t)

    # -- control frames ----------------------------------------------------------------------------
    def special_all(self, kind: dm.Special, timeout: float | None = None) -> set[int]:
        """Send a control frame to every motor; returns the indices that answered with feedback."""
        return self.special(range(len(self.status)), kind, timeout)

    def special(self, indices: Iterable[int], kind: dm.Special, timeout: float | None = None) -> set[int]:
        indices = list(indices)
        if kind is dm.Special.SET_ZERO:
            for i in indices:
                self.status[i].accept_jump = True  # the reading moves to 0 at once
        payload = dm.special(kind)
        return self._exchange([(i, self.status[i].config.can_id, payload) for i in indices], timeout)

    def refresh_all(self, timeout: float | None = None) -> set[int]:
        frames = [(i, dm.PARAM_ID, dm.refresh(s.config.can_id)) for i, s in enumerate(self.status)]
        return self._exchange(frames, timeout)

    def command(self, commands: list[dm.MitCommand], timeout: float | None = None) -> set[int]:
        """One MIT frame per motor (in motor order); returns the indices whose fresh feedback arrived.

        Raises:
            ValueError: a command is not finite (nothing of that frame is sent).
        """
        frames = [
            (i, s.config.can_id, dm.pack_mit(c, s.limits))
            for i, (s, c) in enumerate(zip(self.status, commands, strict=True))
        ]
        return self._exchange(frames, timeout, resync=True)

    def _exchange(self, frames: list[tuple[int, int, bytes]], timeout: float | None, resync: bool = False) -> set[int]:
        """Send (motor index, arbitration id, data) frames, each answered by one feedback; collect the answers.
        With ``resync`` (command cycles), motors being resynchronized are skipped (never control frames)."""
        self.stats.cycles += 1
        while (msg := self.transport.recv(0)) is not None:
            self._accept(msg)  # answers that came after the last window: they still consume their frames
        skip = self._resyncing() if resync else set()
        expected = set()
        for i, arb, data in frames:
            if i in skip:
                continue
            if self.transport.send(arb, data):
                expected.add(i)
                self._unanswered[i].append(time.monotonic())
        answered: set[int] = set()
        deadline = time.monotonic() + (self.transport.config.reply_timeout if timeout is None else timeout)
        while answered != expected and (left := deadline - time.monotonic()) > 0:
            msg = self.transport.recv(left)
            if msg is not None and (i := self._accept(msg)) is not None and i in expected:
                answered.add(i)
        for i, _, _ in frames:
            if i not in answered:
                self.status[i].silent_cycles += 1
                if i not in skip:
                    cid = self.status[i].config.can_id
                    self.stats.missed[cid] = self.stats.missed.get(cid, 0) + 1
        return answered

    def _resyncing(self) -> set[int]:
        """Motors to skip this cycle: resynchronizing, with frames still unanswered and younger than max age."""
        now, skip = time.monotonic(), set()
        for i, s in enumerate(self.status):
            if not s.resync:
                continue
            pending = self._unanswered[i]
            while pending and pending[0] < now - self.max_reply_age:
                pending.popleft()
            if pending:
                skip.add(i)
            else:
                s.resync = False
        return skip

    def _accept(self, msg) -> int | None:  # noqa: ANN001 - can.Message
        i = self._by_master.get(msg.arbitration_id)
        if i is None or len(msg.data) != 8:
            self.stats.garbage += 1
            return None
        s = self.status[i]
        data = bytes(msg.data)
        if (
            dm.parse_param_reply(data) is not None
            and data[0] == s.config.can_id & 0xFF
            and data[1] == s.config.can_id >> 8
        ):
            return None  # a late parameter answer, not feedback
        try:
            fb = dm.unpack_feedback(data, s.limits)
        except ValueError:
            self.stats.garbage += 1
            return None
        if fb.motor_id != s.config.can_id & 0xF:
            self.stats.wrong_id += 1
            return None
        now = time.monotonic()
        jump = abs(fb.q - s.feedback.q) if s.feedback is not None and not s.accept_jump else 0.0
        if jump > s.limits.vmax * (now - s.last_seen) + JUMP_SLACK:
            self.stats.garbage += 1  # faster than the motor can move: not this motor's reply
            return None
        pending = self._unanswered[i]
        while pending and pending[0] < now - self.max_reply_age:
            pending.popleft()
        if not pending:
            self.stats.stale += 1  # answers nothing we still wait for
            return None
        sent = pending.popleft()
        if pending or s.resync:
            self.stats.stale += 1  # answers an older frame than the newest one
            s.resync = True  # or every later reply is one behind after a lost one: stop sending until clear
            return None
        s.feedback, s.last_seen, s.answered_sent, s.accept_jump = fb, now, sent, False
        s.silent_cycles = 0
        return i
