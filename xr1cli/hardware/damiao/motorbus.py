"""A set of Damiao motors on one transport: parameter access, enable/disable, and the command cycle.

A cycle sends one MIT frame per motor and then collects replies for at most ``reply_timeout``. Damiao motors
answer every frame once, but replies carry no sequence number; so each motor keeps the send times of its
unanswered frames, and a reply answers the oldest of them (FIFO; entries older than ``max_reply_age`` are written
off as lost). Feedback is *fresh* — used, and counted as "seen" — when it answers the newest frame sent;
anything else is a late answer (``stale``, ignored). Two rules keep a lossy bus from blinding a motor:

- *Lost replies*: a reply that finds older frames unanswered, each one's exchange having passed without any reply
  from the motor, and none of them older than ``max_reply_age``, takes them as lost (``assumed_lost``) and answers
  the newest frame. If it was in fact a late answer, the reading is younger than ``max_reply_age`` all the same.
- *Resynchronization* after a stale reply with frames still waiting (more lost in a row than ``max_reply_age``
  spans, or replies later than that): command cycles skip the motor until nothing was sent to it and nothing
  arrived from it for ``max_reply_age``; then nothing of it is in flight, its unanswered frames are written off and
  matching starts clean. A motor whose replies are really late keeps answering while it is skipped, so it never
  becomes fresh (and its robot disables).

Each motor counts ``silent_cycles`` (exchanges without its fresh feedback) and ``quiet_cycles`` (exchanges in
which nothing valid at all came from it): the servo thread's silence rule (:mod:`xr1cli.hardware.robot.servo`) uses both.
Replies are matched by master id *and* the id nibble in the frame; a mismatch is counted as ``wrong_id`` and
ignored, as are frames on unknown ids and positions that moved faster than VMAX since the last reply (``garbage``).
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from xr1cli.errors import HardwareError
from xr1cli.hardware.bus.transport import Transport
from xr1cli.hardware.config import MotorConfig
from xr1cli.hardware.damiao import protocol as dm

JUMP_SLACK = 0.05  # [rad] feedback may move VMAX * elapsed plus this between two replies
TRIES = 3  # idempotent bring-up frames (parameter reads/writes, refresh, enable) are sent up to this many times


@dataclass
class MotorStatus:
    config: MotorConfig
    limits: dm.MotorLimits
    feedback: dm.Feedback | None = None
    last_seen: float = 0.0  # [s] clock time of the last accepted (fresh) feedback
    last_heard: float = 0.0  # [s] clock time of the last valid reply, fresh or stale
    answered_sent: float = 0.0  # [s] clock time when the frame that feedback answers was sent
    accept_jump: bool = False  # accept the next reply however far it moved (after an emulated scene reset)
    resync: bool = False  # behind (lost replies, or late ones): command cycles skip it until nothing is in flight
    last_sent: float = 0.0  # [s] clock time of the last frame sent to it
    silent_cycles: int = 0  # exchanges in a row (sent to it, or skipped in resync) without its fresh feedback
    quiet_cycles: int = 0  # frames in a row sent to it during whose exchange nothing valid arrived from it
    undefined_state: int = 0  # replies in a row with its id but a state nibble the protocol does not define
    undefined_what: str = ""  # what the last of them said ("unknown motor state 0x5")


@dataclass
class BusStats:
    cycles: int = 0
    stale: int = 0
    wrong_id: int = 0
    garbage: int = 0
    assumed_lost: int = 0  # replies taken as lost by the one-lost-reply rule
    resyncs: int = 0  # times a motor entered resynchronization
    missed: dict[int, int] = field(default_factory=dict)  # can_id -> cycles without a reply


class MotorBus:
    def __init__(
        self,
        transport: Transport,
        motors: tuple[MotorConfig, ...],
        max_reply_age: float = 0.025,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.transport = transport
        self.max_reply_age = max_reply_age  # [s]
        self.clock = clock  # [s] monotonic; a test's simulated bus passes its own
        self.status = [MotorStatus(m, m.expected_limits) for m in motors]
        self._unanswered: list[deque[float]] = [deque() for _ in motors]  # send times [s], oldest first
        self._by_master = {m.master_id: i for i, m in enumerate(motors)}
        self.stats = BusStats()

    # -- parameters --------------------------------------------------------------------------------
    def read_param(self, i: int, register: int, timeout: float = 0.1, tries: int = TRIES) -> float | int:
        """Read a register of motor ``i`` (idempotent: asked up to ``tries`` times, ``timeout`` [s] each).

        Raises:
            HardwareError: no answer to any try; says how many and the last send error, if any.
        """
        m = self.status[i].config
        for _ in range(tries):
            self.transport.drain()
            if not self.transport.send(dm.PARAM_ID, dm.read_param(m.can_id, register)):
                continue
            reply = self._await(m, dm.ParamOp.READ, register, timeout)
            if reply is not None:
                return reply.value
        raise HardwareError(
            f"motor '{m.joint}' (CAN id 0x{m.can_id:02X}) does not answer a parameter read of register {register}"
            f" ({tries} tries, {timeout * 1000:.0f} ms each{self._last_send_error()})"
        )

    def write_param(self, i: int, register: int, value: float | int, timeout: float = 0.1, tries: int = TRIES) -> None:
        """Write a register (the same value again is harmless: retried up to ``tries`` times)."""
        m = self.status[i].config
        for _ in range(tries):
            self.transport.drain()
            sent = self.transport.send(dm.PARAM_ID, dm.write_param(m.can_id, register, value))
            if sent and self._await(m, dm.ParamOp.WRITE, register, timeout) is not None:
                return
        raise HardwareError(
            f"motor '{m.joint}' (CAN id 0x{m.can_id:02X}) does not acknowledge a parameter write of register"
            f" {register} ({tries} tries, {timeout * 1000:.0f} ms each{self._last_send_error()})"
        )

    def _last_send_error(self) -> str:
        health = getattr(self.transport, "health", None)
        last = getattr(health, "last_error", "")
        return f"; last bus error: {last}" if last else ""

    def _await(self, m: MotorConfig, op: dm.ParamOp, register: int, timeout: float) -> dm.ParamReply | None:
        deadline = self.clock() + timeout
        while (left := deadline - self.clock()) > 0:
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

    def forget_pending(self) -> None:
        """Start matching afresh (a re-arm after the bus sat idle): no frame is awaited, nothing counts as silent."""
        self.transport.drain()
        for pending, s in zip(self._unanswered, self.status, strict=True):
            pending.clear()
            s.resync, s.silent_cycles, s.quiet_cycles, s.undefined_state = False, 0, 0, 0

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
        return self.refresh(range(len(self.status)), timeout)

    def refresh(self, indices: Iterable[int], timeout: float | None = None) -> set[int]:
        """A refresh frame (feedback, nothing else changes) to each motor of ``indices``; returns who answered."""
        frames = [(i, dm.PARAM_ID, dm.refresh(self.status[i].config.can_id)) for i in indices]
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
        start = self.clock()
        while (msg := self.transport.recv(0)) is not None:
            self._accept(msg)  # answers that came after the last window: they still consume their frames
        skip = self._resyncing() if resync else set()
        expected = set()
        for i, arb, data in frames:
            if i in skip:
                continue
            if self.transport.send(arb, data):
                expected.add(i)
                self.status[i].last_sent = self.clock()
                self._unanswered[i].append(self.status[i].last_sent)
        answered: set[int] = set()
        deadline = self.clock() + (self.transport.config.reply_timeout if timeout is None else timeout)
        while answered != expected and (left := deadline - self.clock()) > 0:
            msg = self.transport.recv(left)
            if msg is not None and (i := self._accept(msg)) is not None and i in expected:
                answered.add(i)
        for i, _, _ in frames:
            if i in expected and self.status[i].last_heard < start:
                self.status[i].quiet_cycles += 1  # sent to, nothing came: one more frame left unanswered
            if i not in answered:
                self.status[i].silent_cycles += 1
                if i not in skip:
                    cid = self.status[i].config.can_id
                    self.stats.missed[cid] = self.stats.missed.get(cid, 0) + 1
        return answered

    def _resyncing(self) -> set[int]:
        """Motors to skip this cycle: resynchronizing, and something of theirs may still be in flight. Nothing sent
        to it and nothing heard from it for ``max_reply_age`` ends the resynchronization (any later reply is too
        late to count anyway)."""
        now, skip = self.clock(), set()
        for i, s in enumerate(self.status):
            if not s.resync:
                continue
            if now - max(s.last_sent, s.last_heard) >= self.max_reply_age:
                self._unanswered[i].clear()
                s.resync = False
            else:
                skip.add(i)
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
        except ValueError as e:
            self.stats.garbage += 1
            if data[0] & 0xF == s.config.can_id & 0xF:  # its own id nibble: the motor says a state nobody defined
                s.undefined_state, s.undefined_what = s.undefined_state + 1, str(e)
            return None
        s.undefined_state = 0
        if fb.motor_id != s.config.can_id & 0xF:
            self.stats.wrong_id += 1
            return None
        now = self.clock()
        jump = abs(fb.q - s.feedback.q) if s.feedback is not None and not s.accept_jump else 0.0
        if jump > s.limits.vmax * (now - s.last_seen) + JUMP_SLACK:
            self.stats.garbage += 1  # faster than the motor can move: not this motor's reply
            return None
        quiet = s.quiet_cycles  # exchanges in a row that passed without any reply from it (each left a frame)
        s.last_heard, s.quiet_cycles = now, 0  # a valid reply of this motor: it is alive, whatever it answers
        pending = self._unanswered[i]
        while pending and pending[0] < now - self.max_reply_age:
            pending.popleft()
        if not pending:
            self.stats.stale += 1  # answers nothing we still wait for
            return None
        if 1 < len(pending) == quiet + 1 and not s.resync:
            # lost replies, none written off by age: this one answers the newest frame (see the module docstring)
            self.stats.assumed_lost += len(pending) - 1
            while len(pending) > 1:
                pending.popleft()
        sent = pending.popleft()
        if pending or s.resync:
            self.stats.stale += 1  # answers an older frame than the newest one
            if not s.resync:
                self.stats.resyncs += 1
            s.resync = True  # or every later reply is behind after lost ones: probe until nothing is in flight
            return None
        s.feedback, s.last_seen, s.answered_sent, s.accept_jump = fb, now, sent, False
        s.silent_cycles = 0
        return i
