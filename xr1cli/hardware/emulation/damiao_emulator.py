"""Simulated hardware: emulated Damiao motors whose joints are a MuJoCo simulation of the embodiment.

One thread serves a port (the in-process python-can ``virtual`` bus, or an emulated SLCAN adapter on a loopback
TCP port), answers every command with feedback, keeps the motors' watchdogs and steps the physics in real time.
A :class:`Faults` table, changeable while running, injects what real buses do to a host: lost, late, garbage and
misaddressed replies, motor faults, a motor that stops answering, a motor that loses power (disabled), a state
nibble the protocol does not define, error frames, bus-off, an emulator that stops reading (full queues: the host's
sends fail), an emulator whose thread stalls (as a busy host process starves it: its :attr:`Emulator.clock` records it).
"""

from __future__ import annotations

import heapq
import random
import threading
import time
from dataclasses import dataclass, field, replace

import can

from xr1cli.hardware.bus.ports import Port, PortServing, VirtualPort
from xr1cli.hardware.bus.transport import CAN_ERR_BUSOFF
from xr1cli.hardware.config import HardwareDescription, load_hardware
from xr1cli.hardware.damiao import protocol as dm
from xr1cli.hardware.emulation.clock import EmulatorClock
from xr1cli.hardware.emulation.damiao_motor import EmulatedMotor
from xr1cli.hardware.emulation.plant import MujocoPlant
from xr1cli.robots.description import RobotDescription


@dataclass
class Faults:
    """What goes wrong, by motor CAN id. Safe to change while the emulator runs."""

    drop: dict[int, float] = field(default_factory=dict)  # probability that a reply is lost (1.0 = all)
    delay: dict[int, float] = field(default_factory=dict)  # [s] replies leave this late (stale at the host)
    silent: set[int] = field(default_factory=set)  # dead motors: ignore everything, answer nothing
    wrong_id: set[int] = field(default_factory=set)  # replies carry another motor's id nibble
    error: dict[int, dm.MotorState] = field(default_factory=dict)  # the motor enters this fault and stops driving
    unpowered: set[int] = field(default_factory=set)  # motors that lost power: disabled, enable frames do nothing
    state_nibble: dict[int, int] = field(default_factory=dict)  # feedback's state nibble sent as this (0x2: undefined)
    garbage: float = 0.0  # probability per handled frame of an extra random frame on a random id
    error_frames: int = 0  # one-shot: emit this many error frames (virtual bus only)
    bus_off: bool = False  # one-shot: emit a bus-off error frame (virtual bus only)
    stop_reading: bool = False  # stop reading the bus: the host's queue to us fills and its sends time out
    stall: float = 0.0  # [s] one-shot: the emulator's thread hangs this long (an emulator its host starved)
    # (can_id, kind) -> how many of the next answers of that kind to lose; kinds: "read", "write", "refresh",
    # "enable", "disable", "clear", "zero", "command" (a loaded bus at bring-up)
    drop_first: dict[tuple[int, str], int] = field(default_factory=dict)

    def lose_first(self, can_id: int, kind: str) -> bool:
        """Count one answer of ``kind`` down; True while it is still one to lose."""
        left = self.drop_first.get((can_id, kind), 0)
        if left > 0:
            self.drop_first[(can_id, kind)] = left - 1
        return left > 0


MAX_STEPS_PER_TURN = 4  # physics steps between two looks at the bus: replies never wait behind a long catch-up


class Emulator(PortServing):
    """Emulated motors + physics. Use as a context manager, or ``start_*`` then :meth:`stop`.

    Args:
        description: The embodiment.
        hardware: Its motor map (default: its ``hardware.toml``).
        plant: The physics (default: the robot's MJCF alone). Build one on a task scene to emulate that scene.
        faults: The fault table (default: none).
        seed: Seeds the random faults (drop probability, garbage).
    """

    def __init__(
        self,
        description: RobotDescription,
        hardware: HardwareDescription | None = None,
        plant: MujocoPlant | None = None,
        faults: Faults | None = None,
        seed: int = 0,
    ) -> None:
        self.description = description
        self.hardware = hardware or load_hardware(description)
        self.plant = plant or MujocoPlant(description, self.hardware)
        self.faults = faults or Faults()
        self.motors = [EmulatedMotor(m) for m in self.hardware.motors]
        self._by_id = {m.config.can_id: (i, m) for i, m in enumerate(self.motors)}
        self._rng = random.Random(seed)
        self._pending: list[tuple[float, int, can.Message]] = []  # (due [time.monotonic()], seq, msg) heap
        self._seq = 0
        self._port: Port | None = None
        self._thread: threading.Thread | None = None
        self._running = False
        self.channel: str | None = None  # the virtual channel or socket:// URL served, once started
        self.interface: str | None = None
        self.errors = 0  # exceptions survived by the serving loop (see last_error)
        self.last_error = ""
        self.frames_in = 0
        self.frames_out = 0
        self._t0 = time.monotonic()
        self.clock = EmulatorClock()  # its schedule, and when its thread fell behind it (a busy host process)

    # -- lifecycle -------------------------------------------------------------------------------
    def start_virtual(self, channel: str | None = None, rx_queue_size: int = 1024) -> str:
        """Serve the in-process virtual bus ``channel`` (default: hardware.toml's). Returns the channel."""
        channel = channel or self.hardware.bus.channel
        self._start(VirtualPort(channel, rx_queue_size))
        self.interface, self.channel = "virtual", channel
        return channel

    thread_name = "motor-emulator"

    def _on_start(self) -> None:
        self._t0 = time.monotonic() - self.plant.time

    def now(self) -> float:
        return time.monotonic() - self._t0

    # -- the loop --------------------------------------------------------------------------------
    def _loop(self) -> None:
        port = self._port
        assert port is not None
        dt = self.plant.timestep
        while self._running:
            now = self.now()
            wall = time.monotonic()
            wait = min(self.plant.time + dt - now, (self._pending[0][0] - wall) if self._pending else dt)
            self.clock.due(wall + max(wait, 0.0))  # its next physics step (or late reply) is its clock
            if self.faults.stall > 0:
                stall, self.faults.stall = self.faults.stall, 0.0
                time.sleep(stall)
            if self.faults.stop_reading:
                time.sleep(max(wait, 0.0005))
                msg = None
            else:
                msg = port.recv(max(min(wait, dt), 0.0))
            self.clock.ran()
            now = self.now()
            try:
                budget = 256  # after a stall, handle everything queued before the watchdogs look (as on a wire)
                while msg is not None and budget > 0:
                    self.frames_in += 1
                    self._handle(msg)
                    budget -= 1
                    msg = port.recv(0.0) if not self.faults.stop_reading else None
                while self._pending and self._pending[0][0] <= time.monotonic():
                    self._emit(heapq.heappop(self._pending)[2])
                self._one_shots()
                self._physics(now)
            except Exception as e:  # noqa: BLE001 - a motor does not crash on a bad frame; keep serving, count it
                self.errors += 1
                self.last_error = repr(e)

    def _physics(self, now: float) -> None:
        dt = self.plant.timestep
        if now - self.plant.time > 0.05:  # far behind (a loaded machine): skip ahead instead of racing
            self._t0 = time.monotonic() - self.plant.time - dt
            now = self.plant.time + dt
        with self.plant.lock:
            wall = time.monotonic()  # watchdogs run on wall time: the physics clock skips and rewinds
            for motor in self.motors:
                motor.watchdog(wall)
            steps = 0
            while self.plant.time + dt <= now and steps < MAX_STEPS_PER_TURN:
                steps += 1
                for i, motor in enumerate(self.motors):
                    if motor.config.can_id in self.faults.unpowered:
                        motor.enabled, motor.command = False, None
                    if motor.config.can_id in self.faults.error and motor.fault is None:
                        motor.fault, motor.command = self.faults.error[motor.config.can_id], None
                    self.plant.set_law(i, *motor.law())
                self.plant.step()

    def _one_shots(self) -> None:
        f = self.faults
        while f.error_frames > 0:
            f.error_frames -= 1
            self._emit(can.Message(arbitration_id=0x04, is_error_frame=True, data=bytes(8)))  # controller problem
        if f.bus_off:
            f.bus_off = False
            self._emit(can.Message(arbitration_id=CAN_ERR_BUSOFF, is_error_frame=True, data=bytes(8)))

    def _handle(self, msg: can.Message) -> None:
        if msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id:
            return
        data = bytes(msg.data)
        if msg.arbitration_id == dm.PARAM_ID:
            parsed = dm.parse_param_frame(data)
            if parsed is None or parsed[0] not in self._by_id:
                return
            can_id, op, register, raw = parsed
            i, motor = self._by_id[can_id]
            if can_id in self.faults.silent:
                return
            if op is dm.ParamOp.REFRESH:
                if not self.faults.lose_first(can_id, "refresh"):
                    self._reply(i, motor)
            elif (payload := motor.on_param(op, register, raw)) is not None and not self.faults.lose_first(
                can_id, op.name.lower()
            ):
                self._queue(motor, payload)
            return
        if msg.arbitration_id not in self._by_id:
            return
        i, motor = self._by_id[msg.arbitration_id]
        if msg.arbitration_id in self.faults.silent:
            return
        with self.plant.lock:
            raw_q = self.plant.motor_state(i)[0]
            answers = motor.on_command(data, time.monotonic(), raw_q)
        special = dm.parse_special(data)
        kind = (
            "command"
            if special is None
            else {"set_zero": "zero", "clear_fault": "clear"}.get(special.name.lower(), special.name.lower())
        )
        if answers and not self.faults.lose_first(msg.arbitration_id, kind):
            self._reply(i, motor)
        if self.faults.garbage and self._rng.random() < self.faults.garbage:
            junk = bytes(self._rng.randrange(256) for _ in range(self._rng.randrange(9)))
            self._emit(
                can.Message(
                    arbitration_id=self._rng.choice([self._rng.randrange(0x7FF), motor.config.master_id]), data=junk
                )
            )

    def _reply(self, i: int, motor: EmulatedMotor) -> None:
        with self.plant.lock:
            q, dq, tau = self.plant.motor_state(i)
        can_id = motor.config.can_id
        nibble = (can_id + 1) & 0xF if can_id in self.faults.wrong_id else None
        if can_id in self.faults.unpowered:
            motor.enabled, motor.command = False, None
        payload = motor.feedback(q, dq, tau, motor_id=nibble)
        if (state := self.faults.state_nibble.get(can_id)) is not None:
            payload = bytes([(state & 0xF) << 4 | payload[0] & 0xF]) + payload[1:]
        self._queue(motor, payload)

    def _queue(self, motor: EmulatedMotor, payload: bytes) -> None:
        can_id = motor.config.can_id
        if self._rng.random() < self.faults.drop.get(can_id, 0.0):
            return
        msg = can.Message(arbitration_id=motor.config.master_id, data=payload, is_extended_id=False)
        delay = self.faults.delay.get(can_id, 0.0)
        if delay > 0:
            self._seq += 1
            heapq.heappush(self._pending, (time.monotonic() + delay, self._seq, msg))
        else:
            self._emit(msg)

    def _emit(self, msg: can.Message) -> None:
        if self._port is not None:
            self.frames_out += 1
            self._port.send(msg)

    def fell_behind(self, since: float, arm: str | None = None) -> float:
        """[s] how far its thread fell behind its own clock since ``since`` (time.monotonic()); one thread serves
        every motor, so ``arm`` does not matter."""
        return self.clock.behind(since)

    def endpoints(self) -> dict[str, tuple[str, str]]:
        """The bus it serves, by driver bus key (``damiao``): (interface, channel); empty before it starts."""
        return {"damiao": (self.interface, self.channel)} if self.interface and self.channel else {}

    # -- inspection (tests, CLI) -----------------------------------------------------------------
    def motor(self, joint: str) -> EmulatedMotor:
        for m in self.motors:
            if m.config.joint == joint:
                return m
        raise KeyError(joint)

    def latch_positions(self) -> None:
        """After the scene teleported (an emulated reset): every driving motor holds where it now is, as if its
        last command had been that position. Call under ``plant.lock``; the host's next command takes over."""
        for i, motor in enumerate(self.motors):
            if motor.command is not None:
                raw_q = self.plant.motor_state(i)[0]
                motor.command = replace(motor.command, q=raw_q - motor.encoder_zero, dq=0.0)

    def joint_positions(self) -> list[float]:
        """Joint-side positions of every motor (grippers normalized), from the physics."""
        states = self.plant.motor_states()
        return [m.config.from_motor(q) for m, (q, _, _) in zip(self.motors, states, strict=True)]
