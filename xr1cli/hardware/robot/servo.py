"""The servo-thread side of :class:`~xr1cli.hardware.robot.backend.CanRobot`: command cycles and the safe states.

:class:`ServoMixin` runs one command cycle per ``1 / servo_hz``: safety checks (e-stop, each bus's health, the
command timeout), one command per arm driver (:mod:`xr1cli.hardware.robot.driver`: the drivers send their frames and
read feedback), then each driver's faults and silence. It is a mixin of CanRobot and works on its attributes
(drivers, limits, lock, hold/ramp targets).
"""

from __future__ import annotations

import contextlib
import enum
import logging
import sys
import time
from dataclasses import dataclass

import numpy as np

from xr1cli.errors import HardwareError, SafetyError, XR1Error
from xr1cli.hardware.robot.driver import ERROR_BURST, ERROR_WINDOW, Fault, RearmAborted
from xr1cli.hardware.robot.estop import triggered

__all__ = ["ERROR_BURST", "ERROR_WINDOW", "SafeState", "ServoMixin", "Trip"]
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
    arm: str | None = None  # the arm, when the fault is the arm's rather than one motor's

    def line(self, robot: str) -> str:
        who = f"motor '{self.motor}'" if self.motor else f"arm '{self.arm}'" if self.arm else "the robot"
        return (
            f"robot '{robot}' tripped: {self.reason} — {who}; safe state: {self.safe_state} (every motor disabled); "
            "re-arm with rearm() or reconnect"
        )

    def to_json(self) -> dict[str, object]:
        return {"reason": self.reason, "motor": self.motor, "safe_state": self.safe_state, "cycle": self.cycle}


class SafeState(enum.StrEnum):
    """running -> (a trip) disabled -> (rearm()) rearming -> hold -> (act()) running; a failed re-arm: disabled."""

    RUNNING = "running"
    HOLD = "hold"
    DISABLED = "disabled"
    REARMING = "rearming"  # rearm() in progress: only it sends to the motors; act() is refused

    @property
    def stopped(self) -> bool:
        """No command reaches the motors: ``disabled`` or ``rearming``."""
        return self in (SafeState.DISABLED, SafeState.REARMING)


class ServoMixin:
    """Safe-state transitions and the servo thread of a CanRobot."""

    # -- safe states -----------------------------------------------------------------------------
    def trip(self, reason: str, motor: str | None = None, arm: str | None = None) -> None:
        """Enter the latched ``disabled`` state (the servo thread sends the disable frames) and say so: one line on
        stderr and on this module's logger (a deploy log), kept in :attr:`last_trip`. Left only by ``rearm()``."""
        with self._lock:
            if self.state is SafeState.REARMING:  # the re-arm stops and says so (one line): no trip line here
                self._rearm_abort = self._rearm_abort or reason
                return
            if self.state is SafeState.DISABLED:
                return
            self.state, self.reason, self._disables_left = SafeState.DISABLED, reason, 3
            self.tripped_cycle = max((d.cycles for d in self.drivers), default=-1)
            self.last_trip = Trip(reason, motor, SafeState.DISABLED.value, self.tripped_cycle, time.monotonic(), arm)
        line = self.last_trip.line(self.description.name)
        with contextlib.suppress(Exception):  # a closed stderr must not keep the robot from its safe state
            print(line, file=sys.stderr, flush=True)
        log.error(line)

    def rearm(self) -> None:
        """Leave the latched ``disabled`` state on purpose: clear the hardware's faults, enable it again and hold
        the measured position (``hold``, as after connect). Nothing re-arms by itself.

        The re-arm is a state of its own (``rearming``): the servo cycle is held (nothing else sends to the
        motors), the host watchdog stands aside (the re-arm's every wait is bounded), ``act()`` is refused, and a
        stop that comes meanwhile (the e-stop, a trip from another thread) aborts it. It returns only once fresh
        feedback (newer than the start of the re-arm) shows every arm enabled and normal.

        Raises:
            SafetyError: the e-stop still says stop or stopped the re-arm, or the servo thread ended: one line; the
                robot stays disabled.
            HardwareError: a motor does not answer, still reports a fault, or does not enable: one line naming the
                arm, the motor and the cause; the robot stays disabled (the disable frames were sent again).
        """
        name = self.description.name
        if self.state is not SafeState.DISABLED:
            return
        if not self.drivers or self._thread is None or not self._thread.is_alive():
            raise SafetyError(f"robot '{name}' cannot be re-armed ({self.reason}): reconnect it")
        if triggered(self.estop):
            raise SafetyError(f"robot '{name}': the e-stop still says stop; release it first")
        with self._cycle_lock:  # no servo cycle while the motors are brought up again
            with self._lock:
                if self.state is not SafeState.DISABLED:
                    return
                after = self.reason
                self.state, self.reason, self._rearm_abort = SafeState.REARMING, f"re-arming after: {after}", None
            for d in self.drivers:
                d.interrupt = self._rearm_interrupted
            try:
                for d in self.drivers:
                    d.clear_faults()
                since = time.monotonic()
                self._bring_up_drivers()  # each driver's fault check and enable (every wait bounded)
                for d in self.drivers:
                    d.confirm_running(since)  # fresh feedback: enabled and normal
                with self._lock:
                    if (why := self._rearm_interrupted()) is not None:
                        raise RearmAborted(why)
                    self._hold_measured("re-armed, no command yet")
            except BaseException as e:
                for d in self.drivers:
                    d.interrupt = None  # the safe state's own wait must not be cut short by the same stop
                    with contextlib.suppress(Exception):
                        d.disable(0.02)
                with self._lock:
                    self.state, self._disables_left = SafeState.DISABLED, 3
                    self.reason = f"re-arm failed: {e}" if isinstance(e, XR1Error) else after
                self._last_cycle = time.monotonic()  # the servo resumes (sending the safe state): not a stall
                if isinstance(e, RearmAborted):
                    line = f"robot '{name}' re-arm aborted ({e}): it stays disabled (every motor disabled)"
                    log.error(line)
                    raise SafetyError(line) from e
                if isinstance(e, XR1Error):
                    line = f"robot '{name}' not re-armed: {e}; it stays disabled (every motor disabled)"
                    log.error(line)
                    kind = HardwareError if isinstance(e, HardwareError) else SafetyError
                    raise kind(line) from e
                raise
            finally:
                for d in self.drivers:
                    d.interrupt = None
            self.tripped_cycle = -1
            if self._watchdog is not None:
                self._watchdog.fired = False
        log.warning("robot '%s' re-armed after: %s", name, self.last_trip and self.last_trip.reason)

    def _rearm_interrupted(self) -> str | None:
        """What stops the re-arm in progress: the e-stop, or a trip that came meanwhile (None: go on)."""
        if triggered(self.estop):
            return "the e-stop"
        return self._rearm_abort

    def _enter_hold(self, reason: str) -> None:
        """Stop the ramp where it is now and hold that commanded position (no jump on the bus)."""
        with self._lock:
            if self.state.stopped:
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
                for d in self.drivers:
                    with contextlib.suppress(Exception):
                        d.disable(0.002)
                return
            next_t += period
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:
                next_t = time.monotonic()

    def _cycle(self) -> None:
        if self.state is SafeState.REARMING:
            return  # rearm() holds the cycle lock; should a cycle get here, it sends nothing
        if triggered(self.estop):
            self.trip("e-stop")
        for d in self.drivers:
            if (why := d.bus_fault()) is not None:
                self.trip(why if len(self.drivers) == 1 else f"{why} ({d.label})")
        now = time.monotonic()
        last_cycle, self._last_cycle = self._last_cycle, now
        if self.state is SafeState.RUNNING and now - self._t_act > self.hardware.command_timeout:
            self._enter_hold(f"no command for {self.hardware.command_timeout * 1000:.0f} ms")
        if self.state is SafeState.DISABLED:
            if self._disables_left > 0:
                self._disables_left -= 1
                for d in self.drivers:
                    d.disable(0.002)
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
        for d in self.drivers:
            if self._paused:  # a remote scene reset: feedback only (the hardware keeps its last command a moment)
                d.refresh()
                continue
            if self.state.stopped:  # tripped during this cycle (another thread: the watchdog, act()): no command
                return
            try:
                d.command(q[d.rows], dq[d.rows])
            except SafetyError as e:
                self.trip(str(e))
                return
        self.servo_cycles += 1
        now = time.monotonic()
        for d in self.drivers:
            if (fault := d.check(now, self._silent_cycles)) is not None:
                self.trip(fault.reason + self._emulator_lag(fault, now), fault.joint, fault.arm)

    def _emulator_lag(self, fault: Fault, now: float) -> str:
        """What a silence owes to an in-process emulator that fell behind its own clock, for the trip line: real
        hardware keeps its clock, an emulator thread starved by this process's load does not. Said when the lag
        is at least half the silence (less does not explain it); nothing without an emulator that keeps a clock."""
        fell_behind = getattr(self.emulator, "fell_behind", None)
        if fault.silent_since is None or fell_behind is None:
            return ""
        lag = fell_behind(fault.silent_since, fault.arm)
        if lag <= 0 or lag < (now - fault.silent_since) / 2:
            return ""
        return f" (the emulator fell {lag * 1000:.0f} ms behind its clock)"
