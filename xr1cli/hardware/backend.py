"""The CAN backend: a :class:`Robot` whose joints and grippers are Damiao motors on a python-can bus.

A servo thread runs command cycles at ``servo_hz``: one MIT frame per motor, then feedback. ``act()`` only sets
the target; the servo thread ramps to it over one control period, which also feeds the motors' own CAN-timeout
watchdogs. The step cap is the safety filter's, in front of the robot (:mod:`xr1cli.robots.safety`: one instance
per run, applied once); what protects the motors whatever ``act()`` is sent stays here: non-finite actions are
refused, targets are clamped to the position limits, and no setpoint moves faster than the velocity limits (a
larger step is ramped over as long as it takes). Safe states (``docs/hardware.md``):

- ``running``: the commanded target.
- ``hold``: every motor holds the position commanded when hold began (with its own kp/kd); at connect, the
  measured position. Entered when ``act()`` gets a
  non-finite action (it raises SafetyError), or when no ``act()`` came for ``command_timeout``. Left by the next
  valid ``act()`` (ramped from the hold position).
- ``disabled`` (latched): disable frames to every motor. Entered on an e-stop, a motor fault, a silent motor (the
  silence rule of :func:`~xr1cli.hardware.servo.silence`), a non-finite feed-forward torque, bus-off, a burst of
  error frames, a dead bus (sends/reads keep failing), or an internal error. A trip prints one line on stderr (and
  logs it) naming the motor, the fault and the safe state, and is kept in ``last_trip``; ``act()`` raises
  RobotTripped (a SafetyError) naming the cause; ``observe()`` returns the frozen positions with ``stale=True``.
  Only an explicit ``rearm()`` (or a reconnect) leaves it.
Every MIT command carries a feed-forward torque, the robot's gravity at the measured state by default
(:mod:`xr1cli.hardware.feedforward`), through the torque check.
Leaving the context (normal end, Ctrl-C, exception) stops the servo thread and disables every motor.
The parts of CanRobot are mixins by concept: the servo thread and safe states (:mod:`xr1cli.hardware.servo`),
motor bring-up (:mod:`xr1cli.hardware.bringup`). An emulated task scene is a Scene of its own
(:mod:`xr1cli.hardware.emulated_scene`), which resets the world through :meth:`CanRobot.reposition`.
"""

from __future__ import annotations

import itertools
import math
import threading
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from xr1cli.errors import HardwareError, RobotTripped, SafetyError, UsageError
from xr1cli.hardware import damiao as dm
from xr1cli.hardware.bringup import BringUpMixin, _Kinematics
from xr1cli.hardware.cameras import CameraSource
from xr1cli.hardware.config import HardwareDescription, load_hardware
from xr1cli.hardware.estop import EStop, triggered
from xr1cli.hardware.feedforward import FeedForward
from xr1cli.hardware.motorbus import MotorBus
from xr1cli.hardware.servo import ERROR_BURST, ERROR_WINDOW, SafeState, ServoMixin, Trip
from xr1cli.hardware.transport import Transport
from xr1cli.robots.description import RobotDescription
from xr1cli.robots.interface import Observation, ObservationSpace, Robot
from xr1cli.robots.safety import require_finite

__all__ = ["ERROR_BURST", "ERROR_WINDOW", "CanRobot", "SafeState", "Trip"]

_channels = itertools.count()


class CanRobot(ServoMixin, BringUpMixin, Robot):
    """Damiao motors behind the robot interface.

    Args:
        description: The embodiment.
        hardware: A :class:`HardwareDescription` or a path to a hardware.toml (default: the robot's own).
        interface, channel, bitrate: Override the bus of the hardware description.
        emulate: Start an in-process :class:`~xr1cli.hardware.emulator.Emulator` on a private virtual channel.
        emulator: An emulator already serving the bus: its cameras are rendered, its bus is used unless
            interface/channel are given (it is not stopped on close).
        estop: A threading.Event or callable; when it says stop, the robot is disabled.
        camera_size: (height, width) of every image.
        reply_timeout: Override [s] how long a cycle waits for feedback (slow adapters need more).
        servo_hz: Override [Hz] the servo thread's cycle rate.
        cameras: Cameras in observations (default: every camera of the robot that has a source).
        emulator_control: The side channel of an emulator in another process (``xr1 hw emulate --task T
            --control-port P``; a :class:`~xr1cli.hardware.scene_control.SceneClient`, not closed here): the
            cameras are rendered there. Its scene is an EmulatedScene of its own.
    """

    def __init__(
        self,
        description: RobotDescription,
        hardware: HardwareDescription | str | Path | None = None,
        interface: str | None = None,
        channel: str | None = None,
        bitrate: int | None = None,
        emulate: bool = False,
        emulator: Any = None,
        estop: EStop | None = None,
        camera_size: tuple[int, int] = (96, 96),
        reply_timeout: float | None = None,
        servo_hz: float | None = None,
        cameras: tuple[str, ...] | None = None,
        emulator_control: Any = None,
    ) -> None:
        super().__init__(description, camera_size)
        if emulator_control is not None and (emulate or emulator is not None):
            raise UsageError("emulator_control= is for an emulator in another process; not with emulate/emulator")
        self.camera_names = tuple(description.camera(c).name for c in cameras) if cameras is not None else None
        self._remote = emulator_control
        space = self.action_space
        # motor safety, whatever act() is sent: position limits, velocity limits of the setpoint ramp
        self._low, self._high, self._max_velocity = space.low, space.high, space.max_velocity
        self._paused = False  # servo: refresh frames only, no MIT commands (around a remote scene reset)
        self._cycle_lock = threading.Lock()  # held by the servo thread for one whole command cycle
        hw = (
            hardware
            if isinstance(hardware, HardwareDescription)
            else load_hardware(description, hardware and Path(hardware))
        )
        if emulate and emulator is None:
            interface, channel = "virtual", channel or f"xr1-emulated-{next(_channels)}"
        self.hardware = hw if servo_hz is None else replace(hw, servo_hz=servo_hz)
        self._explicit_bus = interface is not None or channel is not None
        self.bus_config = hw.bus.with_overrides(
            interface=interface, channel=channel, bitrate=bitrate, reply_timeout=reply_timeout
        )
        self.estop = estop
        self._emulate, self.emulator, self._own_emulator = emulate, emulator, False
        self._lock = threading.Lock()
        self.state = SafeState.DISABLED
        self.reason = "not connected"
        self._transport: Transport | None = None
        self.bus: MotorBus | None = None
        self._thread: threading.Thread | None = None
        self._running = False
        self._cameras: dict[str, CameraSource] = {}
        self._ff: FeedForward | None = None
        self._silent_cycles = 1
        self.tripped_cycle = -1  # bus.stats.cycles when the robot entered `disabled` (-1: not tripped)
        self.last_trip: Trip | None = None  # the last trip (kept after rearm(): what deploy results record)
        self.feedforward = np.zeros(len(self.hardware.motors))  # (n_motors,) [N·m] motor side, last sent

    # -- lifecycle -------------------------------------------------------------------------------
    def _connect(self) -> None:
        if self.emulator is not None and self.emulator.channel is not None and not self._explicit_bus:
            self.bus_config = self.bus_config.with_overrides(
                interface=self.emulator.interface, channel=self.emulator.channel
            )
        try:
            if self._emulate and self.emulator is None:
                from xr1cli.hardware.emulator import Emulator

                self.emulator = Emulator(self.description, self.hardware)
                self.emulator.start_virtual(self.bus_config.channel)
                self._own_emulator = True
            self._transport = Transport(self.bus_config)
            # a lost reply blinds its motor until written off: keep that well inside feedback_timeout
            max_age = min(
                self.hardware.feedback_timeout / 2, 3 * self.bus_config.reply_timeout + 1 / self.hardware.servo_hz
            )
            self.bus = MotorBus(self._transport, self.hardware.motors, max_age)
            self._open_cameras()
            self._fk = _Kinematics(self.description)
            mode = self.hardware.feedforward
            self._ff = FeedForward(self.description, self.hardware.motors, mode) if mode != "none" else None
            self._bring_up()  # enables the motors: the servo thread must follow at once (their watchdogs run)
            self._t0 = time.monotonic()
            # a motor is silent after feedback_timeout *and* that many of our cycles without its fresh feedback:
            # a stall of this process (not scheduled for a while) is not a motor's silence
            self._silent_cycles = max(1, math.ceil(self.hardware.feedback_timeout * self.hardware.servo_hz))
            self._running = True
            self._thread = threading.Thread(target=self._servo, name="can-servo", daemon=True)
            self._thread.start()
        except BaseException:
            self._shutdown()
            raise

    def _close(self) -> None:
        self._shutdown()

    def _shutdown(self) -> None:
        """Stop the servo thread, disable every motor, release the bus — each step runs even if one fails."""
        self._running = False
        try:
            if self._thread is not None and self._thread is not threading.current_thread():
                self._thread.join(timeout=2.0)
            self._thread = None
            if self.bus is not None:
                for _ in range(3):
                    if len(self.bus.special_all(dm.Special.DISABLE, 0.02)) == len(self.bus.status):
                        break
        finally:
            self.state, self.reason = SafeState.DISABLED, "closed"
            try:
                for cam in self._cameras.values():
                    cam.close()
                self._cameras = {}
                if self._transport is not None:
                    self._transport.close()
                    self._transport = None
            finally:
                if self._own_emulator and self.emulator is not None:
                    self.emulator.stop()
                    self.emulator, self._own_emulator = None, False

    # -- the interface ---------------------------------------------------------------------------
    @property
    def step_cap(self) -> float:
        """hardware.toml's ``max_step`` [rad] (gripper rows: normalized): the safety filter applies it."""
        return self.hardware.max_step

    def _act(self, action: np.ndarray) -> None:
        if triggered(self.estop):
            self.trip("e-stop")
        if self.state is SafeState.DISABLED:
            raise self._stopped()
        try:
            target = np.clip(require_finite(action, self.action_space), self._low, self._high)
        except SafetyError:
            self._enter_hold("non-finite action")
            raise
        with self._lock:
            now = time.monotonic()
            # from what the motors were last sent: never a jump, however late this act() or stalled the servo
            start = self._hold if self.state is SafeState.HOLD else self._setpoint.copy()
            self._set_ramp(start, target, now)
            self.state, self.reason = SafeState.RUNNING, ""

    def _observe(self) -> Observation:
        q = self._measured()
        joints, grippers = [], []
        for value, m in zip(q, self.hardware.motors, strict=True):
            (grippers if m.is_gripper else joints).append(value)
        joint_positions = np.array(joints)
        images = {name: cam.read() for name, cam in self._cameras.items()}
        now = time.monotonic()
        assert self.bus is not None
        oldest = min(s.last_seen for s in self.bus.status)
        return Observation(
            images=images,
            joint_positions=joint_positions,
            gripper=np.clip(grippers, 0.0, 1.0),  # as the simulation reports it; `xr1 hw check` shows raw values
            timestamp=now - self._t0,
            ee_poses=self._fk.ee_poses(joint_positions),
            # tripped: positions frozen at the last reading; or a motor without fresh feedback for its timeout
            stale=self.state is SafeState.DISABLED or now - oldest > self.hardware.feedback_timeout,
        )

    def reposition(self, move: Callable[[], np.ndarray]) -> Observation:
        """Let something else move the motors (an emulated scene's reset teleports the arm), then hold there.

        While ``move()`` runs the servo thread sends no MIT command (it keeps refreshing feedback), so no command
        for the old pose drags the new one back. ``move()`` returns the joint positions (action layout, joint
        side) the motors are at afterwards; the robot holds them (``hold``) and returns the first observation fed
        by replies to frames sent after the move.

        Raises:
            SafetyError: the robot is disabled (or ``move()`` failed: the robot trips).
            HardwareError: no fresh feedback within 1 s of the move.
        """
        if self.state is SafeState.DISABLED:
            raise self._stopped()
        with self._cycle_lock, self._lock:  # no command cycle in flight from here on
            self._paused = True
        try:
            joints = np.asarray(move(), dtype=np.float64)
        except BaseException as e:
            self.trip(f"scene reset failed: {e}")
            self._paused = False
            raise
        with self._lock:
            if self.state is not SafeState.DISABLED:
                home = np.clip(joints, self._low, self._high)
                self._hold = home
                self.state, self.reason = SafeState.HOLD, "reset"
                for s in self.bus.status:  # type: ignore[union-attr]
                    s.accept_jump = True  # the scene teleported: the next reply may move faster than VMAX
            self._paused = False
            t_moved = time.monotonic()
        return self._await_feedback_after(t_moved)

    def _await_feedback_after(self, t: float) -> Observation:
        assert self.bus is not None
        deadline = t + 1.0
        while any(s.answered_sent <= t for s in self.bus.status):  # answers to frames sent after t
            if time.monotonic() > deadline or self.state is SafeState.DISABLED:
                raise HardwareError(f"no feedback after resetting the emulated scene ({self.reason})")
            time.sleep(0.002)
        return self._observe()

    def _stopped(self) -> SafetyError:
        """The error of a command to the disabled robot: RobotTripped with the trip's record, once it tripped."""
        message = f"robot '{self.description.name}' is stopped: {self.reason}"
        trip = self.last_trip
        if trip is None:
            return SafetyError(message)
        return RobotTripped(message, trip.reason, trip.to_json(), trip.line(self.description.name))

    @property
    def observation_space(self) -> ObservationSpace:
        names = list(self._cameras) if self._cameras else list(self.camera_names or self.description.camera_names)
        return ObservationSpace(cameras={n: self.camera_size for n in names}, state=self.action_space)
