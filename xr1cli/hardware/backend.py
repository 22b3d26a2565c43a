"""The CAN backend: a :class:`Robot` whose joints and grippers are Damiao motors on a python-can bus.

A servo thread runs command cycles at ``servo_hz``: one MIT frame per motor, then feedback. ``act()`` only sets
the target (after the safety filter); the servo thread ramps to it over one control period, which also feeds the
motors' own CAN-timeout watchdogs. Safe states (``docs/hardware.md``):

- ``running``: the filtered policy command.
- ``hold``: every motor holds the position commanded when hold began (with its own kp/kd); at connect, the
  measured position. Entered when ``act()`` gets a
  non-finite action (it raises SafetyError), or when no ``act()`` came for ``command_timeout``. Left by the next
  valid ``act()`` (step-capped from the hold position).
- ``disabled`` (latched): disable frames to every motor. Entered on an e-stop, a motor fault, a motor without
  fresh feedback for ``feedback_timeout`` (and as many servo cycles), a non-finite feed-forward torque, bus-off, a
  burst of error frames, a dead bus (sends/reads keep failing), or an internal error. ``act()`` raises SafetyError
  naming the cause.
Every MIT command carries a feed-forward torque, the robot's gravity at the measured state by default
(:mod:`xr1cli.hardware.feedforward`), through the torque check.
Leaving the context (normal end, Ctrl-C, exception) stops the servo thread and disables every motor.
"""

from __future__ import annotations

import contextlib
import enum
import itertools
import math
import threading
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from xr1cli.deploy.safety import ActionFilter
from xr1cli.errors import HardwareError, NotAvailableError, SafetyError, UsageError
from xr1cli.hardware import damiao as dm
from xr1cli.hardware.cameras import CameraSource, EmulatorCamera, OpenCVCamera
from xr1cli.hardware.config import HardwareDescription, load_hardware
from xr1cli.hardware.estop import EStop, triggered
from xr1cli.hardware.feedforward import FeedForward, limit_torques
from xr1cli.hardware.motorbus import MotorBus
from xr1cli.hardware.transport import Transport
from xr1cli.robots.description import RobotDescription
from xr1cli.robots.interface import Observation, ObservationSpace, Robot

_channels = itertools.count()
ERROR_BURST, ERROR_WINDOW = 10, 0.1  # this many error frames within this many [s] disable the robot


class SafeState(enum.StrEnum):
    RUNNING = "running"
    HOLD = "hold"
    DISABLED = "disabled"


class CanRobot(Robot):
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
        task: With ``emulate``: the emulated motors drive this task's simulation scene (a SimRobot), so
            ``reset(seed)``, ``success()``, ``instruction``, ``max_steps`` and ``keypoints()`` work as in simulation.
        cameras: Cameras in observations (default: every camera of the robot that has a source).
        emulator_control: ``127.0.0.1:PORT`` of an emulator's side channel in another process
            (``xr1 hw emulate --task T --control-port P``): reset/success/keypoints/cameras of its task scene, as
            with ``task``. Emulator-only: a real robot has no such oracle (:mod:`xr1cli.hardware.scene_control`).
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
        task: str | None = None,
        cameras: tuple[str, ...] | None = None,
        emulator_control: str | None = None,
    ) -> None:
        super().__init__(description, camera_size)
        if task is not None and not emulate:
            raise UsageError("task= needs emulate=True: only an emulated scene can be reset and scored")
        if emulator_control is not None and (emulate or emulator is not None):
            raise UsageError("emulator_control= is for an emulator in another process; not with emulate/emulator")
        self.task_name, self.sim = task, None
        self.camera_names = tuple(description.camera(c).name for c in cameras) if cameras is not None else None
        self._control_address, self._remote, self._ik_scene = emulator_control, None, None
        self._remote_info: dict[str, Any] = {}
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
        self.filter = ActionFilter(self.action_space, self.control_period, max_step=hw.max_step)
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

                if self.task_name is not None:
                    self.emulator = self._scene_emulator()
                else:
                    self.emulator = Emulator(self.description, self.hardware)
                    self.emulator.start_virtual(self.bus_config.channel)
                self._own_emulator = True
            if self._control_address is not None:
                from xr1cli.hardware.scene_control import SceneClient

                self._remote = SceneClient(self._control_address)
                info = self._remote.call("info")
                if info["robot"] != self.description.name:
                    raise HardwareError(
                        f"the emulator at {self._control_address} emulates '{info['robot']}', "
                        f"not '{self.description.name}'"
                    )
                self.task_name, self._remote_info = info["task"], info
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

    def _scene_emulator(self) -> Any:
        from xr1cli.hardware.emulator import emulate_scene
        from xr1cli.sim.backend import SimRobot

        self.sim = SimRobot(self.description, task=self.task_name, camera_size=self.camera_size, render=False)
        self.sim.connect()
        self.sim.reset(None)
        return emulate_scene(self.sim, self.hardware, self.bus_config.channel)

    def _bring_up(self) -> None:
        bus = self.bus
        assert bus is not None
        bus.read_limits()
        for i, m in enumerate(self.hardware.motors):
            bus.write_param(i, dm.Register.TIMEOUT, m.can_timeout)
        self._require_all(bus.refresh_all(0.05), "refresh")
        for s in bus.status:
            assert s.feedback is not None
            if s.feedback.state is dm.MotorState.COMMUNICATION_LOST:
                bus.special_all(dm.Special.CLEAR_FAULT, 0.05)  # left over from an earlier session: benign
            elif s.feedback.state.is_fault:
                raise HardwareError(f"motor '{s.config.joint}' reports {s.feedback.state.name}; fix it, then clear it")
        self._require_all(bus.special_all(dm.Special.ENABLE, 0.05), "enable")
        for s in bus.status:
            if s.feedback is None or s.feedback.state is not dm.MotorState.ENABLED:
                raise HardwareError(f"motor '{s.config.joint}' did not enable")
        q = self._measured()
        self.filter.reset(q)
        self._hold = self.filter.previous.copy()  # type: ignore[union-attr]
        self._from, self._to, self._t_act = self._hold.copy(), self._hold.copy(), time.monotonic()
        self.state, self.reason, self._disables_left = SafeState.HOLD, "connected, no command yet", 0

    def _require_all(self, answered: set[int], what: str) -> None:
        assert self.bus is not None
        missing = [s.config for i, s in enumerate(self.bus.status) if i not in answered]
        if missing:
            ids = ", ".join(f"'{m.joint}' (0x{m.can_id:02X})" for m in missing)
            raise HardwareError(
                f"no answer to {what} from motor(s) {ids} on {self.bus_config.interface}:{self.bus_config.channel}"
            )

    def _open_cameras(self) -> None:
        configured = {c.name: c.source for c in self.hardware.cameras}
        emulated = self.emulator is not None or self._remote is not None
        for name in self.camera_names or self.description.camera_names:
            source = configured.get(name, "emulator" if emulated else None)
            if source == "emulator" and self._remote is not None:
                from xr1cli.hardware.scene_control import RemoteCamera

                self._cameras[name] = RemoteCamera(self._remote, name, self.camera_size)
            elif source == "emulator" and self.emulator is not None:
                self._cameras[name] = EmulatorCamera(self.emulator.plant, name, self.camera_size)
            elif source is not None and source != "emulator":
                self._cameras[name] = OpenCVCamera(name, source, self.camera_size)
        for cam in self._cameras.values():
            cam.read()  # the first frame is slow (GL context, device start): take it before motors are enabled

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
                if self.sim is not None:
                    self.sim.close()
                    self.sim = None
                if self._remote is not None:
                    self._remote.close()
                    self._remote = None
                if self._ik_scene is not None:
                    self._ik_scene.close()
                    self._ik_scene = None

    # -- the interface ---------------------------------------------------------------------------
    def _act(self, action: np.ndarray) -> None:
        if triggered(self.estop):
            self.trip("e-stop")
        if self.state is SafeState.DISABLED:
            raise SafetyError(f"robot '{self.description.name}' is stopped: {self.reason}")
        try:
            safe = self.filter(action, elapsed=time.monotonic() - self._t_act)
        except SafetyError:
            self._enter_hold("non-finite action")
            raise
        with self._lock:
            now = time.monotonic()
            start = self._hold if self.state is SafeState.HOLD else self._ramp(now)[0]
            self._from, self._to, self._t_act = start, safe, now
            self.state, self.reason = SafeState.RUNNING, ""

    def _observe(self) -> Observation:
        q = self._measured()
        joints, grippers = [], []
        for value, m in zip(q, self.hardware.motors, strict=True):
            (grippers if m.is_gripper else joints).append(value)
        joint_positions = np.array(joints)
        images = {name: cam.read() for name, cam in self._cameras.items()}
        return Observation(
            images=images,
            joint_positions=joint_positions,
            gripper=np.clip(grippers, 0.0, 1.0),  # as the simulation reports it; `xr1 hw check` shows raw values
            timestamp=time.monotonic() - self._t0,
            ee_poses=self._fk.ee_poses(joint_positions),
        )

    def _reset(self, seed: int | None) -> Observation:
        """Emulated task scene only: reset the simulation (seeded) and hold its new pose."""
        if self._remote is not None and self.bus is not None:
            return self._remote_reset(seed)
        if self.sim is None or self.emulator is None or self.bus is None:
            return super()._reset(seed)
        if self.state is SafeState.DISABLED:
            raise SafetyError(f"robot '{self.description.name}' is stopped: {self.reason}")
        with self._lock, self.emulator.plant.lock:
            self.sim.reset(seed)
            self._hold_after_reset(np.asarray(self.emulator.joint_positions()))
            t_reset = time.monotonic()
        return self._await_feedback_after(t_reset)

    def _remote_reset(self, seed: int | None) -> Observation:
        """Reset the scene of an emulator in another process through its side channel.

        The servo thread pauses its MIT commands (it keeps refreshing feedback) while the emulator resets and
        latches its motors on the new pose, so no command for the old pose drags the scene back.
        """
        assert self._remote is not None
        if self.state is SafeState.DISABLED:
            raise SafetyError(f"robot '{self.description.name}' is stopped: {self.reason}")
        with self._cycle_lock, self._lock:  # no command cycle in flight from here on
            self._paused = True
        try:
            answer = self._remote.call("reset", seed=seed)
        except BaseException as e:
            self.trip(f"emulator reset failed: {e}")
            self._paused = False
            raise
        with self._lock:
            if self.state is not SafeState.DISABLED:
                self._hold_after_reset(np.asarray(answer["joints"]))
            self._paused = False
            t_reset = time.monotonic()
        self._remote_info.update(instruction=answer["instruction"], max_steps=answer["max_steps"])
        return self._await_feedback_after(t_reset)

    def _hold_after_reset(self, joints: np.ndarray) -> None:
        """Hold the reset scene's pose (call under ``_lock``)."""
        assert self.bus is not None
        home = np.clip(joints, self.filter.low, self.filter.high)
        self._hold = home
        self.filter.reset(home)
        self.state, self.reason = SafeState.HOLD, "reset"
        for s in self.bus.status:
            s.accept_jump = True  # the scene teleported: the next reply may move faster than VMAX

    def _await_feedback_after(self, t_reset: float) -> Observation:
        assert self.bus is not None
        deadline = t_reset + 1.0
        while any(s.answered_sent <= t_reset for s in self.bus.status):  # answers to frames sent after the reset
            if time.monotonic() > deadline or self.state is SafeState.DISABLED:
                raise HardwareError(f"no feedback after resetting the emulated scene ({self.reason})")
            time.sleep(0.002)
        return self._observe()

    # -- emulated task scenes (in-process or through the side channel); a real robot has none of these --------
    @property
    def emulated_scene(self) -> bool:
        """Whether reset(seed)/success()/keypoints() work: an emulated task scene, in-process or remote."""
        return self.sim is not None or self._remote is not None

    def success(self) -> bool:
        """Whether the emulated scene's task is solved (emulated task scenes only)."""
        if self._remote is not None:
            return bool(self._remote.call("success")["success"])
        if self.sim is None or self.emulator is None:
            raise NotAvailableError(
                "success() needs an emulated task scene (emulate=True, task=... or emulator_control=...); "
                "a real robot cannot tell"
            )
        with self.emulator.plant.lock:
            return bool(self.sim.success())

    def keypoints(self) -> dict[str, np.ndarray]:
        """The emulated scene's task keypoints (docs/tasks.md); emulated task scenes only."""
        if self._remote is not None:
            return {k: np.asarray(v) for k, v in self._remote.call("keypoints")["keypoints"].items()}
        if self.sim is None or self.emulator is None:
            raise NotAvailableError("keypoints() needs an emulated task scene")
        with self.emulator.plant.lock:
            return {k: np.array(v) for k, v in self.sim.keypoints().items()}

    @property
    def task(self) -> Any:
        """The emulated scene's Task (None without one)."""
        if self.sim is not None:
            return self.sim.task
        if self.task_name is not None:
            from xr1cli.sim.tasks import get_task

            return get_task(self.task_name)
        return None

    @property
    def model(self) -> mujoco.MjModel:
        """A MuJoCo model of the task scene, for kinematics (experts' IK). Never step it."""
        if self.sim is not None:
            return self.sim.model
        if self._ik_scene is None:
            if self.task_name is None:
                raise NotAvailableError("model needs an emulated task scene")
            from xr1cli.sim.backend import SimRobot

            self._ik_scene = SimRobot(self.description, task=self.task_name, render=False)
            self._ik_scene.connect()
        return self._ik_scene.model

    @property
    def instruction(self) -> str:
        if self._remote is not None:
            return str(self._remote_info["instruction"])
        return self.sim.instruction if self.sim is not None else ""

    @property
    def max_steps(self) -> int:
        if self._remote is not None:
            return int(self._remote_info["max_steps"])
        if self.sim is None:
            raise NotAvailableError("max_steps needs an emulated task scene")
        return int(self.sim.max_steps)

    @property
    def observation_space(self) -> ObservationSpace:
        names = list(self._cameras) if self._cameras else list(self.camera_names or self.description.camera_names)
        return ObservationSpace(cameras={n: self.camera_size for n in names}, state=self.action_space)

    def _measured(self) -> np.ndarray:
        """Joint-side positions of every motor, action layout (grippers normalized)."""
        assert self.bus is not None
        out = []
        for s in self.bus.status:
            if s.feedback is None:
                raise HardwareError(f"no feedback yet from motor '{s.config.joint}'")
            out.append(s.config.from_motor(s.feedback.q))
        return np.array(out)

    # -- safe states -----------------------------------------------------------------------------
    def trip(self, reason: str) -> None:
        """Enter the latched ``disabled`` state (the servo thread sends the disable frames)."""
        with self._lock:
            if self.state is not SafeState.DISABLED:
                self.state, self.reason, self._disables_left = SafeState.DISABLED, reason, 3
                self.tripped_cycle = self.bus.stats.cycles if self.bus is not None else -1

    def _enter_hold(self, reason: str) -> None:
        """Stop the ramp where it is now and hold that commanded position (no jump on the bus)."""
        with self._lock:
            if self.state is SafeState.DISABLED:
                return
            if self.state is SafeState.RUNNING:
                self._hold = np.clip(self._ramp(time.monotonic())[0], self.filter.low, self.filter.high)
            self.filter.reset(self._hold)
            self.state, self.reason = SafeState.HOLD, reason

    def _ramp(self, now: float) -> tuple[np.ndarray, np.ndarray]:
        """Target position and velocity (joint side) on the line from the previous to the current action."""
        alpha = (now - self._t_act) / self.control_period
        if alpha >= 1.0:
            return self._to.copy(), np.zeros_like(self._to)
        return self._from + alpha * (self._to - self._from), (self._to - self._from) / self.control_period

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
                q, dq = self._ramp(now)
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
                self.trip(f"motor '{s.config.joint}' reports {fb.state.name}")
            elif fb is not None and fb.state is dm.MotorState.DISABLED:
                self.trip(f"motor '{s.config.joint}' is disabled (power loss or reset?)")
            elif now - s.last_seen > self.hardware.feedback_timeout and s.silent_cycles >= self._silent_cycles:
                silent = (now - s.last_seen) * 1000
                self.trip(
                    f"no fresh feedback from motor '{s.config.joint}' for {silent:.0f} ms ({s.silent_cycles} cycles)"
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


class _Kinematics:
    """End-effector poses from measured joint positions (MuJoCo forward kinematics on a private MjData)."""

    def __init__(self, description: RobotDescription) -> None:
        self.model = mujoco.MjModel.from_xml_path(str(description.mjcf))
        self.data = mujoco.MjData(self.model)
        self.description = description
        joints = [j for arm in description.arms for j in arm.joints]
        self.adr = [self.model.jnt_qposadr[mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in joints]
        self.sites = {
            a.name: mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, a.ee_site) for a in description.arms
        }

    def ee_poses(self, joint_positions: np.ndarray) -> dict[str, np.ndarray]:
        self.data.qpos[self.adr] = joint_positions
        mujoco.mj_kinematics(self.model, self.data)
        poses = {}
        for arm, sid in self.sites.items():
            quat = np.empty(4)
            mujoco.mju_mat2Quat(quat, self.data.site_xmat[sid])
            poses[arm] = np.concatenate([self.data.site_xpos[sid], quat])  # (7,) xyz [m], quat wxyz
        return poses
