"""The CAN backend: a :class:`Robot` whose arms are driven over python-can buses, each arm by its driver.

An arm's driver (:mod:`xr1cli.hardware.robot.driver`) is ``damiao`` (one Damiao motor per joint, MIT mode; every Damiao
arm on one bus) or ``piper`` (an AgileX Piper arm controller on a bus of its own), as ``hardware.toml`` says.
A servo thread runs command cycles at ``servo_hz``: each driver sends its command frames (Damiao: one MIT frame
per motor), then reads feedback. ``act()`` only sets the target; the servo thread ramps to it over one control
period, which also feeds the Damiao motors' own CAN-timeout watchdogs (a driver without such a watchdog gets the
host-side one of :mod:`xr1cli.hardware.robot.watchdog`). The step cap is the safety filter's, in front of the robot (:mod:`xr1cli.robots.safety`: one instance
per run, applied once); what protects the motors whatever ``act()`` is sent stays here: non-finite actions are
refused, targets are clamped to the position limits, and no setpoint moves faster than the velocity limits (a
larger step is ramped over as long as it takes). Safe states (``docs/hardware.md``):

- ``running``: the commanded target.
- ``hold``: every joint holds the position commanded when hold began (Damiao: with its own kp/kd); at connect, the
  measured position. Entered when ``act()`` gets a
  non-finite action (it raises SafetyError), or when no ``act()`` came for ``command_timeout``. Left by the next
  valid ``act()`` (ramped from the hold position).
- ``disabled`` (latched): disable frames to every motor (a Piper arm: its emergency stop, then disable). Entered
  on an e-stop, a fault a driver reports (a motor or arm fault, silent hardware: the silence rule of
  :func:`~xr1cli.hardware.damiao.driver.silence`; a non-finite feed-forward torque), bus-off, a burst of error
  frames, a dead bus (sends/reads keep failing), a stalled servo thread (the host watchdog), or an internal error. A trip prints one line on stderr (and
  logs it) naming the motor, the fault and the safe state, and is kept in ``last_trip``; ``act()`` raises
  RobotTripped (a SafetyError) naming the cause; ``observe()`` returns the frozen positions with ``stale=True``.
  Only an explicit ``rearm()`` (or a reconnect) leaves it.
- ``rearming``: ``rearm()`` in progress (the servo cycle and the host watchdog stand aside; only the re-arm sends;
  ``act()`` is refused). Left for ``hold`` once fresh feedback shows every arm enabled and normal, or back to
  ``disabled`` (one line saying why) when a motor does not come back or a stop came meanwhile.
Every MIT command carries a feed-forward torque, the robot's gravity at the measured state by default
(:mod:`xr1cli.hardware.damiao.feedforward`), through the torque check.
Leaving the context (normal end, Ctrl-C, exception) stops the servo thread and disables every motor.
The parts of CanRobot are mixins by concept: the servo thread and safe states (:mod:`xr1cli.hardware.robot.servo`),
bring-up (:mod:`xr1cli.hardware.robot.bringup`). An emulated task scene is a Scene of its own
(:mod:`xr1cli.hardware.emulation.emulated_scene`), which resets the world through :meth:`CanRobot.reposition`.
"""

from __future__ import annotations

import contextlib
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
from xr1cli.hardware.bus.transport import Transport
from xr1cli.hardware.config import BusConfig, HardwareDescription, load_hardware
from xr1cli.hardware.damiao.feedforward import FeedForward
from xr1cli.hardware.damiao.motorbus import MotorBus
from xr1cli.hardware.robot.bringup import BringUpMixin, _Kinematics
from xr1cli.hardware.robot.cameras import CameraSource
from xr1cli.hardware.robot.driver import ArmDriver
from xr1cli.hardware.robot.drivers import bus_keys, make_drivers
from xr1cli.hardware.robot.estop import EStop, triggered
from xr1cli.hardware.robot.servo import ERROR_BURST, ERROR_WINDOW, SafeState, ServoMixin, Trip
from xr1cli.hardware.robot.watchdog import HostWatchdog
from xr1cli.robots.description import RobotDescription
from xr1cli.robots.interface import Observation, ObservationSpace, Robot
from xr1cli.robots.safety import require_finite

__all__ = ["ERROR_BURST", "ERROR_WINDOW", "CanRobot", "SafeState", "Trip"]

_channels = itertools.count()
# [rad] after a scene reset the joint feedback must be this close to the pose the scene reports before the first
# observation is returned: feedback from before the teleport was 0.18-0.36 rad off on emulated Piper arms; a Damiao
# joint held under gravity settles within a few mrad (feedback that old but this close would not matter anyway)
REPOSITION_TOLERANCE = 0.02


class CanRobot(ServoMixin, BringUpMixin, Robot):
    """CAN-driven arms behind the robot interface.

    Args:
        description: The embodiment.
        hardware: A :class:`HardwareDescription` or a path to a hardware.toml (default: the robot's own).
        interface, channel, bitrate: Override the bus of the hardware description (``interface`` and ``bitrate``
            every bus's; ``channel`` only on a robot with one bus).
        emulate: Start an in-process emulator (:func:`~xr1cli.hardware.emulation.robots.emulate_robot`) on private
            virtual channels, one per bus.
        emulator: An emulator already serving the bus: its cameras are rendered, its bus is used unless
            interface/channel are given (it is not stopped on close).
        estop: A threading.Event or callable; when it says stop, the robot is disabled.
        camera_size: (height, width) of every image.
        reply_timeout: Override [s] how long a cycle waits for feedback (slow adapters need more).
        servo_hz: Override [Hz] the servo thread's cycle rate.
        cameras: Cameras in observations (default: every camera of the robot that has a source).
        emulator_control: The side channel of an emulator in another process (``xr1 hw emulate --task T
            --control-port P``; a :class:`~xr1cli.hardware.emulation.scene_control.SceneClient`, not closed here): the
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
        self.hardware = hw if servo_hz is None else replace(hw, servo_hz=servo_hz)
        self._explicit_bus = interface is not None or channel is not None
        self._buses = _buses(hw, interface, channel, bitrate, reply_timeout, emulate and emulator is None)
        self.bus_config: BusConfig | None = self._buses.get("damiao")  # the Damiao motors' bus (None: no motors)
        self.estop = estop
        self._emulate, self.emulator, self._own_emulator = emulate, emulator, False
        self._lock = threading.Lock()
        self.state = SafeState.DISABLED
        self.reason = "not connected"
        self._rearm_abort: str | None = None  # a stop that came during rearm() (it aborts with this reason)
        self.drivers: list[ArmDriver] = []
        self._transport: Transport | None = None  # the Damiao motors' bus, once connected
        self.bus: MotorBus | None = None  # the Damiao motors, once connected
        self._watchdog: HostWatchdog | None = None
        self._thread: threading.Thread | None = None
        self._running = False
        self._cameras: dict[str, CameraSource] = {}
        self._ff: FeedForward | None = None
        self._silent_cycles = 1
        self.tripped_cycle = -1  # a driver's bus cycle count when the robot entered `disabled` (-1: not tripped)
        self.last_trip: Trip | None = None  # the last trip (kept after rearm(): what deploy results record)
        self.servo_cycles = 0  # command cycles run
        self._gripper_rows = np.array([n.endswith("_gripper") for n in self.action_space.names])

    # -- lifecycle -------------------------------------------------------------------------------
    @property
    def feedforward(self) -> np.ndarray:
        """(n_motors,) [N·m] the Damiao motors' feed-forward torques (motor side), as last sent."""
        d = self._damiao()
        return d.feedforward if d is not None else np.zeros(0)

    def _damiao(self):  # noqa: ANN202 - DamiaoDriver | None
        return next((d for d in self.drivers if d.name == "damiao"), None)

    def _connect(self) -> None:
        if self.emulator is not None and not self._explicit_bus:
            for key, (interface, channel) in self.emulator.endpoints().items():
                self._buses[key] = self._buses[key].with_overrides(interface=interface, channel=channel)
            self.bus_config = self._buses.get("damiao")
        try:
            if self._emulate and self.emulator is None:
                from xr1cli.hardware.emulation.robots import emulate_robot

                self.emulator = emulate_robot(
                    self.description, self.hardware, {k: b.channel for k, b in self._buses.items()}
                )
                self._own_emulator = True
            self.drivers = make_drivers(self.description, self.hardware, self._buses)
            for d in self.drivers:
                d.open()
            if (damiao := self._damiao()) is not None:
                self._transport, self.bus, self._ff = damiao.transport, damiao.bus, damiao.ff
            self._open_cameras()
            self._fk = _Kinematics(self.description)
            self._bring_up()  # enables the hardware: the servo thread must follow at once (Damiao watchdogs run)
            self._t0 = time.monotonic()
            # hardware is silent after feedback_timeout *and* that many of our cycles without its fresh feedback:
            # a stall of this process (not scheduled for a while) is not the hardware's silence
            self._silent_cycles = max(1, math.ceil(self.hardware.feedback_timeout * self.hardware.servo_hz))
            self._running = True
            self._thread = threading.Thread(target=self._servo, name="can-servo", daemon=True)
            self._thread.start()
            if unguarded := [d for d in self.drivers if not d.own_watchdog]:
                self._watchdog = HostWatchdog(self, unguarded)
        except BaseException:
            self._shutdown()
            raise

    def _close(self) -> None:
        self._shutdown()

    def _shutdown(self) -> None:
        """Stop the servo thread, disable every arm, release the buses — each step runs even if one fails."""
        self._running = False
        try:
            if self._watchdog is not None:
                self._watchdog.stop()
                self._watchdog = None
            if self._thread is not None and self._thread is not threading.current_thread():
                self._thread.join(timeout=2.0)
            self._thread = None
            for d in self.drivers:
                with contextlib.suppress(Exception):
                    for _ in range(3):
                        if d.disable(0.02):
                            break
        finally:
            self.state, self.reason = SafeState.DISABLED, "closed"
            try:
                for cam in self._cameras.values():
                    cam.close()
                self._cameras = {}
                errors = []
                for d in self.drivers:  # every bus is released, even after one failed to close
                    try:
                        d.close()
                    except HardwareError as e:
                        errors.append(e)
                self._transport = None
                if errors:
                    raise errors[0]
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
        if self.state.stopped:
            raise self._stopped()
        try:
            target = np.clip(require_finite(action, self.action_space), self._low, self._high)
        except SafetyError:
            self._enter_hold("non-finite action")
            raise
        with self._lock:
            if self.state.stopped:  # tripped (or a re-arm began) since the check above
                raise self._stopped()
            now = time.monotonic()
            # from what the motors were last sent: never a jump, however late this act() or stalled the servo
            start = self._hold if self.state is SafeState.HOLD else self._setpoint.copy()
            self._set_ramp(start, target, now)
            self.state, self.reason = SafeState.RUNNING, ""

    def _observe(self) -> Observation:
        q = self._measured()
        joint_positions = q[~self._gripper_rows]
        images = {name: cam.read() for name, cam in self._cameras.items()}
        now = time.monotonic()
        oldest = min(d.oldest_feedback() for d in self.drivers)
        return Observation(
            images=images,
            joint_positions=joint_positions,
            gripper=np.clip(
                q[self._gripper_rows], 0.0, 1.0
            ),  # as the simulation reports it; `xr1 hw check` shows raw values
            timestamp=now - self._t0,
            ee_poses=self._fk.ee_poses(joint_positions),
            # tripped: positions frozen at the last reading; or a motor without fresh feedback for its timeout
            stale=self.state.stopped or now - oldest > self.hardware.feedback_timeout,
        )

    def reposition(self, move: Callable[[], np.ndarray]) -> Observation:
        """Let something else move the motors (an emulated scene's reset teleports the arm), then hold there.

        While ``move()`` runs the servo thread sends no command (it keeps refreshing feedback), so no command
        for the old pose drags the new one back. ``move()`` returns the joint positions (action layout, joint
        side) the joints are at afterwards; the robot holds them (``hold``; commands resume, and the silence rule
        counts again, once fresh feedback shows them there) and returns the first observation fed by feedback
        fresher than the move whose joints are there (within :data:`REPOSITION_TOLERANCE`): feedback the hardware
        sent before the move can still be read after it (queued on the bus or in an adapter's buffer), and an
        expert or a policy started from it would plan from the old pose (measured on emulated Piper arms: up to
        0.36 rad off for ~0.1 s after a reset).

        Raises:
            SafetyError: the robot is disabled (or ``move()`` failed: the robot trips).
            HardwareError: no fresh feedback within 1 s of the move.
        """
        if self.state.stopped:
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
            if not self.state.stopped:
                home = np.clip(joints, self._low, self._high)
                self._hold = home
                self.state, self.reason = SafeState.HOLD, "reset"
                for d in self.drivers:
                    d.accept_jump()  # the scene teleported: the next feedback may move faster than the joints can
            t_moved = time.monotonic()
        try:
            return self._await_feedback_after(t_moved, joints)
        finally:
            self._paused = False

    def _await_feedback_after(self, t: float, joints: np.ndarray) -> Observation:
        """Still paused (no commands, no silence counted) until feedback newer than ``t`` shows the joints at the
        reset pose: an emulator busy resetting its scene (another process: recompiling, settling) sends nothing for
        a while, which is not the arms' silence, and feedback it sent before the teleport can still arrive after it.
        Unpausing as soon as any newer frame arrived tripped the 50 ms feedback timeout in 1 of 3 emulated handovers
        over SLCAN; the pose check passes at the first truly fresh reading (Piper: exact; Damiao: within the
        tolerance while its latched command holds)."""
        deadline = t + 1.0
        arm_joints = ~self._gripper_rows
        while True:
            if all(d.answered_after(t) for d in self.drivers):
                obs = self._observe()
                if np.abs(obs.state(self.description) - joints)[arm_joints].max() <= REPOSITION_TOLERANCE:
                    return obs
            if time.monotonic() > deadline or self.state.stopped:
                raise HardwareError(f"no feedback at the reset pose after resetting the emulated scene ({self.reason})")
            time.sleep(0.002)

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


def _buses(
    hw: HardwareDescription,
    interface: str | None,
    channel: str | None,
    bitrate: int | None,
    reply_timeout: float | None,
    emulate: bool,
) -> dict[str, BusConfig]:
    """Each driver's bus (``damiao``, or a Piper arm's name) with the overrides: ``channel`` names one bus only;
    ``emulate`` puts every bus on a private virtual channel."""
    buses = bus_keys(hw)
    if channel is not None and len(buses) > 1:
        listed = ", ".join(f"{k}: {b.channel}" for k, b in buses.items())
        raise UsageError(f"robot '{hw.robot}' has {len(buses)} buses ({listed}): set their channels in a hardware.toml")
    if emulate:
        n = next(_channels)
        interface = "virtual"
        names = {k: channel or f"xr1-emulated-{n}" if k == "damiao" else f"xr1-emulated-{n}-{k}" for k in buses}
        return {k: b.with_overrides(interface=interface, channel=names[k], bitrate=bitrate, reply_timeout=reply_timeout)
                for k, b in buses.items()}  # fmt: skip
    return {
        k: b.with_overrides(interface=interface, channel=channel, bitrate=bitrate, reply_timeout=reply_timeout)
        for k, b in buses.items()
    }
