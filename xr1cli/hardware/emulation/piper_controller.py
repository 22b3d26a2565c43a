"""An emulated AgileX Piper arm controller: the Piper protocol's state machine on a python-can port.

One thread serves one arm's bus (the in-process ``virtual`` bus, or an emulated SLCAN adapter on a loopback TCP
port, as :class:`~xr1cli.hardware.emulation.damiao_emulator.Emulator` does for Damiao motors). It decodes the host's commands with
:mod:`xr1cli.hardware.piper.protocol`, moves its joint setpoints by a first-order model (they track their targets with
time constant ``tau`` [s], at most ``max_speed`` [rad/s] scaled by the commanded speed [%]), and sends the
feedback frames of :mod:`xr1cli.hardware.piper.feedback` every ``feedback_period`` [s], unasked. Alone, the
setpoints are the joints; with ``measure`` (a :class:`~xr1cli.hardware.emulation.piper_station.PiperStation`: MuJoCo behind
the arms) the setpoints drive the simulated joint servos and the feedback reports the simulated joints.

The state machine, as far as the SDK documents it: power-on in standby with every motor disabled; 0x151 selects
the control mode; joints move only in CAN command mode, move mode J, with their motor enabled (0x471) and the arm
in a normal state; a joint or gripper target beyond the documented limits is ignored and reported (state
TARGET_BEYOND_LIMIT: the real arm's reaction to a gripper target is not documented, this is a guess);
0x150 stop freezes the arm (EMERGENCY_STOP) and 0x150 resume resets it (SDK: "loses power, errors cleared"):
standby, motors disabled, faults cleared. What the real arm does when commands stop is not documented: the
emulator holds its last targets, and a host must not rely on that. A disabled joint holds where it is here (the
real arm sags under gravity).

:class:`PiperFaults` injects, while running: a forced arm state, lost joints (communication bits set, their motor
frames stop, the joint freezes), joints beyond limit (limit bits), a collision on a joint (state COLLISION, the
driver's collision bit, the arm stops), extra driver and gripper status bits, motors that lose enable (power
loss), a hot driver, an undefined state byte, dropped, late and garbage feedback, and a stall of the controller's
own thread (what a busy host process does to an in-process emulator: :mod:`~xr1cli.hardware.emulation.clock` records it).
"""

from __future__ import annotations

import contextlib
import heapq
import math
import random
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import can

from xr1cli.hardware.bus.ports import Port, PortServing, VirtualPort
from xr1cli.hardware.emulation.clock import EmulatorClock
from xr1cli.hardware.piper import feedback as pf
from xr1cli.hardware.piper import protocol as pp

PIPER_MAX_SPEED = (3.1416, 3.4034, 3.1416, 3.927, 3.927, 3.927)  # [rad/s] as robots/agilex_dual/robot.toml
GRIPPER_MAX_SPEED = 0.1  # [m/s] stroke rate (an approximation)
BUS_VOLTAGE = 24.0  # [V]


@dataclass
class PiperFaults:
    """What goes wrong. Safe to change while the emulator runs; joints are numbered 1-6."""

    state: pf.ArmState | None = None  # force this arm state (the arm stops moving while it is a fault)
    lost_joints: set[int] = field(default_factory=set)  # communication bits; their 0x25x/0x26x frames stop
    limit_joints: set[int] = field(default_factory=set)  # joint-limit bits
    collision_joint: int | None = None  # state COLLISION and that driver's collision bit; cleared by a reset
    driver_flags: dict[int, pf.DriverFlag] = field(default_factory=dict)  # extra status bits per joint
    gripper_flags: pf.GripperFlag = pf.GripperFlag(0)  # extra gripper status bits
    unpowered: set[int] = field(default_factory=set)  # motors (joints 1-6, 7 = the gripper) that lost enable
    temperature: dict[int, int] = field(default_factory=dict)  # [degC] a joint driver's reported temperature
    raw_state: int | None = None  # 0x2A1 D1 sent as this byte (e.g. 0x10, a state the protocol does not define)
    drop: float = 0.0  # probability that a feedback frame is lost (1.0: feedback stops)
    delay: float = 0.0  # [s] feedback frames leave this late
    garbage: float = 0.0  # probability per feedback cycle of an extra malformed frame
    stall: float = 0.0  # [s] one-shot: the controller's thread hangs this long (an emulator its host starved)


class PiperArmEmulator(PortServing):
    """One emulated Piper arm. Use as a context manager, or ``start_*`` then :meth:`stop`.

    Args:
        q0: Initial joint angles [rad] (default: all zero, J2/J3 at their limits' zero edge).
        faults: The fault table (default: none).
        tau: Time constant of the joints' first-order tracking [s].
        max_speed: Per-joint speed at 100 % [rad/s].
        feedback_period: Period of every feedback frame [s] (the arm's ~200 Hz).
        seed: Seeds the random faults.
        measure: Returns the measured (joint angles [rad], gripper stroke [m]) reported as feedback (default: the
            setpoints themselves).
    """

    def __init__(
        self,
        q0: tuple[float, ...] = (0.0,) * pp.N_JOINTS,
        faults: PiperFaults | None = None,
        tau: float = 0.05,
        max_speed: tuple[float, ...] = PIPER_MAX_SPEED,
        feedback_period: float = pf.FEEDBACK_PERIOD,
        seed: int = 0,
        measure: Callable[[], tuple[list[float], float]] | None = None,
    ) -> None:
        self.faults = faults or PiperFaults()
        self.measure = measure
        self.tau, self.max_speed, self.feedback_period = tau, max_speed, feedback_period
        self.lock = threading.Lock()  # guards the arm state below (the serving thread and inspectors)
        self.q = list(q0)  # [rad]
        self.dq = [0.0] * pp.N_JOINTS  # [rad/s]
        self.target = list(q0)  # [rad]
        self.stroke, self.stroke_target = 0.0, 0.0  # [m]
        self.enabled = [False] * (pp.N_JOINTS + 1)  # joints 1-6, then the gripper
        self.mode = pp.ModeCommand(ctrl_mode=pp.CtrlMode.STANDBY)
        self.state = pf.ArmState.NORMAL  # the arm's own state (faults may override what is reported)
        self.collision_levels = (0,) * pp.N_JOINTS
        self._rng = random.Random(seed)
        self._pending: list[tuple[float, int, can.Message]] = []  # (due [time.monotonic()], seq, msg)
        self._seq = 0
        self._port: Port | None = None
        self._thread: threading.Thread | None = None
        self._running = False
        self.interface: str | None = None
        self.channel: str | None = None
        self.frames_in = self.frames_out = self.bad_frames = self.errors = 0
        self.clock = EmulatorClock()  # its feedback schedule, and when the thread fell behind it
        self.last_error = ""

    # -- lifecycle -------------------------------------------------------------------------------
    def start_virtual(self, channel: str) -> str:
        self._start(VirtualPort(channel))
        self.interface, self.channel = "virtual", channel
        return channel

    thread_name = "piper-emulator"

    # -- the loop --------------------------------------------------------------------------------
    def _loop(self) -> None:
        port = self._port
        assert port is not None
        last = next_fb = time.monotonic()
        self.clock.due(next_fb)  # the feedback cadence is the arm's own clock
        while self._running:
            if self.faults.stall > 0:
                stall, self.faults.stall = self.faults.stall, 0.0
                time.sleep(stall)
            due = min(next_fb, self._pending[0][0]) if self._pending else next_fb
            msg = port.recv(max(due - time.monotonic(), 0.0))
            try:
                budget = 256  # after a stall, handle what queued up, then send feedback (what is left waits)
                while msg is not None:
                    self.frames_in += 1
                    self._handle(msg)
                    budget -= 1
                    msg = port.recv(0.0) if budget > 0 else None
                now = time.monotonic()
                with self.lock:
                    self._advance(min(now - last, 0.05))  # a stalled thread does not teleport the arm
                last = now
                if now >= next_fb:
                    self.clock.ran(now)  # a feedback cycle later than its tolerance is kept as a stretch behind
                    self._feedback()
                    next_fb += self.feedback_period
                    if next_fb <= now:  # fell behind (a loaded machine): skip the missed cycles, do not burst
                        next_fb = now + self.feedback_period
                    self.clock.due(next_fb)
                while self._pending and self._pending[0][0] <= time.monotonic():
                    self._emit(heapq.heappop(self._pending)[2])
            except Exception as e:  # noqa: BLE001 - a controller does not crash on a bad frame; count it
                self.errors += 1
                self.last_error = repr(e)

    def _handle(self, msg: can.Message) -> None:
        if msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id:
            return
        arb, data = msg.arbitration_id, bytes(msg.data)
        try:
            with self.lock:
                self._command(arb, data)
        except pp.PiperFrameError:
            self.bad_frames += 1

    def _command(self, arb: int, data: bytes) -> None:
        if arb == pp.MODE_ID:
            self.mode = pp.decode_mode(data)
        elif arb in pp.JOINT_TARGET_IDS:
            k = pp.JOINT_TARGET_IDS.index(arb)
            for j, x in zip((2 * k, 2 * k + 1), pp.decode_joint_pair(data), strict=True):
                lo, hi = pp.DOCUMENTED_LIMITS.joints_mdeg[j]
                if lo <= round(x * pp.MDEG_PER_RAD) <= hi:
                    self.target[j] = x
                elif not self.state.is_fault:
                    self.state = pf.ArmState.TARGET_BEYOND_LIMIT
        elif arb == pp.GRIPPER_ID:
            cmd = pp.decode_gripper(data)
            self.enabled[pp.N_JOINTS] = cmd.code in (pp.GripperCode.ENABLE, pp.GripperCode.ENABLE_CLEAR_ERROR)
            lo, hi = pp.DOCUMENTED_LIMITS.gripper_um
            if lo <= round(cmd.stroke * pp.UM_PER_M) <= hi:
                self.stroke_target = cmd.stroke
            elif not self.state.is_fault:
                self.state = pf.ArmState.TARGET_BEYOND_LIMIT
        elif arb == pp.ENABLE_ID:
            motor, on = pp.decode_enable(data)
            # 7 and 0xFF both mean the whole arm here (the SDK documents both ways, see piper.py)
            for m in range(1, pp.N_JOINTS + 2) if motor in (pp.ALL_MOTORS, pp.ALL_MOTORS_FF) else (motor,):
                self.enabled[m - 1] = on
        elif arb == pp.EMERGENCY_ID:
            kind = pp.decode_emergency(data)
            if kind is pp.Emergency.STOP:
                self.state = pf.ArmState.EMERGENCY_STOP
            elif kind is pp.Emergency.RESUME:
                self._reset()
        elif arb == pp.COLLISION_LEVEL_ID:
            self.collision_levels = pp.decode_collision_levels(data)
        elif arb == pp.PARAM_QUERY_ID and data[:1] == b"\x02":
            self._queue(pp.COLLISION_LEVEL_FEEDBACK_ID, bytes([*self.collision_levels, 0, 0]))
        elif arb not in pf.FEEDBACK_IDS:  # another arm's feedback on a shared wire is not ours to refuse
            self.bad_frames += 1

    def _reset(self) -> None:
        """0x150 resume: errors cleared, motors disabled, standby, targets where the joints are."""
        self.state = pf.ArmState.NORMAL
        self.faults.collision_joint = None
        self.enabled = [False] * (pp.N_JOINTS + 1)
        self.mode = pp.ModeCommand(ctrl_mode=pp.CtrlMode.STANDBY)
        self.target = list(self.q)
        self.dq = [0.0] * pp.N_JOINTS

    def reported_state(self) -> pf.ArmState:
        f = self.faults
        if f.state is not None:
            return f.state
        if f.collision_joint is not None:
            return pf.ArmState.COLLISION
        if f.lost_joints and not self.state.is_fault:
            return pf.ArmState.JOINT_COMMUNICATION_ERROR
        return self.state

    def _advance(self, dt: float) -> None:
        moving = (
            self.mode.ctrl_mode is pp.CtrlMode.CAN_COMMAND
            and self.mode.move_mode is pp.MoveMode.JOINT
            and not self.reported_state().is_fault
        )
        alpha = 1.0 - math.exp(-dt / self.tau) if dt > 0 else 0.0
        for m in self.faults.unpowered:
            if 1 <= m <= pp.N_JOINTS + 1:
                self.enabled[m - 1] = False  # no power: held off while listed (enable frames do nothing)
        for j in range(pp.N_JOINTS):
            if not (moving and self.enabled[j] and j + 1 not in self.faults.lost_joints):
                self.dq[j] = 0.0
                continue
            cap = self.max_speed[j] * self.mode.speed_percent / 100 * dt
            step = min(max((self.target[j] - self.q[j]) * alpha, -cap), cap)
            self.q[j] += step
            self.dq[j] = step / dt if dt > 0 else 0.0
        if self.enabled[pp.N_JOINTS] and not self.reported_state().is_fault:
            cap = GRIPPER_MAX_SPEED * dt
            self.stroke += min(max((self.stroke_target - self.stroke) * alpha, -cap), cap)

    # -- feedback --------------------------------------------------------------------------------
    def _feedback(self) -> None:
        f = self.faults
        measured = self.measure() if self.measure is not None else None  # not under self.lock: it takes the plant's
        with self.lock:
            status = pf.ArmStatus(
                ctrl_mode=self.mode.ctrl_mode,
                state=self.reported_state() if f.raw_state is None else f.raw_state,  # type: ignore[arg-type]
                move_mode=self.mode.move_mode,
                motion_state=int(any(abs(t - q) > 1e-3 for t, q in zip(self.target, self.q, strict=True))),
                limit_bits=sum(1 << (j - 1) for j in f.limit_joints),
                comm_bits=sum(1 << (j - 1) for j in f.lost_joints),
            )
            q, stroke = measured if measured is not None else (self.q, self.stroke)
            frames = [pf.encode_status(status), *pf.encode_joint_feedback(q)]
            grip_flags = pf.GripperFlag.ZEROED | (pf.GripperFlag.ENABLED if self.enabled[pp.N_JOINTS] else 0)
            grip_flags |= f.gripper_flags
            frames.append(pf.encode_gripper_feedback(pf.GripperFeedback(stroke, 0.0, grip_flags)))
            for m in range(1, pp.N_JOINTS + 1):
                if m in f.lost_joints:
                    continue
                # position_raw: our guess at the SDK's unstated unit (0.001 rad); hosts use 0x2A5-0x2A7
                frames.append(pf.encode_high_speed(pf.MotorHighSpeed(m, self.dq[m - 1], 0.0, round(q[m - 1] * 1000))))
                flags = pf.DriverFlag.ENABLED if self.enabled[m - 1] else pf.DriverFlag(0)
                flags |= f.driver_flags.get(m, pf.DriverFlag(0))
                if f.collision_joint == m:
                    flags |= pf.DriverFlag.COLLISION
                hot = f.temperature.get(m, 35)
                frames.append(pf.encode_low_speed(pf.MotorLowSpeed(m, BUS_VOLTAGE, hot, 30, flags, 0.0)))
        for arb, data in frames:
            if self._rng.random() >= f.drop:
                self._queue(arb, data)
        if f.garbage and self._rng.random() < f.garbage:
            arb = self._rng.choice(sorted(pf.FEEDBACK_IDS))
            junk = bytes(self._rng.randrange(256) for _ in range(self._rng.choice((0, 3, 7, 8))))
            self._emit(can.Message(arbitration_id=arb, data=junk, is_extended_id=False))

    def _queue(self, arb: int, data: bytes) -> None:
        msg = can.Message(arbitration_id=arb, data=data, is_extended_id=False)
        if self.faults.delay > 0:
            self._seq += 1
            heapq.heappush(self._pending, (time.monotonic() + self.faults.delay, self._seq, msg))
        else:
            self._emit(msg)

    def _emit(self, msg: can.Message) -> None:
        if self._port is not None:
            self.frames_out += 1
            with contextlib.suppress(can.CanError, OSError):
                self._port.send(msg)

    # -- inspection (tests) ----------------------------------------------------------------------
    def joint_positions(self) -> list[float]:
        with self.lock:
            return list(self.q)
