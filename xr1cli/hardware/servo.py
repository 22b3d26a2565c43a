"""The servo-thread side of :class:`~xr1cli.hardware.backend.CanRobot`: command cycles and the safe states.

:class:`ServoMixin` runs one command cycle per ``1 / servo_hz``: safety checks (e-stop, bus health, command and
feedback timeouts, motor faults), one MIT frame per motor with its feed-forward torque, then feedback. It is a
mixin of CanRobot and works on its attributes (bus, transport, limits, lock, hold/ramp targets).
"""

from __future__ import annotations

import contextlib
import enum
import logging
import sys
import time
from dataclasses import dataclass

import numpy as np

from xr1cli.errors import SafetyError
from xr1cli.hardware import damiao as dm
from xr1cli.hardware.estop import triggered
from xr1cli.hardware.feedforward import limit_torques
from xr1cli.hardware.motorbus import MotorStatus

ERROR_BURST, ERROR_WINDOW = 10, 0.1  # this many error frames within this many [s] disable the robot
log = logging.getLogger(__name__)
log.addHandler(
    logging.NullHandler()
)  # the trip line goes to stderr once, explicitly; handlers (a deploy log) get it too


@dataclass(frozen=True)
class Trip:
    """What disabled the robot: the motor (None: the bus, the e-stop, the host), the fault, the safe state."""

    reason: str
    motor: str | None
    safe_state: str  # a SafeState value: "disabled"
    cycle: int  # bus cycle count when it happened
    time: float  # [s] time.monotonic()

    def line(self, robot: str) -> str:
        who = f"motor '{self.motor}'" if self.motor is not None else "the robot"
        return (
            f"robot '{robot}' tripped: {self.reason} — {who}; safe state: {self.safe_state} (every motor disabled); "
            "re-arm with rearm() or reconnect"
        )

    def to_json(self) -> dict[str, object]:
        return {"reason": self.reason, "motor": self.motor, "safe_state": self.safe_state, "cycle": self.cycle}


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


class SafeState(enum.StrEnum):
    RUNNING = "running"
    HOLD = "hold"
    DISABLED = "disabled"


class ServoMixin:
    """Safe-state transitions and the servo thread of a CanRobot."""

    # -- safe states -----------------------------------------------------------------------------
    def trip(self, reason: str, motor: str | None = None) -> None:
        """Enter the latched ``disabled`` state (the servo thread sends the disable frames) and say so: one line on
        stderr and on this module's logger (a deploy log), kept in :attr:`last_trip`. Left only by ``rearm()``."""
        with self._lock:
            if self.state is SafeState.DISABLED:
                return
            self.state, self.reason, self._disables_left = SafeState.DISABLED, reason, 3
            self.tripped_cycle = self.bus.stats.cycles if self.bus is not None else -1
            self.last_trip = Trip(reason, motor, SafeState.DISABLED.value, self.tripped_cycle, time.monotonic())
        line = self.last_trip.line(self.description.name)
        with contextlib.suppress(Exception):  # a closed stderr must not keep the robot from its safe state
            print(line, file=sys.stderr, flush=True)
        log.error(line)

    def rearm(self) -> None:
        """Leave the latched ``disabled`` state on purpose: clear the motors' faults, enable them again and hold
        the measured position (``hold``, as after connect). Nothing re-arms by itself.

        Raises:
            SafetyError: the e-stop still says stop, or the servo thread ended (an internal error): reconnect.
            HardwareError: a motor does not answer, still reports a fault, or does not enable (it stays disabled).
        """
        if self.state is not SafeState.DISABLED:
            return
        if self.bus is None or self._thread is None or not self._thread.is_alive():
            raise SafetyError(f"robot '{self.description.name}' cannot be re-armed ({self.reason}): reconnect it")
        if triggered(self.estop):
            raise SafetyError(f"robot '{self.description.name}': the e-stop still says stop; release it first")
        with self._cycle_lock:  # no servo cycle while the motors are brought up again
            self._transport.reset_health()  # type: ignore[union-attr]
            self.bus.special_all(dm.Special.CLEAR_FAULT, 0.05)
            self.bus.forget_pending()  # frames sent while it was disabled (or silent) answer nothing now
            try:
                self._bring_up()  # refresh, fault check, enable, hold the measured position
            except BaseException:
                with contextlib.suppress(Exception):
                    self.bus.special_all(dm.Special.DISABLE, 0.02)
                self.state = SafeState.DISABLED
                raise
            self.tripped_cycle = -1
        log.warning("robot '%s' re-armed after: %s", self.description.name, self.last_trip and self.last_trip.reason)

    def _enter_hold(self, reason: str) -> None:
        """Stop the ramp where it is now and hold that commanded position (no jump on the bus)."""
        with self._lock:
            if self.state is SafeState.DISABLED:
                return
            if self.state is SafeState.RUNNING:
                self._hold = np.clip(self._setpoint, self._low, self._high)  # where the motors were sent
            self.state, self.reason = SafeState.HOLD, reason

    def _set_ramp(self, start: np.ndarray, target: np.ndarray, now: float) -> None:
        """Ramp from ``start`` to ``target`` over one control period, or longer where that would move a setpoint
        faster than its velocity limit (a step the safety filter did not cap: the motors still keep their limits).

        The ramp runs on servo time: a stall of the servo thread beyond one control period pauses it, so the first
        frame after the stall moves the setpoint by one period's worth at most (never a catch-up jump)."""
        slowest = float(np.max(np.abs(target - start) / self._max_velocity, initial=0.0))
        self._from, self._to, self._t_act, self._ramp_start = start, target, now, now
        self._ramp_time = max(self.control_period, slowest)

    def _ramp(self, now: float) -> tuple[np.ndarray, np.ndarray]:
        """Target position and velocity (joint side) on the line from the previous to the current action."""
        alpha = max(0.0, (now - self._ramp_start) / self._ramp_time)
        if alpha >= 1.0:
            return self._to.copy(), np.zeros_like(self._to)
        return self._from + alpha * (self._to - self._from), (self._to - self._from) / self._ramp_time

    def _servo(self) -> None:
        period = 1.0 / self.hardware.servo_hz
        next_t = time.monotonic()
        while self._running:
            try:
                with self._cycle_lock:
                    self._cycle()
            except Exception as e:  # noqa: BLE001 - any bug here must end in the disabled state
                self.trip(f"internal error in the servo cycle: {e!r}")
                self._running = False
                with contextlib.suppress(Exception):
                    self.bus.special_all(dm.Special.DISABLE, 0.002)  # type: ignore[union-attr]
                return
            next_t += period
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:
                next_t = time.monotonic()

    def _cycle(self) -> None:
        bus, transport = self.bus, self._transport
        assert bus is not None and transport is not None
        if triggered(self.estop):
            self.trip("e-stop")
        transport.check_state()
        health = transport.health
        if health.bus_off:
            self.trip("CAN bus off")
        elif health.dead:
            self.trip(f"CAN bus dead ({health.last_error})")
        elif (burst := health.error_burst(ERROR_WINDOW)) >= ERROR_BURST:
            self.trip(f"CAN error frames ({burst} in {ERROR_WINDOW * 1000:.0f} ms)")
        now = time.monotonic()
        last_cycle, self._last_cycle = self._last_cycle, now
        if self.state is SafeState.RUNNING and now - self._t_act > self.hardware.command_timeout:
            self._enter_hold(f"no command for {self.hardware.command_timeout * 1000:.0f} ms")
        if self.state is SafeState.DISABLED:
            if self._disables_left > 0:
                self._disables_left -= 1
                bus.special_all(dm.Special.DISABLE, 0.002)
            return
        with self._lock:
            if self.state is SafeState.HOLD:
                q, dq = self._hold, np.zeros_like(self._hold)
            else:
                # [s] of ramp time this thread was not scheduled beyond a period: the ramp resumes where the stall
                # left it (no catch-up jump beyond one period's)
                stalled = now - max(last_cycle, self._ramp_start) - self.control_period
                if stalled > 0:
                    self._ramp_start += stalled
                q, dq = self._ramp(now)
            self._setpoint = q.copy()  # what this cycle commands (joint side): where a new ramp or a hold starts
        if self._paused:  # a remote scene reset: feedback only (motors keep their last command a moment)
            for s in bus.status:
                s.accept_jump = True
            bus.refresh_all(self.bus_config.reply_timeout)
        else:
            try:
                tau = self._feedforward_torques()
            except SafetyError as e:
                self.trip(str(e))
                return
            commands = [
                dm.MitCommand(m.to_motor(qi), m.velocity_to_motor(dqi), m.kp, m.kd, float(ti))
                for m, qi, dqi, ti in zip(self.hardware.motors, q, dq, tau, strict=True)
            ]
            bus.command(commands)
            self.feedforward = tau
        now = time.monotonic()
        for s in bus.status:
            fb = s.feedback
            if fb is not None and fb.state.is_fault:
                self.trip(f"motor '{s.config.joint}' reports {fb.state.name}", s.config.joint)
            elif fb is not None and fb.state is dm.MotorState.DISABLED:
                self.trip(f"motor '{s.config.joint}' is disabled (power loss or reset?)", s.config.joint)
            elif (why := silence(s, now, self.hardware.feedback_timeout, self._silent_cycles)) is not None:
                silent = (now - s.last_seen) * 1000
                self.trip(
                    f"no fresh feedback from motor '{s.config.joint}' for {silent:.0f} ms "
                    f"({s.silent_cycles} cycles; {why})",
                    s.config.joint,
                )

    def _feedforward_torques(self) -> np.ndarray:
        """Motor-side feed-forward torques (n_motors,) [N·m] at the last measured state, safety-limited.

        Raises:
            SafetyError: a torque is not finite (the model at that state is broken: nothing is sent).
        """
        assert self.bus is not None
        status = self.bus.status
        if self._ff is None:
            return np.zeros(len(status))
        q = np.array([s.config.from_motor(s.feedback.q) for s in status])  # type: ignore[union-attr]
        dq = np.array([s.config.direction * s.feedback.dq for s in status])  # type: ignore[union-attr]
        limits = [s.limits.tmax if s.config.torque_limit is None else min(s.config.torque_limit, s.limits.tmax)
                  for s in status]  # fmt: skip
        return limit_torques(self._ff.motor_torques(q, dq), limits, [s.config.joint for s in status])
