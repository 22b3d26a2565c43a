"""What a Piper arm last said, as the host sees it: every feedback frame decoded and checked for plausibility.

:class:`PiperFeedback` takes each received frame (:mod:`xr1cli.hardware.piper.feedback` decodes it) and keeps the
latest and the previous reading of each kind with its arrival time. Frames that cannot be this arm's are counted,
not believed: frames that do not decode, joint angles outside the documented range (with margin) or moving faster
than the joint can, a gripper stroke outside its travel. :func:`describe_status` words an arm status that is a
fault. The driver (:mod:`xr1cli.hardware.piper.driver`) judges faults and silence on this state.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from xr1cli.hardware.piper import feedback as pf
from xr1cli.hardware.piper import protocol as pp
from xr1cli.hardware.robot.driver import Fault

ANGLE_MARGIN = 0.2  # [rad] feedback this far past the documented limits cannot be a joint angle
JUMP_SLACK = 0.05  # [rad] feedback may move the joint's speed limit * elapsed plus this between two frames
STROKE_RANGE = (-0.005, 0.08)  # [m] gripper feedback outside this is not a stroke
EVERY_KIND = {0, 1, 2, "status", "gripper"}  # what a cycle must have heard to count as fed


@dataclass
class PiperFeedback:
    """What one arm last said, decoded and checked for plausibility (the host's view of the arm)."""

    speed_limits: tuple[float, ...]  # [rad/s] per joint
    q: np.ndarray = field(default_factory=lambda: np.full(pp.N_JOINTS, np.nan))  # [rad]
    t_pair: np.ndarray = field(default_factory=lambda: np.zeros(3))  # [s] time.monotonic() of 0x2A5-0x2A7
    stroke: float = float("nan")  # [m]
    t_gripper: float = 0.0
    gripper_flags: pf.GripperFlag = pf.GripperFlag(0)
    prev_gripper_flags: pf.GripperFlag = pf.GripperFlag(0)
    status: pf.ArmStatus | None = None
    prev_status: pf.ArmStatus | None = None
    t_status: float = 0.0
    low: dict[int, pf.MotorLowSpeed] = field(default_factory=dict)  # motor 1-6 -> the latest
    prev_low: dict[int, pf.MotorLowSpeed] = field(default_factory=dict)  # the one before
    t_low: np.ndarray = field(default_factory=lambda: np.zeros(pp.N_JOINTS))
    collision_levels: tuple[int, ...] | None = None  # the last 0x47B answer
    accept_jump: bool = True  # the first reading (and the one after a scene reset) may be anywhere
    pairs_heard: set[int] = field(default_factory=set)  # pair indices heard since a jump was allowed
    heard: set[object] = field(default_factory=set)  # pair indices, "status", "gripper" heard since the last cycle
    garbage: int = 0  # frames that cannot be this arm's
    frames: int = 0
    undefined_status: int = 0  # 0x2A1 frames in a row with a state, mode or code the protocol does not define
    undefined_what: str = ""  # what the last of them said ("unknown arm state 0x10")

    def take(self, arb: int, data: bytes, now: float) -> None:
        """Decode one received frame into this state (or count it as garbage)."""
        self.frames += 1
        if arb in pf.HIGH_SPEED_IDS:
            return  # speed and current: not used for control (the joint angles of 0x2A5-0x2A7 are)
        try:
            if arb in pf.JOINT_FEEDBACK_IDS:
                self._pair(pf.JOINT_FEEDBACK_IDS.index(arb), pp.decode_joint_pair(data), now)
            elif arb == pf.STATUS_ID:
                self._status(data, now)
            elif arb == pf.GRIPPER_FEEDBACK_ID:
                g = pf.decode_gripper_feedback(data)
                if not STROKE_RANGE[0] <= g.stroke <= STROKE_RANGE[1]:
                    raise pp.PiperFrameError(f"gripper stroke {g.stroke} m")
                self.stroke, self.t_gripper = g.stroke, now
                self.heard.add("gripper")
                self.prev_gripper_flags, self.gripper_flags = self.gripper_flags, g.flags
            elif arb in pf.LOW_SPEED_IDS:
                m = pf.decode_low_speed(arb, data)
                if m.motor in self.low:
                    self.prev_low[m.motor] = self.low[m.motor]
                self.low[m.motor], self.t_low[m.motor - 1] = m, now
                self.heard.add(arb)
            elif arb == pp.COLLISION_LEVEL_FEEDBACK_ID:
                self.collision_levels = pp.decode_collision_levels(data)
        except (pp.PiperFrameError, ValueError):
            self.garbage += 1

    def _status(self, data: bytes, now: float) -> None:
        try:
            status = pf.decode_status(data)
        except pp.PiperFrameError as e:
            if len(data) == 8:  # a status frame that says something the protocol does not define
                self.undefined_status, self.undefined_what = self.undefined_status + 1, str(e)
            raise
        self.undefined_status = 0
        self.prev_status, self.status, self.t_status = self.status, status, now
        self.heard.add("status")

    def complete_since(self, t: float) -> bool:
        """Status, joint angles and gripper arrived after ``t``, and every motor's frame at least once."""
        return self.t_status > t and bool(np.all(self.t_pair > t)) and self.t_gripper > t and self.complete()

    def _pair(self, k: int, angles: tuple[float, float], now: float) -> None:
        lo_hi = pp.DOCUMENTED_LIMITS.joints
        for j, x in zip((2 * k, 2 * k + 1), angles, strict=True):
            lo, hi = lo_hi[j]
            if not lo - ANGLE_MARGIN <= x <= hi + ANGLE_MARGIN:
                raise pp.PiperFrameError(f"J{j + 1} angle {x} rad")
            reach = self.speed_limits[j] * (now - self.t_pair[k]) + JUMP_SLACK
            if not self.accept_jump and np.isfinite(self.q[j]) and abs(x - self.q[j]) > reach:
                raise pp.PiperFrameError(f"J{j + 1} moved faster than it can")
        self.q[2 * k : 2 * k + 2] = angles
        self.t_pair[k] = now
        self.pairs_heard.add(k)
        self.heard.add(k)
        if len(self.pairs_heard) == 3:
            self.accept_jump = False

    def complete(self) -> bool:
        """Every feedback kind the driver relies on arrived at least once."""
        return (
            self.status is not None
            and bool(np.all(self.t_pair > 0))
            and self.t_gripper > 0
            and len(self.low) == pp.N_JOINTS
        )

    def enabled(self) -> bool:
        return (
            all(pf.DriverFlag.ENABLED in self.low[m].flags for m in range(1, pp.N_JOINTS + 1) if m in self.low)
            and pf.GripperFlag.ENABLED in self.gripper_flags
        )

    def disabled(self) -> bool:
        return not any(pf.DriverFlag.ENABLED in m.flags for m in self.low.values()) and (
            pf.GripperFlag.ENABLED not in self.gripper_flags
        )


def describe_status(s: pf.ArmStatus, joint_names: tuple[str, ...], low: dict[int, pf.MotorLowSpeed]) -> Fault:
    """An arm status that is a fault, as one line naming the joint where the arm says which."""
    if s.joints_lost:
        j = s.joints_lost[0]
        return Fault(f"joint {j} ('{joint_names[j - 1]}') lost to the controller (arm state {s.state.name})",
                     joint_names[j - 1])  # fmt: skip
    if s.joints_beyond_limit:
        j = s.joints_beyond_limit[0]
        return Fault(f"joint {j} ('{joint_names[j - 1]}') beyond its limit (arm state {s.state.name})",
                     joint_names[j - 1])  # fmt: skip
    hit = [m for m, f in sorted(low.items()) if pf.DriverFlag.COLLISION in f.flags]
    if s.state is pf.ArmState.COLLISION and hit:
        return Fault(f"reports COLLISION on joint {hit[0]} ('{joint_names[hit[0] - 1]}')", joint_names[hit[0] - 1])
    return Fault(f"reports {s.state.name}")
