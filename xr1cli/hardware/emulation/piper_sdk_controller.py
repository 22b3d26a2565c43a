"""A second emulated Piper controller, with a deliberately different state machine, read from the SDK's documents.

:class:`~xr1cli.hardware.emulation.piper_controller.PiperArmEmulator` is the Piper as xr1 first read it; a host tested
only against it is tested against its own reading. :class:`StrictPiperController` reads the same documents
(piper-sdk 0.6.2's interface and message classes) the other way where they leave room, and is strict where
they are:

- power-on in standby, every motor disabled; **a target or an enable that arrives in standby is dropped** (the
  first emulator keeps targets from standby, so a host could rely on that unknowingly);
- joints move only in CAN command mode with joint moves, each only once its motor is enabled;
- **the gripper is enabled separately**: 0x471 with D0 7 or 0xFF enables the six joints only; the gripper
  enables with a 0x159 enable code, and 0x471 D0 7 disables it with the joints (a safe reading of "7 = all");
- **after a 0x150 stop only a 0x150 resume, a 0x471 disable or a 0x159 disable is obeyed**; anything else that
  would enable or move is dropped and counted in :attr:`after_stop` (a host that sends it breaks the protocol's
  order: the campaign requires 0), as is a resume while a motor is still enabled (it would drop the arm);
- the resume clears errors and returns to standby with every motor disabled;
- the low-speed motor frames (0x261-0x266) come at half the rate of the others (the SDK polls them apart).

The fault table, feedback encoding and serving loop are the first emulator's (:class:`PiperFaults` injects the
same faults), so one campaign runs against both.
"""

from __future__ import annotations

from xr1cli.hardware.emulation.piper_controller import PiperArmEmulator
from xr1cli.hardware.piper import feedback as pf
from xr1cli.hardware.piper import protocol as pp


class StrictPiperController(PiperArmEmulator):
    """An emulated Piper controller with the state machine of the module docstring (same arguments)."""

    def __init__(self, *args, **kwargs) -> None:  # noqa: ANN002, ANN003 - PiperArmEmulator's
        super().__init__(*args, **kwargs)
        self.stopped = False  # a 0x150 stop came and no resume since
        self.after_stop: list[str] = []  # what a host sent after a stop, before a resume, that this refused
        self._odd = False

    def _command(self, arb: int, data: bytes) -> None:
        if self.stopped:
            self._while_stopped(arb, data)
            return
        standby = self.mode.ctrl_mode is pp.CtrlMode.STANDBY
        if arb == pp.ENABLE_ID:
            motor, on = pp.decode_enable(data)
            if on and standby:
                return  # nothing enables in standby
            joints = range(1, pp.N_JOINTS + 1) if motor in (pp.ALL_MOTORS, pp.ALL_MOTORS_FF) else (motor,)
            for m in joints:
                if 1 <= m <= pp.N_JOINTS:
                    self.enabled[m - 1] = on
            if not on and motor in (pp.ALL_MOTORS, pp.ALL_MOTORS_FF):
                self.enabled[pp.N_JOINTS] = False
        elif arb in pp.JOINT_TARGET_IDS and standby:
            return  # a target in standby is dropped, not kept for later
        elif arb == pp.GRIPPER_ID and standby:
            cmd = pp.decode_gripper(data)
            if cmd.code in (pp.GripperCode.DISABLE, pp.GripperCode.DISABLE_CLEAR_ERROR):
                self.enabled[pp.N_JOINTS] = False
        elif arb == pp.EMERGENCY_ID and pp.decode_emergency(data) is pp.Emergency.STOP:
            self.stopped, self.state = True, pf.ArmState.EMERGENCY_STOP
        else:
            super()._command(arb, data)

    def _while_stopped(self, arb: int, data: bytes) -> None:
        if arb == pp.EMERGENCY_ID:
            kind = pp.decode_emergency(data)
            if kind is pp.Emergency.RESUME:
                if any(self.enabled):
                    self.after_stop.append("resume with a motor still enabled")
                self.stopped = False
                self._reset()
            return
        if arb == pp.ENABLE_ID:
            motor, on = pp.decode_enable(data)
            if not on:
                for m in range(1, pp.N_JOINTS + 2) if motor in (pp.ALL_MOTORS, pp.ALL_MOTORS_FF) else (motor,):
                    self.enabled[m - 1] = False
                return
        if arb == pp.GRIPPER_ID and pp.decode_gripper(data).code in (pp.GripperCode.DISABLE,
                                                                      pp.GripperCode.DISABLE_CLEAR_ERROR):  # fmt: skip
            self.enabled[pp.N_JOINTS] = False
            return
        if (what := pp.motion_command(arb, data)) is not None:
            self.after_stop.append(f"{what} (0x{arb:03X}) after a stop")
            return
        if arb == pp.COLLISION_LEVEL_ID or arb == pp.PARAM_QUERY_ID:
            super()._command(arb, data)

    def _feedback(self) -> None:
        self._odd = not self._odd
        super()._feedback()

    def _queue(self, arb: int, data: bytes) -> None:
        if self._odd and arb in pf.LOW_SPEED_IDS:
            return  # the low-speed frames at half rate
        super()._queue(arb, data)
