"""A randomised fault campaign on emulated hardware: trip, clear, re-arm, many times, with the wire watched.

Each cycle drives the robot, injects a fault of a random kind on a random arm or motor at a random moment, waits
for the trip, sometimes re-arms before clearing (it must refuse) or presses the e-stop during the re-arm (it must
abort, or trip the robot it re-armed), clears the fault, re-arms and checks that the robot acts again. Every run
does each of the two at least once. A :class:`~xr1cli.hardware.diagnostics.sniffer.Sniffer`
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

import random
import re
import threading
import time
from dataclasses import replace
from typing import Any

import numpy as np

from xr1cli.errors import XR1Error
from xr1cli.hardware.config import HardwareDescription, load_hardware
from xr1cli.hardware.damiao import protocol as dm
from xr1cli.hardware.diagnostics.campaign_faults import FaultMakers
from xr1cli.hardware.diagnostics.campaign_records import ActLoop, CampaignResult, CycleRecord, Fault, tee_stderr
from xr1cli.hardware.diagnostics.sniffer import (
    Sniffed,
    Sniffer,
    damiao_is_disable,
    damiao_violations,
    piper_is_stop,
    piper_violations,
)
from xr1cli.hardware.emulation.robots import emulate_robot
from xr1cli.hardware.piper import feedback as pf
from xr1cli.hardware.robot.backend import CanRobot
from xr1cli.robots.description import RobotDescription

TRIP_WAIT = 3.0  # [s] a fault not tripped by then is a finding
ANNOUNCED_WITHIN = 0.5  # [s] a stop on the wire must follow a trip line (or refusal, or close) by at most this
_runs = iter(range(10**9))


class Campaign(FaultMakers):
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

    # -- one run ---------------------------------------------------------------------------------------
    def run(self, cycles: int, each_kind: bool = False) -> CampaignResult:
        """``cycles`` fault cycles (``each_kind``: the fault kinds in turn instead of at random)."""
        result = CampaignResult(self.description.name, self.seed)
        hw = self.hardware
        n = next(_runs)
        keys = [p.arm for p in hw.arms] or ["damiao"]
        channels = {k: f"campaign-{n}-{k}" for k in keys}
        start = time.monotonic()
        self.emulator = emulate_robot(self.description, hw, channels, piper_controller=self.controller)
        try:
            with Sniffer(list(channels.values())) as sniffer, tee_stderr() as tee:
                self.sniffer, self.tee, self._closed_at = sniffer, tee, []
                with CanRobot(self.description, _on_channels(hw, channels), estop=self.estop) as robot:
                    self.robot = robot
                    self.home = robot._measured()  # no cameras: nothing is rendered
                    act = ActLoop(robot)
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

    def _drive(self, act: ActLoop, seconds: float) -> None:
        act.target, act.on = self._target(), True
        time.sleep(seconds)

    def _safe(self) -> bool:
        if self.piper:
            return all(
                e.state is pf.ArmState.EMERGENCY_STOP and not any(e.enabled) for e in self.emulator.arms.values()
            )
        return all(not m.driving for m in self.emulator.motors)

    def _cycle(self, fault: Fault, act: ActLoop, result: CampaignResult) -> None:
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
        return replace(hw, arms=arms)
    assert hw.bus is not None
    return replace(hw, bus=hw.bus.with_overrides(interface="virtual", channel=channels["damiao"]))
