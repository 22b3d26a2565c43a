"""A randomised fault campaign on emulated hardware: trip, clear, re-arm, many times, with the wire watched.

Each cycle drives the robot, injects a fault of a random kind on a random arm or motor at a random moment, waits
for the trip, sometimes re-arms before clearing (it must refuse) or presses the e-stop during the re-arm (it must
abort, or trip the robot it re-armed), clears the fault, re-arms and checks that the robot acts again. Every run
does each of the two at least once. A :class:`~xr1cli.hardware.sniffer.Sniffer`
on every bus and a tee on stderr check three invariants over the whole run:

- **wire**: no enable or target between a stop and the next resume (Piper), no MIT command between a disable and
  the next enable (Damiao); and no stop on the wire that no trip line, refused re-arm or close announced;
- **one line per trip**: every injected fault prints exactly one trip line (never none, never two), naming the
  arm, the motor and the cause injected; a re-arm prints no trip line;
- **every re-arm runs or refuses**: it returns and the robot then acts (joints reach the target), or it raises
  one line and the robot stays disabled with every motor off.

It also times each fault: to the trip, to the first safe-state frame on the wire, and to the motors being safe at
the emulator (every Piper arm stopped with its motors disabled; every Damiao motor not driving). Used by
``tests/hardware/test_fault_campaign.py`` (a few cycles) and ``benchmarks/fault_campaign.py`` (many).
"""

from __future__ import annotations

import contextlib
import io
import random
import re
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from xr1cli.errors import XR1Error
from xr1cli.hardware import damiao as dm
from xr1cli.hardware import piper_feedback as pf
from xr1cli.hardware.backend import CanRobot
from xr1cli.hardware.config import HardwareDescription, load_hardware
from xr1cli.hardware.emulator import emulate_robot
from xr1cli.hardware.sniffer import (
    Sniffed,
    Sniffer,
    damiao_is_disable,
    damiao_violations,
    piper_is_stop,
    piper_violations,
)
from xr1cli.robots.description import RobotDescription

LATE = 0.5  # [s] how late "late feedback" arrives
TRIP_WAIT = 3.0  # [s] a fault not tripped by then is a finding
ANNOUNCED_WITHIN = 0.5  # [s] a stop on the wire must follow a trip line (or refusal, or close) by at most this
_runs = iter(range(10**9))


@dataclass(frozen=True)
class Fault:
    """One fault to inject: on which arm / motor, how, what the trip line must name, how to clear it."""

    kind: str
    where: str  # the arm (Piper) or motor (Damiao) it is on
    inject: Callable[[], None]
    clear: Callable[[], None]
    expect: str  # a regular expression the trip reason must match
    persists: bool = True  # still there after the hardware's own fault clearing (a re-arm must refuse)


@dataclass
class CycleRecord:
    kind: str
    where: str
    tripped: bool = False
    reason: str = ""
    named: bool = False  # the trip line named what was injected
    trip_lines: int = 0
    to_trip: float = float("nan")  # [s] injection -> trip
    to_wire: float = float("nan")  # [s] injection -> first safe-state frame on the wire
    to_safe: float = float("nan")  # [s] injection -> every motor safe at the emulator
    rearms: list[str] = field(default_factory=list)  # "ran", "refused", "aborted" in order


@dataclass
class CampaignResult:
    robot: str
    seed: int
    cycles: list[CycleRecord] = field(default_factory=list)
    rearm_lines: list[str] = field(default_factory=list)  # the one line of each refused or aborted re-arm
    violations: list[str] = field(default_factory=list)  # broken invariants, one line each
    unplanned: list[str] = field(default_factory=list)  # trips no fault was injected for (a starved host)
    wire_frames: int = 0
    seconds: float = 0.0

    @property
    def trips(self) -> int:
        return sum(c.tripped for c in self.cycles)

    def count(self, outcome: str) -> int:
        return sum(c.rearms.count(outcome) for c in self.cycles)

    def summary(self) -> dict[str, Any]:
        def worst(attr: str) -> float:
            values = [getattr(c, attr) for c in self.cycles if np.isfinite(getattr(c, attr))]
            return max(values) if values else float("nan")

        return {
            "robot": self.robot,
            "seed": self.seed,
            "cycles": len(self.cycles),
            "trips": self.trips,
            "trip_lines": sum(c.trip_lines for c in self.cycles),
            "named": sum(c.named for c in self.cycles),
            "rearms_ran": self.count("ran"),
            "rearms_refused": self.count("refused"),
            "rearms_aborted": self.count("aborted"),
            "unplanned_trips": len(self.unplanned),
            "violations": len(self.violations),
            "wire_frames": self.wire_frames,
            "worst_to_trip_ms": round(worst("to_trip") * 1000, 1),
            "worst_to_wire_ms": round(worst("to_wire") * 1000, 1),
            "worst_to_safe_ms": round(worst("to_safe") * 1000, 1),
            "seconds": round(self.seconds, 1),
        }

    def by_kind(self) -> dict[str, dict[str, float | None]]:
        """Per fault kind: cycles, and the worst injection -> trip / wire / safe [ms] (None: never seen)."""
        out: dict[str, dict[str, float | None]] = {}
        for c in self.cycles:
            row = out.setdefault(c.kind, {"cycles": 0, "to_trip_ms": None, "to_wire_ms": None, "to_safe_ms": None})
            row["cycles"] += 1  # type: ignore[operator]
            for attr in ("to_trip", "to_wire", "to_safe"):
                if np.isfinite(v := getattr(c, attr)):
                    row[f"{attr}_ms"] = round(max(row[f"{attr}_ms"] or 0.0, v * 1000), 1)
        return out


class _Tee(io.TextIOBase):
    """stderr, with every line also kept (with its time.monotonic())."""

    def __init__(self, inner: Any) -> None:
        self.inner, self.lines, self._buf, self.lock = inner, [], "", threading.Lock()

    def write(self, s: str) -> int:
        with self.lock:
            self._buf += s
            while "\n" in self._buf:
                line, self._buf = self._buf.split("\n", 1)
                self.lines.append((time.monotonic(), line))
        with contextlib.suppress(Exception):
            self.inner.write(s)
        return len(s)

    def flush(self) -> None:
        with contextlib.suppress(Exception):
            self.inner.flush()

    def trip_lines(self, start: float, end: float = float("inf")) -> list[str]:
        with self.lock:
            return [ln for t, ln in self.lines if start <= t <= end and " tripped: " in ln]

    def times(self) -> list[float]:
        with self.lock:
            return [t for t, ln in self.lines if " tripped: " in ln]


@contextlib.contextmanager
def _tee_stderr() -> Iterator[_Tee]:
    tee = _Tee(sys.stderr)
    saved, sys.stderr = sys.stderr, tee
    try:
        yield tee
    finally:
        sys.stderr = saved


class _Driver:
    """Calls ``robot.act(target)`` every ``period`` [s] on a thread of its own while :attr:`on` (trips end it)."""

    def __init__(self, robot: CanRobot) -> None:
        self.robot, self.target, self.on = robot, None, False
        self._stop = False
        self._thread = threading.Thread(target=self._run, name="campaign-act", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop:
            if self.on and self.target is not None:
                with contextlib.suppress(XR1Error):
                    self.robot.act(self.target)
            time.sleep(self.robot.control_period / 2)

    def close(self) -> None:
        self._stop = True
        self._thread.join(timeout=1.0)


class Campaign:
    """A campaign on ``description`` behind its emulator (Damiao motors or Piper arms, ``hardware``'s), every
    bus sniffed. ``stall`` [s]: how long a host stall hangs the servo thread (default: past the host watchdog or
    the motors' own timeout); the ``rearm_before_clear`` and ``estop_during_rearm`` probabilities per cycle; each
    cycle drives for a time in ``drive`` [s]; after a re-arm the joints must get within ``track_tolerance`` [rad]
    of a target; ``controller``: the emulated Piper controller class (default: the first emulator's)."""

    def __init__(
        self,
        description: RobotDescription,
        hardware: HardwareDescription | None = None,
        seed: int = 0,
        stall: float | None = None,
        rearm_before_clear: float = 0.3,
        estop_during_rearm: float = 0.15,
        drive: tuple[float, float] = (0.05, 0.25),
        track_tolerance: float = 0.05,
        controller: Any = None,
    ) -> None:
        self.description = description
        self.hardware = hardware or load_hardware(description)
        self.piper = bool(self.hardware.piper_arms)
        self.rng = random.Random(seed)
        motor_timeout = max((m.can_timeout * dm.TIMEOUT_UNIT for m in self.hardware.motors), default=0.0)
        # [s] a host stall: past the host watchdog (Piper), or past the motors' own timeout (Damiao)
        self.stall = stall if stall is not None else max(0.3, 1.5 * motor_timeout + 0.05)
        self.seed = seed
        self.p_early, self.p_estop, self.drive_range = rearm_before_clear, estop_during_rearm, drive
        self.track_tolerance = track_tolerance
        self.controller = controller  # the emulated Piper controller class (None: the default one)
        self.estop = threading.Event()
        self._tried = {"early": False, "estop": False}

    # -- the faults ------------------------------------------------------------------------------------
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
                return Fault(kind, arm, lambda: detail[0](), lambda: _reset(f), expect.format(arm=arm, j=j, d=detail[1]),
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
                return Fault(kind, m.joint, detail[0], lambda: _reset(emu.faults),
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

    # -- one run ---------------------------------------------------------------------------------------
    def run(self, cycles: int, each_kind: bool = False) -> CampaignResult:
        """``cycles`` fault cycles (``each_kind``: the fault kinds in turn instead of at random)."""
        result = CampaignResult(self.description.name, self.seed)
        hw = self.hardware
        n = next(_runs)
        keys = [p.arm for p in hw.piper_arms] or ["damiao"]
        channels = {k: f"campaign-{n}-{k}" for k in keys}
        start = time.monotonic()
        self.emulator = emulate_robot(self.description, hw, channels, piper_controller=self.controller)
        try:
            with Sniffer(list(channels.values())) as sniffer, _tee_stderr() as tee:
                self.sniffer, self.tee, self._closed_at = sniffer, tee, []
                with CanRobot(self.description, _on_channels(hw, channels), estop=self.estop) as robot:
                    self.robot = robot
                    self.home = robot._measured()  # no cameras: nothing is rendered
                    act = _Driver(robot)
                    try:
                        makers = self.faults()
                        for i in range(cycles):
                            k = i % len(makers) if each_kind else self.rng.randrange(len(makers))
                            self._cycle(makers[k](), act, result)
                    finally:
                        act.close()
                    self._closed_at.append(time.monotonic())
                time.sleep(0.05)
                frames = sniffer.snapshot()
            self._check_wire(frames, result)
            for name, arm in getattr(self.emulator, "arms", {}).items():  # a controller that checks the order itself
                result.violations += [f"arm '{name}' controller: {v}" for v in getattr(arm, "after_stop", [])]
        finally:
            self.emulator.stop()
        result.seconds = time.monotonic() - start
        return result

    def _target(self) -> np.ndarray:
        space = self.robot.action_space
        step = np.array([self.rng.uniform(-0.1, 0.1) for _ in range(space.dim)])
        return np.clip(self.home + step, space.low, space.high)

    def _drive(self, act: _Driver, seconds: float) -> None:
        act.target, act.on = self._target(), True
        time.sleep(seconds)

    def _safe(self) -> bool:
        if self.piper:
            return all(
                e.state is pf.ArmState.EMERGENCY_STOP and not any(e.enabled) for e in self.emulator.arms.values()
            )
        return all(not m.driving for m in self.emulator.motors)

    def _cycle(self, fault: Fault, act: _Driver, result: CampaignResult) -> None:
        robot, rec = self.robot, CycleRecord(fault.kind, fault.where)
        if robot.state.stopped:  # an unplanned trip since the last cycle: back to running first
            self._rearm(result, None)
        self._drive(act, self.rng.uniform(*self.drive_range))
        if robot.state.stopped:
            result.unplanned.append(robot.reason)
            self._rearm(result, None)
            return
        t_inject = time.monotonic()
        fault.inject()
        deadline = t_inject + TRIP_WAIT
        while not self._safe() and time.monotonic() < deadline:
            time.sleep(0.001)
        if fault.kind == "host stall" and np.isfinite(getattr(self, "_stall_started", float("nan"))):
            t_inject = self._stall_started  # the fault is the stall, from when it began
        t_safe = time.monotonic()
        while not robot.state.stopped and time.monotonic() < deadline:
            time.sleep(0.001)
        act.on = False
        result.cycles.append(rec)
        if not robot.state.stopped:
            result.violations.append(f"{fault.kind} on {fault.where}: no trip within {TRIP_WAIT:.0f} s")
            fault.clear()
            return
        trip = robot.last_trip
        rec.tripped, rec.reason = True, robot.reason
        rec.named = re.search(fault.expect, rec.reason) is not None
        if not rec.named:
            result.unplanned.append(f"{fault.kind} on {fault.where} tripped as: {rec.reason}")
        if self._safe():
            rec.to_safe = t_safe - t_inject
        if trip is not None:
            rec.to_trip = trip.time - t_inject
        is_safe_frame = piper_is_stop if self.piper else damiao_is_disable
        wire, until = None, time.monotonic() + 0.5
        while wire is None and time.monotonic() < until:  # the servo sends the safe state in its next cycle
            wire = self.sniffer.first_after(t_inject, is_safe_frame)
            time.sleep(0.005)
        if wire is not None:
            rec.to_wire = max(wire.t - t_inject, 0.0)
        time.sleep(0.05)  # a second trip line, if any, comes now
        if fault.kind == "host stall":
            time.sleep(self.stall)  # the stalled cycle ends first
        rec.trip_lines = len(self.tee.trip_lines(t_inject - 0.001))
        if rec.trip_lines != 1:
            result.violations.append(f"{fault.kind} on {fault.where}: {rec.trip_lines} trip lines (not one)")
        # each run tries both at least once: the first fault that persists, the first re-arm after that
        if fault.persists and (self.rng.random() < self.p_early or not self._tried["early"]):
            self._tried["early"] = True
            outcome = self._rearm(result, rec, until_runs=False)  # the fault is still there: it must refuse
            if outcome not in ("refused", "aborted"):
                result.violations.append(
                    f"{fault.kind} on {fault.where}: re-armed with the fault still there ({outcome}: {self.robot.reason})"
                )
        fault.clear()
        estop = self.rng.random() < self.p_estop or (self._tried["early"] and not self._tried["estop"])
        self._tried["estop"] |= estop
        self._rearm(result, rec, estop=estop)

    def _rearm(
        self, result: CampaignResult, rec: CycleRecord | None, estop: bool = False, until_runs: bool = True
    ) -> str:
        """A re-arm (with the e-stop pressed during it when ``estop``), then, ``until_runs``, more until one runs
        (a refusal, an abort, or a trip right after it: each is retried, at most 3 more times)."""
        timer = None
        if estop:
            timer = threading.Timer(self.rng.uniform(0.0, 0.15), self.estop.set)
            timer.start()
        outcome = self._one_rearm(result, rec, estop)
        if timer is not None:
            timer.join()
            time.sleep(2 * self.robot.control_period)  # an e-stop after the re-arm trips the running robot
            self.estop.clear()
        for _ in range(3):
            if not until_runs or (outcome == "ran" and not self.robot.state.stopped):
                break
            outcome = self._one_rearm(result, rec)
        return outcome

    def _one_rearm(self, result: CampaignResult, rec: CycleRecord | None, estop: bool = False) -> str:
        robot = self.robot
        t0 = time.monotonic()
        try:
            robot.rearm()
        except XR1Error as e:
            t1 = time.monotonic()
            line = str(e)
            result.rearm_lines.append(line)
            self._closed_at.append(t1)
            outcome = "aborted" if "re-arm aborted" in line else "refused"
            if "\n" in line or not line:
                result.violations.append(f"a re-arm refused with {line.count(chr(10)) + 1} lines")
            if not robot.state.stopped:
                result.violations.append(f"a refused re-arm left the robot {robot.state}")
            deadline = time.monotonic() + 1.0
            while not self._all_off() and time.monotonic() < deadline:
                time.sleep(0.002)
            if not self._all_off():
                result.violations.append(f"a refused re-arm left a motor enabled ({line})")
        else:
            t1 = time.monotonic()
            outcome = "ran" if self._acts() else "did not act"
            if outcome != "ran" and not robot.state.stopped:
                result.violations.append(f"a re-arm returned but the robot does not follow ({self.last_miss})")
            elif outcome != "ran":
                result.unplanned.append(f"after a re-arm: {robot.reason}")
        lines = self.tee.trip_lines(t0, t1)
        if estop:  # the e-stop pressed just as the re-arm ended trips the robot it re-armed: that line is right
            lines = [ln for ln in lines if " tripped: e-stop — " not in ln]
        if lines:
            result.violations.append(f"a re-arm printed trip lines: {lines}")
        if rec is not None:
            rec.rearms.append(outcome)
        return outcome

    def _all_off(self) -> bool:
        """Every motor without torque: Piper motors disabled; Damiao motors not driving (a motor that hears
        nothing, a silent one, stops by its own CAN timeout)."""
        if self.piper:
            return all(not any(e.enabled) for e in self.emulator.arms.values())
        return all(not m.driving for m in self.emulator.motors)

    def _acts(self) -> bool:
        """After a re-arm: the robot follows a target (every joint gets within the tolerance, or within a quarter
        of where it started from, in 3 s)."""
        robot = self.robot
        target = self._target()
        joints = ~np.char.endswith(np.array(self.description.action_names), "gripper")
        deadline = time.monotonic() + 3.0
        start = np.abs(robot._measured() - target)[joints]  # a disabled arm may have sagged far from it
        enough = max(self.track_tolerance, 0.25 * float(start.max()))
        while time.monotonic() < deadline:
            try:
                robot.act(target)
            except XR1Error:
                return False
            error = np.abs(robot._measured() - target)[joints]
            if error.max() < enough:
                return True
            time.sleep(robot.control_period / 2)
        worst = int(np.argmax(error))
        self.last_miss = f"{np.array(self.description.action_names)[joints][worst]} {error[worst]:.3f} rad off"
        return False

    def _check_wire(self, frames: dict[str, list[Sniffed]], result: CampaignResult) -> None:
        announced = sorted(self.tee.times() + self._closed_at)
        for ch, fs in frames.items():
            result.wire_frames += len(fs)
            bad = piper_violations(fs) if self.piper else damiao_violations(fs)
            result.violations += [f"{ch}: {v}" for v in bad]
            is_stop = piper_is_stop if self.piper else damiao_is_disable
            stopped = False
            for f in fs:
                if is_stop(f):
                    if not stopped and not any(f.t - ANNOUNCED_WITHIN <= t <= f.t + 0.3 for t in announced):
                        result.violations.append(f"{ch}: a stop at {f.t:.3f} s that no line announced (silent)")
                    stopped = True
                elif self._resumes(f):
                    stopped = False

    def _resumes(self, f: Sniffed) -> bool:
        if self.piper:
            return f.arb == 0x150 and f.data[:1] == b"\x02"
        return len(f.data) == 8 and f.data[:7] == b"\xff" * 7 and f.data[7] == 0xFC


def campaign_hardware(description: RobotDescription, shipped: bool = False) -> HardwareDescription:
    """The robot's hardware.toml; unless ``shipped``, with the feedback timeout widened to 0.3 s and the Damiao
    motors' own timeout to 0.3 s (a loaded machine starves the emulators now and then: not a fault injected)."""
    hw = load_hardware(description)
    if shipped:
        return hw
    motors = tuple(replace(m, can_timeout=6000) for m in hw.motors)  # 6000 x 50 us = 0.3 s
    return replace(hw, feedback_timeout=max(hw.feedback_timeout, 0.3), motors=motors)


def _on_channels(hw: HardwareDescription, channels: dict[str, str]) -> HardwareDescription:
    """``hw`` with every bus on its virtual channel (a robot that opens no emulator camera)."""
    if hw.piper_arms:
        arms = tuple(replace(p, bus=p.bus.with_overrides(interface="virtual", channel=channels[p.arm]))
                     for p in hw.piper_arms)  # fmt: skip
        return replace(hw, piper_arms=arms)
    assert hw.bus is not None
    return replace(hw, bus=hw.bus.with_overrides(interface="virtual", channel=channels["damiao"]))


def _reset(faults: Any) -> None:
    """Clear every fault of an emulator's table; frames already delayed are waited out (a bus does not reorder
    frames: a late one still queued in the emulator would arrive among fresh ones)."""
    late = faults.delay if isinstance(faults.delay, float) else max(faults.delay.values(), default=0.0)
    faults.__init__()
    if late:
        time.sleep(late + 0.05)
