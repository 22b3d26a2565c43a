"""The ``piper`` arm driver: an AgileX Piper arm controller on a bus of its own (protocol: :mod:`~xr1cli.hardware.piper.protocol`).

Bring-up: wait for the arm's feedback (it sends every frame ~200 Hz, unasked); refuse a leader arm or one in
teaching mode, and any fault (an emergency stop left by an earlier session, with every motor disabled, is resumed:
that is the state xr1 leaves an arm in); set the collision levels of ``hardware.toml`` and read them back; select
CAN command mode + joint moves; send the measured position as the first target, then enable every joint and the
gripper (retried until every driver reports enabled).

Each servo cycle reads what the arm sent, then sends 0x151 (mode), 0x155-0x157 (joint targets, clamped into the
limits of ``hardware.toml``, never wider than the documented ones; non-finite never reaches here: the robot
refuses it) and 0x159 (gripper). Feedback that cannot be this arm's is ignored and counted: frames that do not
decode, joint angles outside the documented range (with margin) or moving faster than the joint can. A fault is
believed when two frames in a row report it (a single corrupted frame is not a fault; the arm repeats every 5 ms).

Safe state (``disable``): 0x150 emergency stop (the arm stops where it is), 0x471 disable every joint, 0x159
disable the gripper. The controller has no documented command timeout, so the robot runs the host watchdog
(:mod:`xr1cli.hardware.robot.watchdog`) for this driver.
"""

from __future__ import annotations

import threading
import time
from dataclasses import replace

import numpy as np

from xr1cli.errors import HardwareError, SafetyError
from xr1cli.hardware.config import BusConfig, HardwareDescription
from xr1cli.hardware.piper import feedback as pf
from xr1cli.hardware.piper import protocol as pp
from xr1cli.hardware.piper.arm_config import PiperArmConfig
from xr1cli.hardware.piper.feedback_state import EVERY_KIND, PiperFeedback, describe_status
from xr1cli.hardware.robot.driver import ArmDriver, Fault
from xr1cli.robots.description import Arm

TRIES = 3  # idempotent bring-up steps (collision levels, mode, enable) are tried this many times
STEP_TIMEOUT = 0.5  # [s] per try: the arm reports every 5 ms; a busy host reads its answer late
MAX_TEMPERATURE = 80  # [degC] driver or motor temperature that disables the robot


def _off_mode(s: pf.ArmStatus) -> bool:
    return s.ctrl_mode is not pp.CtrlMode.CAN_COMMAND or s.move_mode is not pp.MoveMode.JOINT


class PiperDriver(ArmDriver):
    """One Piper arm: its six joints and gripper (``rows`` of the action vector), on its own bus."""

    name = "piper"
    own_watchdog = False  # the controller keeps its last targets when commands stop

    def __init__(
        self, config: PiperArmConfig, bus: BusConfig, rows: np.ndarray, hardware: HardwareDescription, arm: Arm
    ) -> None:
        self.config, self.bus_config, self.rows, self.hardware = config, bus, rows, hardware
        self.joint_names = tuple(arm.joints)
        self.label = f"arm '{config.arm}' on {bus.interface}:{bus.channel}"
        self.fb = PiperFeedback(tuple(arm.velocity_limits))
        lo, hi = np.array(config.limits.joints).T
        self._low, self._high = lo, hi  # [rad] (6,) what targets are clamped into
        self._mode = pp.encode_mode(pp.ModeCommand(speed_percent=config.speed_percent))
        self._silent = 0  # cycles in a row in which some joint pair, the status or the gripper did not arrive
        self._silent_low = np.zeros(pp.N_JOINTS, dtype=int)  # per motor: cycles in a row without its 0x26x frame
        self._cycles = 0
        self._running = False  # enabled and commanded: a disabled joint is a fault
        self._tx_lock = threading.Lock()  # one frame set at a time on the wire (the servo, a re-arm, the watchdog)
        self.stopped = False  # an emergency stop was sent and no resume since: nothing that moves may follow

    # -- frames ------------------------------------------------------------------------------------
    def _send(self, frames: tuple[pp.Frame, ...] | list[pp.Frame]) -> bool:
        """Send ``frames`` in order. After an emergency stop, nothing that enables or moves the arm goes out until
        a resume did (the Piper's order; checked with the frames under one lock, whichever thread sends).

        Raises:
            SafetyError: such a frame after a stop (none of ``frames`` is sent).
        """
        assert self.transport is not None
        with self._tx_lock:
            stopped = self.stopped
            for arb, data in frames:
                if arb == pp.EMERGENCY_ID:
                    stopped = data[0] == pp.Emergency.STOP or (stopped and data[0] != pp.Emergency.RESUME)
                elif stopped and (what := pp.motion_command(arb, data)) is not None:
                    raise SafetyError(f"{self.label}: refusing to send {what} after an emergency stop without a resume")
            sent = []
            for arb, data in frames:
                sent.append(self.transport.send(arb, data))
                if arb == pp.EMERGENCY_ID:
                    self.stopped = data[0] == pp.Emergency.STOP or (self.stopped and data[0] != pp.Emergency.RESUME)
            return all(sent)

    def _read(self) -> None:
        assert self.transport is not None
        while (msg := self.transport.recv(0)) is not None:
            self.fb.take(msg.arbitration_id, bytes(msg.data), time.monotonic())

    def _await(self, done, timeout: float) -> bool:  # noqa: ANN001 - () -> bool
        assert self.transport is not None
        deadline = time.monotonic() + timeout
        while not done():
            self.stop_requested()  # a re-arm stops here when the e-stop or a trip says so
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            msg = self.transport.recv(min(left, 0.01))
            if msg is not None:
                self.fb.take(msg.arbitration_id, bytes(msg.data), time.monotonic())
        return True

    def _fail(self, what: str) -> HardwareError:
        health = self.transport.health if self.transport is not None else None
        last = f"; last bus error: {health.last_error}" if health is not None and health.last_error else ""
        return HardwareError(f"{self.label}: {what}{last}")

    # -- bring-up ----------------------------------------------------------------------------------
    def bring_up(self) -> None:
        self._running = False
        self.fb.accept_jump = True
        assert self.transport is not None
        self.transport.drain()  # a backlog (cameras opened first, a re-arm) would delay, or overflow, what we await
        start = time.monotonic()  # judged on feedback sent from here on (what came before may be the old state)
        if not self._await(lambda: self.fb.complete_since(start) or self.fb.undefined_status >= 2, 2 * STEP_TIMEOUT):
            raise self._fail(
                f"sends no feedback (status, joint angles, gripper and motor frames) within {2000 * STEP_TIMEOUT:.0f} ms"
            )
        if self.fb.undefined_status >= 2:
            raise self._fail(f"reports an undefined status ({self.fb.undefined_what}); fix it, then clear it")
        status = self.fb.status
        assert status is not None
        if status.ctrl_mode in (pp.CtrlMode.TEACHING, pp.CtrlMode.LINKAGE_TEACHING_INPUT):
            raise self._fail(f"is in {status.ctrl_mode.name} mode (a leader arm, or teaching): not commandable")
        if status.state is pf.ArmState.EMERGENCY_STOP and self.fb.disabled():
            self._resume()  # xr1's own safe state, every motor already off: resuming moves nothing
            status = self.fb.status
            assert status is not None
        if status.is_fault:
            raise self._fail(describe_status(status, self.joint_names, self.fb.low).reason + "; fix it, then clear it")
        q = self.fb.q
        outside = [j for j in range(pp.N_JOINTS) if not self._low[j] - 0.01 <= q[j] <= self._high[j] + 0.01]
        if outside:
            j = outside[0]
            raise self._fail(
                f"joint '{self.joint_names[j]}' is at {q[j]:+.3f} rad, outside its limits "
                f"[{self._low[j]:+.3f}, {self._high[j]:+.3f}] of {self.hardware.path.name}: move it inside by hand"
            )
        levels = tuple(self.config.collision_levels)
        self._step(
            "set its collision levels",
            lambda: self._send([pp.encode_collision_levels(levels), pp.encode_collision_query()]),
            lambda: self.fb.collision_levels == levels,
        )
        self._step(
            "enter CAN command mode with joint moves",
            lambda: self._send([self._mode]),
            lambda: self._fresh_status(pp.CtrlMode.CAN_COMMAND, pp.MoveMode.JOINT),
        )
        hold = self.measured()
        self._step(
            "enable every joint and the gripper",
            lambda: self._send([*self._frames(hold), pp.encode_enable(pp.ALL_MOTORS, True)]),
            self.fb.enabled,
            self._not_enabled,
        )
        self._running = True
        self._silent = 0

    def _fresh_status(self, ctrl: pp.CtrlMode, move: pp.MoveMode) -> bool:
        s = self.fb.status
        return s is not None and s.ctrl_mode is ctrl and s.move_mode is move

    def _step(self, what: str, send, done, why=None) -> None:  # noqa: ANN001 - () -> bool each; () -> str
        assert self.transport is not None
        for _ in range(TRIES):
            self.stop_requested()
            self._read()  # what came so far (the arm repeats everything but the answer awaited: none is lost)
            send()
            if self._await(done, STEP_TIMEOUT):
                return
        cause = f": {why()}" if why is not None else ""
        raise self._fail(f"did not {what} ({TRIES} tries, {STEP_TIMEOUT * 1000:.0f} ms each){cause}")

    def _not_enabled(self) -> str:
        """Which motors the last feedback shows disabled (after an enable that did not take)."""
        off = [f"joint {m} ('{self.joint_names[m - 1]}')" for m in range(1, pp.N_JOINTS + 1)
               if m not in self.fb.low or pf.DriverFlag.ENABLED not in self.fb.low[m].flags]  # fmt: skip
        if pf.GripperFlag.ENABLED not in self.fb.gripper_flags:
            off.append(f"the gripper ('{self.config.arm}_gripper')")
        return f"{', '.join(off)} still disabled" if off else "every motor reports enabled now"

    def _resume(self) -> None:
        """0x150 resume (the SDK: "the arm loses power, errors cleared"), only with every motor seen disabled on
        fresh feedback; done when fresh status no longer says EMERGENCY_STOP."""
        sent = [time.monotonic()]

        def send() -> bool:
            sent[0] = time.monotonic()
            return self._send([pp.encode_emergency(pp.Emergency.RESUME)])

        def done() -> bool:
            s = self.fb.status
            fresh = self.fb.t_status > sent[0] and s is not None and s.state is not pf.ArmState.EMERGENCY_STOP
            return fresh or self.fb.undefined_status >= 2

        self._step("leave its emergency stop", send, done, self._status_now)
        if self.fb.undefined_status >= 2:
            raise self._fail(f"reports an undefined status ({self.fb.undefined_what}); fix it, then clear it")

    def _status_now(self) -> str:
        if self.fb.undefined_status:
            return f"it reports an undefined status ({self.fb.undefined_what})"
        s = self.fb.status
        return f"its status says {s.state.name}" if s is not None else "no status"

    def _await_disabled(self) -> None:
        """Fresh motor and gripper feedback shows every motor disabled (the safe frames are sent again if not)."""
        t_last = time.monotonic()
        for _ in range(TRIES):
            t_last = time.monotonic()
            if self._await(lambda t=t_last: self._fresh_since(t) and self.fb.disabled(), STEP_TIMEOUT):
                return
            self._send(self._safe_frames())
        joints = [f"joint {m} ('{self.joint_names[m - 1]}')" for m in range(1, pp.N_JOINTS + 1)]
        if silent := [j for j, t in zip(joints, self.fb.t_low, strict=True) if t <= t_last]:
            raise self._fail(f"no fresh motor feedback from {', '.join(silent)} after its emergency stop: not resumed")
        enabled = [joints[m - 1] for m, f in sorted(self.fb.low.items()) if pf.DriverFlag.ENABLED in f.flags]
        if pf.GripperFlag.ENABLED in self.fb.gripper_flags:
            enabled.append(f"the gripper ('{self.config.arm}_gripper')")
        raise self._fail(f"{', '.join(enabled) or 'the gripper'} still enabled after its emergency stop: not resumed "
                         "(it would drop)")  # fmt: skip

    def _fresh_since(self, t: float) -> bool:
        return bool(np.all(self.fb.t_low > t)) and self.fb.t_gripper > t

    def clear_faults(self) -> None:
        assert self.transport is not None
        self.transport.reset_health()
        self._read()
        if self.stopped or (self.fb.status is not None and self.fb.status.state is pf.ArmState.EMERGENCY_STOP):
            self._await_disabled()
            self._resume()
        self.fb.prev_status = None
        self.fb.undefined_status = 0

    def confirm_running(self, since: float) -> None:
        if not self._await(lambda: self._not_running(since) is None, STEP_TIMEOUT):
            raise self._fail(self._not_running(since) or "did not confirm it runs")

    def _not_running(self, since: float) -> str | None:
        """Why feedback newer than ``since`` does not show the arm normal, in CAN command mode, every joint and the
        gripper enabled (None: it does)."""
        fb, names, grip = self.fb, self.joint_names, f"{self.config.arm}_gripper"
        if fb.undefined_status:
            return f"reports an undefined status ({fb.undefined_what})"
        if fb.status is None or fb.t_status <= since:
            return "sends no fresh status"
        if fb.status.is_fault:
            return describe_status(fb.status, names, fb.low).reason
        if fb.status.ctrl_mode is not pp.CtrlMode.CAN_COMMAND:
            return f"is in {fb.status.ctrl_mode.name} mode, not CAN command mode"
        for m in range(1, pp.N_JOINTS + 1):
            low, joint = fb.low.get(m), f"joint {m} ('{names[m - 1]}')"
            if low is None or fb.t_low[m - 1] <= since:
                return f"no fresh motor feedback from {joint}"
            if low.faults:
                return f"{joint} driver reports {low.faults.name}"
            if pf.DriverFlag.ENABLED not in low.flags:
                return f"{joint} did not enable"
            if (hot := max(low.driver_temperature, low.motor_temperature)) >= MAX_TEMPERATURE:
                return f"{joint} is hot ({hot} degC)"
        if fb.t_gripper <= since:
            return f"no fresh feedback from the gripper ('{grip}')"
        if bad := fb.gripper_flags & pf.GRIPPER_FAULTS:
            return f"gripper ('{grip}') reports {bad.name}"
        if pf.GripperFlag.ENABLED not in fb.gripper_flags:
            return f"gripper ('{grip}') did not enable"
        return None

    # -- cycles ------------------------------------------------------------------------------------
    def _frames(self, q: np.ndarray) -> list[pp.Frame]:
        """The command frames for targets ``q`` (7,): joints [rad] clamped into the limits, gripper normalized."""
        joints = np.clip(q[: pp.N_JOINTS], self._low, self._high)
        lo, hi = self.config.limits.gripper
        stroke = float(np.clip(self.config.stroke(float(q[pp.N_JOINTS])), lo, hi))
        return [
            self._mode,
            *pp.encode_joint_targets(joints.tolist(), self.config.limits),
            pp.encode_gripper(pp.GripperCommand(stroke, self.config.gripper_effort), self.config.limits),
        ]

    def command(self, q: np.ndarray, dq: np.ndarray) -> None:
        self._read()
        frames = self._frames(q)  # PiperRangeError (a SafetyError): nothing is sent
        self._send(frames)
        self._after_cycle()

    def refresh(self) -> None:
        self.accept_jump()
        self._read()
        self._cycles += 1  # no silence counted: the scene is being reset under the arms (feedback may pause)
        self._silent, self._silent_low[:] = 0, 0
        self.fb.heard = set()

    def _after_cycle(self) -> None:
        self._cycles += 1
        self._silent = 0 if self.fb.heard >= EVERY_KIND else self._silent + 1
        for m, arb in enumerate(pf.LOW_SPEED_IDS):
            self._silent_low[m] = 0 if arb in self.fb.heard else self._silent_low[m] + 1
        self.fb.heard = set()

    def measured(self) -> np.ndarray:
        if not np.all(np.isfinite(self.fb.q)) or not np.isfinite(self.fb.stroke):
            raise self._fail("no joint or gripper feedback yet")
        return np.append(self.fb.q, self.config.from_stroke(self.fb.stroke))

    def check(self, now: float, silent_cycles: int) -> Fault | None:
        fault = self._check(now, silent_cycles)
        if fault is not None and fault.joint is None:  # the arm's own state, its silence: the line names the arm
            fault = replace(fault, arm=self.config.arm)
        return fault

    def _check(self, now: float, silent_cycles: int) -> Fault | None:
        fb, arm, names = self.fb, f"arm '{self.config.arm}'", self.joint_names
        grip = f"{self.config.arm}_gripper"
        timeout = self.hardware.feedback_timeout
        if fb.undefined_status >= 2:  # two in a row, as for a fault: one corrupted frame is not the arm's word
            return Fault(f"{arm} reports an undefined status ({fb.undefined_what})")
        oldest = self.oldest_feedback()
        if self._silent >= silent_cycles and now - oldest > timeout:
            return Fault(
                f"{arm}: no fresh feedback (joint angles, gripper, status) for {(now - oldest) * 1000:.0f} ms "
                f"({self._silent} cycles)",
                silent_since=oldest,
            )
        if fb.status is not None and fb.status.is_fault and fb.prev_status is not None and fb.prev_status.is_fault:
            f = describe_status(fb.status, names, fb.low)
            return Fault(f"{arm} {f.reason}" if f.reason.startswith("reports") else f"{arm}: {f.reason}", f.joint)
        off = self._running and fb.status is not None and fb.prev_status is not None
        if off and _off_mode(fb.status) and _off_mode(fb.prev_status):  # type: ignore[arg-type]
            # every cycle sends CAN command mode + joint moves: two reports of something else are another master
            # (the teach button, another host): the arm no longer follows these targets
            return Fault(
                f"{arm} reports {fb.status.ctrl_mode.name} mode, move {fb.status.move_mode.name}: not following "  # type: ignore[union-attr]
                "xr1's commands (CAN command mode, joint moves)"
            )
        for m in range(1, pp.N_JOINTS + 1):
            cur, prev = fb.low.get(m), fb.prev_low.get(m)
            if cur is None or prev is None:
                continue
            joint = names[m - 1]
            if (bad := cur.faults & prev.faults) != pf.DriverFlag(0):
                return Fault(f"{arm}: joint {m} ('{joint}') driver reports {bad.name}", joint)
            if self._running and pf.DriverFlag.ENABLED not in cur.flags | prev.flags:
                return Fault(f"{arm}: joint {m} ('{joint}') is disabled (power loss or reset?)", joint)
            hot = min(max(cur.driver_temperature, cur.motor_temperature), max(prev.driver_temperature,
                                                                              prev.motor_temperature))  # fmt: skip
            if hot >= MAX_TEMPERATURE:
                return Fault(f"{arm}: joint {m} ('{joint}') is hot ({hot} degC)", joint)
            if self._silent_low[m - 1] >= 2 * silent_cycles and now - float(fb.t_low[m - 1]) > 2 * timeout:
                return Fault(f"{arm}: no motor feedback from joint {m} ('{joint}')", joint,
                             silent_since=float(fb.t_low[m - 1]))  # fmt: skip
        if bad := fb.gripper_flags & fb.prev_gripper_flags & pf.GRIPPER_FAULTS:
            return Fault(f"{arm}: gripper ('{grip}') reports {bad.name}", grip)
        if self._running and pf.GripperFlag.ENABLED not in fb.gripper_flags | fb.prev_gripper_flags:
            return Fault(f"{arm}: gripper ('{grip}') is disabled (power loss or reset?)", grip)
        return None

    def oldest_feedback(self) -> float:
        return min(float(self.fb.t_pair.min()), self.fb.t_gripper, self.fb.t_status)

    def answered_after(self, t: float) -> bool:
        return bool(np.all(self.fb.t_pair > t)) and self.fb.t_gripper > t

    def accept_jump(self) -> None:
        self.fb.accept_jump = True
        self.fb.pairs_heard = set()
        self.fb.heard = set()

    def _safe_frames(self) -> list[pp.Frame]:
        lo, hi = self.config.limits.gripper
        stroke = float(np.clip(self.fb.stroke, lo, hi)) if np.isfinite(self.fb.stroke) else lo
        return [
            pp.encode_emergency(pp.Emergency.STOP),
            pp.encode_enable(pp.ALL_MOTORS, False),
            pp.encode_gripper(pp.GripperCommand(stroke, 0.0, pp.GripperCode.DISABLE), self.config.limits),
        ]

    def disable(self, timeout: float) -> bool:
        if self.transport is None:
            return True
        self._running = False
        sent = time.monotonic()
        self._send(self._safe_frames())
        if timeout <= 0:
            return False
        return self._await(lambda: bool(np.all(self.fb.t_low > sent)) and self.fb.disabled(), timeout)

    def emergency_disable(self) -> None:
        if self.transport is not None:
            self._running = False
            self._send(self._safe_frames())

    @property
    def cycles(self) -> int:
        return self._cycles
