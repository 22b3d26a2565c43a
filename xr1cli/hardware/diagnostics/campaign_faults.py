"""The faults a campaign injects, one maker per kind (each call picks the arm or motor and the details): Piper arm
states, undefined states, collision, communication and limit bits, driver and gripper bits, over-temperature, lost
enable, lost and late feedback; Damiao motor faults, undefined state nibbles, a silent motor, lost and late
replies, lost enable; and on either a host stall (the servo thread hangs). Each fault names the trip line it must
cause and how to clear it.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable
from typing import Any

from xr1cli.hardware.damiao import protocol as dm
from xr1cli.hardware.diagnostics.campaign_records import Fault
from xr1cli.hardware.piper import feedback as pf

LATE = 0.5  # [s] how late "late feedback" arrives


class FaultMakers:
    """The fault makers of a :class:`~xr1cli.hardware.diagnostics.campaign.Campaign` (a mixin: it works on the
    campaign's ``rng``, ``emulator``, ``hardware``, ``robot``, ``piper`` and ``stall``)."""

    rng: Any
    emulator: Any
    hardware: Any
    robot: Any
    piper: bool
    stall: float
    _stall_started: float

    def faults(self) -> list[Callable[[], Fault]]:
        """Makers of a random fault of each kind (each call picks the arm or motor and the details)."""
        return self._piper_faults() if self.piper else self._damiao_faults()

    def _piper_faults(self) -> list[Callable[[], Fault]]:
        rng, arms = self.rng, self.emulator.arms

        def arm_fault(kind: str, set_, expect: str, persists: bool = True):  # noqa: ANN001, ANN202
            def make() -> Fault:
                arm = rng.choice(sorted(arms))
                f = arms[arm].faults
                j = rng.randrange(1, 7)
                detail = set_(f, j, arm)
                return Fault(kind, arm, lambda: detail[0](), lambda: reset_faults(f), expect.format(arm=arm, j=j, d=detail[1]),
                             persists)  # fmt: skip

            return make

        fault_states = [s for s in pf.ArmState if s.is_fault and s is not pf.ArmState.EMERGENCY_STOP]
        driver_bits = [b for b in pf.DriverFlag if b is not pf.DriverFlag.ENABLED]
        gripper_bits = [b for b in pf.GripperFlag if b in pf.GRIPPER_FAULTS]

        def state(f, j, arm):  # noqa: ANN001, ANN202
            s = rng.choice(fault_states)
            return (lambda: setattr(f, "state", s)), s.name

        def undefined(f, j, arm):  # noqa: ANN001, ANN202
            b = rng.randrange(0x10, 0x100)
            return (lambda: setattr(f, "raw_state", b)), f"0x{b:02X}"

        def flag(bits, attr):  # noqa: ANN001, ANN202
            def set_(f, j, arm):  # noqa: ANN001, ANN202
                b = rng.choice(bits)
                if attr == "driver_flags":
                    return (lambda: f.driver_flags.update({j: b})), b.name
                return (lambda: setattr(f, "gripper_flags", b)), b.name

            return set_

        j_name = r"joint {j} \('{arm}_joint{j}'\)"
        g_name = r"gripper \('{arm}_gripper'\)"
        makers = [
            arm_fault("arm state", state, r"arm '{arm}' reports {d}$"),
            arm_fault("undefined state", undefined, r"arm '{arm}' reports an undefined status \(unknown arm state {d}\)"),
            arm_fault("collision", lambda f, j, a: ((lambda: setattr(f, "collision_joint", j)), ""),
                      r"arm '{arm}' reports COLLISION on " + j_name, persists=False),
            arm_fault("communication bit", lambda f, j, a: ((lambda: f.lost_joints.add(j)), ""),
                      r"arm '{arm}': " + j_name + " lost to the controller"),
            arm_fault("limit bit", lambda f, j, a: ((lambda: f.limit_joints.add(j)), ""),
                      r"arm '{arm}': " + j_name + " beyond its limit"),
            arm_fault("driver bit", flag(driver_bits, "driver_flags"), r"arm '{arm}': " + j_name + " driver reports {d}"),
            arm_fault("over-temperature", lambda f, j, a: ((lambda: f.temperature.update({j: 90})), ""),
                      r"arm '{arm}': " + j_name + r" is hot \(90 degC\)"),
            arm_fault("lost enable", lambda f, j, a: ((lambda: f.unpowered.add(j)), ""),
                      r"arm '{arm}': " + j_name + " is disabled"),
            arm_fault("gripper bit", flag(gripper_bits, "gripper_flags"), r"arm '{arm}': " + g_name + " reports {d}"),
            arm_fault("gripper lost enable", lambda f, j, a: ((lambda: f.unpowered.add(7)), ""),
                      r"arm '{arm}': " + g_name + " is disabled"),
            arm_fault("feedback lost", lambda f, j, a: ((lambda: setattr(f, "drop", 1.0)), ""),
                      r"arm '{arm}': no fresh feedback"),
            arm_fault("feedback late", lambda f, j, a: ((lambda: setattr(f, "delay", LATE)), ""),
                      r"arm '{arm}': no fresh feedback", persists=False),
            self._host_stall,
        ]  # fmt: skip
        return makers

    def _damiao_faults(self) -> list[Callable[[], Fault]]:
        rng, emu = self.rng, self.emulator
        motors = self.hardware.motors
        fault_states = [s for s in dm.MotorState if s.is_fault]

        def motor_fault(kind: str, set_, expect: str, persists: bool = True):  # noqa: ANN001, ANN202
            def make() -> Fault:
                m = rng.choice(motors)
                detail = set_(emu.faults, m.can_id)
                return Fault(kind, m.joint, detail[0], lambda: reset_faults(emu.faults),
                             expect.format(m=m.joint, d=detail[1]), persists)  # fmt: skip

            return make

        def error(f, cid):  # noqa: ANN001, ANN202
            s = rng.choice(fault_states)
            return (lambda: f.error.update({cid: s})), s.name

        def nibble(f, cid):  # noqa: ANN001, ANN202
            n = rng.choice([n for n in range(16) if n not in dm.MotorState._value2member_map_])
            return (lambda: f.state_nibble.update({cid: n})), f"0x{n:X}"

        return [
            motor_fault("motor fault", error, r"motor '{m}' reports {d}$"),
            motor_fault("undefined state", nibble, r"motor '{m}' reports an undefined state \(unknown motor state {d}\)"),
            motor_fault("silent motor", lambda f, cid: ((lambda: f.silent.add(cid)), ""),
                        r"no fresh feedback from motor '{m}'"),
            motor_fault("replies lost", lambda f, cid: ((lambda: f.drop.update({cid: 1.0})), ""),
                        r"no fresh feedback from motor '{m}'"),
            motor_fault("replies late", lambda f, cid: ((lambda: f.delay.update({cid: LATE})), ""),
                        r"no fresh feedback from motor '{m}'"),
            motor_fault("lost enable", lambda f, cid: ((lambda: f.unpowered.add(cid)), ""),
                        r"motor '{m}' is disabled \(power loss or reset\?\)"),
            self._host_stall,
        ]  # fmt: skip

    def _host_stall(self) -> Fault:
        """The servo thread hangs once for :attr:`stall` [s] (a starved or stuck host)."""
        d = self.robot.drivers[self.rng.randrange(len(self.robot.drivers))]
        stalled = threading.Event()
        original = d.command

        def stall(q, dq) -> None:  # noqa: ANN001
            if not stalled.is_set():
                stalled.set()
                self._stall_started = time.monotonic()
                time.sleep(self.stall)
            original(q, dq)

        def inject() -> None:
            self._stall_started = float("nan")
            d.command = stall  # type: ignore[method-assign]

        def clear() -> None:
            with contextlib.suppress(AttributeError):
                del d.command  # type: ignore[method-assign]

        expect = "command stream stopped" if self.piper else r"motor '.*' reports COMMUNICATION_LOST"
        return Fault("host stall", "host", inject, clear, expect, persists=False)


def reset_faults(faults: Any) -> None:
    """Clear every fault of an emulator's table; frames already delayed are waited out (a bus does not reorder
    frames: a late one still queued in the emulator would arrive among fresh ones)."""
    late = faults.delay if isinstance(faults.delay, float) else max(faults.delay.values(), default=0.0)
    faults.__init__()
    if late:
        time.sleep(late + 0.05)
