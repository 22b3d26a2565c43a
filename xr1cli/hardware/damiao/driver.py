"""The ``damiao`` arm driver: one Damiao motor per joint and gripper in MIT mode, every motor on one bus.

Bring-up reads each motor's PMAX/VMAX/TMAX (its MIT frames are scaled by them), writes its CAN timeout (the
motor's own watchdog: it disables itself when commands stop), refreshes, clears a communication-lost fault left
over from an earlier session (any other fault is refused) and enables every motor. Each servo cycle sends one MIT
frame per motor, with the feed-forward torque of :mod:`xr1cli.hardware.damiao.feedforward`, and matches the replies
(:class:`~xr1cli.hardware.damiao.motorbus.MotorBus`). A motor fault, a disabled motor or a silent motor (the silence
rule of :func:`silence`) is a :class:`~xr1cli.hardware.robot.driver.Fault`.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from xr1cli.errors import HardwareError
from xr1cli.hardware.config import BusConfig, HardwareDescription
from xr1cli.hardware.damiao import protocol as dm
from xr1cli.hardware.damiao.feedforward import FeedForward, limit_torques
from xr1cli.hardware.damiao.motorbus import TRIES, MotorBus, MotorStatus
from xr1cli.hardware.robot.driver import ArmDriver, Fault
from xr1cli.robots.description import RobotDescription


def silence(s: MotorStatus, now: float, feedback_timeout: float, cycles: int) -> str | None:
    """Why motor ``s`` counts as silent at ``now`` [s], or None: the silence rule (docs/hardware.md).

    Silent is ``feedback_timeout`` [s] *and* ``cycles`` servo cycles (a stall of this process is not a motor's
    silence) without any valid reply to the frames sent to it. A motor that does answer, but whose replies are late
    or being resynchronized after a burst of lost ones, gets ``2 * cycles - 1`` cycles without fresh feedback
    (9 at the defaults: inside the 100 ms bound): lost replies on a busy bus are not a broken motor.
    """
    if s.quiet_cycles >= cycles and now - s.last_heard > feedback_timeout:
        return "no reply at all"
    if s.silent_cycles >= 2 * cycles - 1 and now - s.last_seen > feedback_timeout:
        return "its replies are late or lost"
    return None


class DamiaoDriver(ArmDriver):
    """Damiao motors (``hardware.motors``, in action order) on one bus.

    Attributes:
        bus: The motor bus, once open: per-motor status and the bus statistics.
        ff: The feed-forward model (None with ``feedforward = "none"``).
        feedforward: (n_motors,) [N·m] motor side, as last sent.
    """

    name = "damiao"
    own_watchdog = True  # every motor's CAN timeout

    def __init__(
        self, description: RobotDescription, hardware: HardwareDescription, bus: BusConfig, rows: np.ndarray
    ) -> None:
        self.description, self.hardware, self.bus_config, self.rows = description, hardware, bus, rows
        self.motors = hardware.motors
        self.label = f"{len(self.motors)} Damiao motors on {bus.interface}:{bus.channel}"
        self.bus: MotorBus | None = None
        self.ff: FeedForward | None = None
        self.feedforward = np.zeros(len(self.motors))

    def open(self) -> None:
        super().open()
        hw = self.hardware
        # a lost reply blinds its motor until written off: keep that well inside feedback_timeout
        max_age = min(hw.feedback_timeout / 2, 3 * self.bus_config.reply_timeout + 1 / hw.servo_hz)
        assert self.transport is not None
        self.bus = MotorBus(self.transport, self.motors, max_age)
        self.ff = FeedForward(self.description, self.motors, hw.feedforward) if hw.feedforward != "none" else None

    # -- bring-up --------------------------------------------------------------------------------
    def bring_up(self) -> None:
        bus = self.bus
        assert bus is not None
        self.stop_requested()
        bus.read_limits()
        for i, m in enumerate(self.motors):
            self.stop_requested()
            bus.write_param(i, dm.Register.TIMEOUT, m.can_timeout)
        self._retry(lambda idx: bus.refresh(idx, 0.05), "refresh")
        for s in bus.status:
            assert s.feedback is not None
            if s.undefined_state:
                raise HardwareError(f"motor '{s.config.joint}' reports an undefined state ({s.undefined_what})")
            if s.feedback.state is dm.MotorState.COMMUNICATION_LOST:
                bus.special_all(dm.Special.CLEAR_FAULT, 0.05)  # left over from an earlier session: benign
            elif s.feedback.state.is_fault:
                raise HardwareError(f"motor '{s.config.joint}' reports {s.feedback.state.name}; fix it, then clear it")
        # every try enables every motor: the ones already enabled are fed again (their CAN watchdogs run)
        self._retry(lambda idx: bus.special_all(dm.Special.ENABLE, 0.05), "enable")
        for s in bus.status:
            if s.feedback is None or s.feedback.state is not dm.MotorState.ENABLED:
                said = f" (it reports {s.feedback.state.name})" if s.feedback is not None else ""
                raise HardwareError(f"motor '{s.config.joint}' did not enable{said}")

    def _retry(self, exchange: Callable[[list[int]], set[int]], what: str, tries: int = TRIES) -> None:
        """Send an idempotent frame (``exchange(indices)`` -> who answered) until every motor answered, at most
        ``tries`` times (a loaded bus or host loses an answer now and then).

        Raises:
            HardwareError: motors still silent after the last try, named with their ids, and the last bus error.
        """
        assert self.bus is not None
        answered: set[int] = set()
        for _ in range(tries):
            self.stop_requested()
            missing = [i for i in range(len(self.bus.status)) if i not in answered]
            if not missing:
                return
            answered |= exchange(missing)
        missing = [s.config for i, s in enumerate(self.bus.status) if i not in answered]
        if missing:
            ids = ", ".join(f"'{m.joint}' (0x{m.can_id:02X})" for m in missing)
            odd = [s for i, s in enumerate(self.bus.status) if i not in answered and s.undefined_state]
            if odd:  # it does answer, with a state nobody defined: say that, not "no answer"
                s = odd[0]
                raise HardwareError(f"motor '{s.config.joint}' reports an undefined state ({s.undefined_what})")
            health = self.transport.health if self.transport is not None else None
            last = f"; last bus error: {health.last_error}" if health is not None and health.last_error else ""
            raise HardwareError(
                f"no answer to {what} from motor(s) {ids} on {self.bus_config.interface}:{self.bus_config.channel}"
                f" after {tries} tries{last}"
            )

    def clear_faults(self) -> None:
        assert self.bus is not None and self.transport is not None
        self.transport.reset_health()
        self.bus.special_all(dm.Special.CLEAR_FAULT, 0.05)
        self.bus.forget_pending()  # frames sent while it was disabled (or silent) answer nothing now

    def confirm_running(self, since: float) -> None:
        assert self.bus is not None
        # a reading after the enable's own answers: a fault that comes back at once (cleared, then latched again
        # by the motor) shows here, not after rearm() returned
        time.sleep(1.0 / self.hardware.servo_hz)
        self._retry(lambda idx: self.bus.refresh(idx, 0.05), "refresh")  # type: ignore[union-attr]
        for s in self.bus.status:
            fb, joint = s.feedback, s.config.joint
            if s.undefined_state:
                raise HardwareError(f"motor '{joint}' reports an undefined state ({s.undefined_what})")
            if fb is None or s.last_seen <= since:
                raise HardwareError(f"motor '{joint}' sends no fresh feedback")
            if fb.state is not dm.MotorState.ENABLED:
                raise HardwareError(f"motor '{joint}' reports {fb.state.name}, not ENABLED")

    # -- cycles ----------------------------------------------------------------------------------
    def measured(self) -> np.ndarray:
        assert self.bus is not None
        out = []
        for s in self.bus.status:
            if s.feedback is None:
                raise HardwareError(f"no feedback yet from motor '{s.config.joint}'")
            out.append(s.config.from_motor(s.feedback.q))
        return np.array(out)

    def command(self, q: np.ndarray, dq: np.ndarray) -> None:
        assert self.bus is not None
        tau = self._feedforward_torques()  # SafetyError: nothing is sent
        commands = [
            dm.MitCommand(m.to_motor(qi), m.velocity_to_motor(dqi), m.kp, m.kd, float(ti))
            for m, qi, dqi, ti in zip(self.motors, q, dq, tau, strict=True)
        ]
        self.bus.command(commands)
        self.feedforward = tau

    def refresh(self) -> None:
        assert self.bus is not None
        self.accept_jump()
        self.bus.refresh_all(self.bus_config.reply_timeout)

    def _feedforward_torques(self) -> np.ndarray:
        """Motor-side feed-forward torques (n_motors,) [N·m] at the last measured state, safety-limited.

        Raises:
            SafetyError: a torque is not finite (the model at that state is broken: nothing is sent).
        """
        assert self.bus is not None
        status = self.bus.status
        if self.ff is None:
            return np.zeros(len(status))
        q = np.array([s.config.from_motor(s.feedback.q) for s in status])  # type: ignore[union-attr]
        dq = np.array([s.config.direction * s.feedback.dq for s in status])  # type: ignore[union-attr]
        limits = [s.limits.tmax if s.config.torque_limit is None else min(s.config.torque_limit, s.limits.tmax)
                  for s in status]  # fmt: skip
        return limit_torques(self.ff.motor_torques(q, dq), limits, [s.config.joint for s in status])

    def check(self, now: float, silent_cycles: int) -> Fault | None:
        assert self.bus is not None
        for s in self.bus.status:
            fb = s.feedback
            if s.undefined_state >= 2:  # two in a row: one corrupted reply is not the motor's word
                return Fault(
                    f"motor '{s.config.joint}' reports an undefined state ({s.undefined_what})", s.config.joint
                )
            if fb is not None and fb.state.is_fault:
                return Fault(f"motor '{s.config.joint}' reports {fb.state.name}", s.config.joint)
            if fb is not None and fb.state is dm.MotorState.DISABLED:
                return Fault(f"motor '{s.config.joint}' is disabled (power loss or reset?)", s.config.joint)
            if (why := silence(s, now, self.hardware.feedback_timeout, silent_cycles)) is not None:
                silent = (now - s.last_seen) * 1000
                return Fault(
                    f"no fresh feedback from motor '{s.config.joint}' for {silent:.0f} ms "
                    f"({s.silent_cycles} cycles; {why})",
                    s.config.joint,
                    silent_since=s.last_seen,
                )
        return None

    def oldest_feedback(self) -> float:
        assert self.bus is not None
        return min(s.last_seen for s in self.bus.status)

    def answered_after(self, t: float) -> bool:
        assert self.bus is not None
        return all(s.answered_sent > t for s in self.bus.status)

    def accept_jump(self) -> None:
        assert self.bus is not None
        for s in self.bus.status:
            s.accept_jump = True

    def disable(self, timeout: float) -> bool:
        if self.bus is None:
            return True
        return len(self.bus.special_all(dm.Special.DISABLE, timeout)) == len(self.bus.status)

    @property
    def cycles(self) -> int:
        return self.bus.stats.cycles if self.bus is not None else 0
