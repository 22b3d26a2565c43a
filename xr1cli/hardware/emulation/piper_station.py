"""Emulated Piper arms behind one MuJoCo simulation: one emulated controller per arm, each on its own bus.

Each arm is a :class:`~xr1cli.hardware.emulation.piper_controller.PiperArmEmulator` (the protocol's state machine, its
faults) whose joint setpoints drive the MJCF's own joint servos (the robot's position actuators stand for the
Piper controller's joint servo loop, and its ``gravcomp`` for the controller's gravity compensation): a physics
thread steps the plant in real time, writing each arm's setpoints into its actuators' controls first; each
controller reports the simulated joint angles and gripper stroke (stroke = 2 x the finger joint, the fingers
being coupled). A scene (a reset SimRobot with its task) can sit behind the arms, as with the Damiao
:class:`~xr1cli.hardware.emulation.damiao_emulator.Emulator`; the station offers what a scene's side channel needs
(``plant``, :meth:`PiperStation.latch_positions`, :meth:`PiperStation.joint_positions`).
"""

from __future__ import annotations

import threading
import time
from typing import Any, Self

import mujoco

from xr1cli.hardware.config import HardwareDescription, load_hardware
from xr1cli.hardware.emulation.piper_controller import PiperArmEmulator, PiperFaults
from xr1cli.hardware.emulation.plant import MujocoPlant
from xr1cli.hardware.piper.arm_config import PiperArmConfig
from xr1cli.robots.description import RobotDescription

MAX_STEPS_PER_TURN = 4  # physics steps between two looks at the clock (as the Damiao emulator)
YIELD = 0.0005  # [s] the physics thread's shortest sleep per turn
SETPOINT_TAU = 0.02  # [s] the emulated controllers' setpoint time constant
# [s] every feedback frame's period: half the real arm's 200 Hz. Two arms at 200 Hz are ~6800 frames/s built and
# decoded in Python, which a loaded 2-core host does not keep up with; 100 Hz still feeds every 100 Hz servo cycle
FEEDBACK_PERIOD = 0.01


class _ArmBinding:
    """Where one arm's joints and gripper live in the MuJoCo model."""

    def __init__(self, model: mujoco.MjModel, description: RobotDescription, config: PiperArmConfig) -> None:
        arm = description.arm(config.arm)

        def jid(name: str) -> int:
            return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

        def aid(name: str) -> int:
            return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)

        self.config = config
        self.qpos = [int(model.jnt_qposadr[jid(j)]) for j in arm.joints]
        self.actuators = [aid(a) for a in arm.actuators]
        self.finger = int(model.jnt_qposadr[jid(arm.gripper.joint)])
        self.gripper_actuator = aid(arm.gripper.actuator)


class PiperStation:
    """Emulated Piper arms on a plant. Use as a context manager, or :meth:`start_virtual` then :meth:`stop`.

    Args:
        description: The embodiment.
        hardware: Its hardware description (every arm a Piper one; default: its ``hardware.toml``).
        plant: The physics (default: the robot's MJCF alone, at its home keyframe).
        faults: Per arm name, the fault table of its controller (default: none).
        controller: The emulated controller of each arm (default: :class:`PiperArmEmulator`; another reading of
            the protocol: :class:`~xr1cli.hardware.emulation.piper_sdk_controller.StrictPiperController`).
    """

    def __init__(
        self,
        description: RobotDescription,
        hardware: HardwareDescription | None = None,
        plant: MujocoPlant | None = None,
        faults: dict[str, PiperFaults] | None = None,
        controller: type[PiperArmEmulator] = PiperArmEmulator,
    ) -> None:
        self.description = description
        self.hardware = hardware or load_hardware(description)
        self.plant = plant or MujocoPlant(description, self.hardware)
        faults = faults or {}
        self._bindings = {p.arm: _ArmBinding(self.plant.model, description, p) for p in self.hardware.piper_arms}
        # the joints after the last physics step, per arm: what feedback reports without waiting for plant.lock
        # (a camera rendering the scene holds it for a while; a real controller's feedback never waits)
        self._latest_lock = threading.Lock()
        self._latest: dict[str, tuple[list[float], float]] = {}
        with self.plant.lock:
            self._snapshot()
        self.arms: dict[str, PiperArmEmulator] = {}
        for name in self._bindings:
            q, stroke = self._latest[name]
            emu = controller(
                q0=tuple(q),
                faults=faults.get(name),
                tau=SETPOINT_TAU,
                feedback_period=FEEDBACK_PERIOD,
                measure=lambda name=name: self._measured(name),
            )
            emu.stroke = emu.stroke_target = stroke
            self.arms[name] = emu
        self._running = False
        self._thread: threading.Thread | None = None
        self.errors, self.last_error = 0, ""

    # -- lifecycle ---------------------------------------------------------------------------------
    def start_virtual(self, channels: dict[str, str]) -> dict[str, str]:
        """Serve each arm on the in-process virtual bus ``channels[arm]``; start the physics."""
        for name, emu in self.arms.items():
            emu.start_virtual(channels[name])
        self._start_physics()
        return channels

    def start_slcan(self) -> dict[str, str]:
        """Serve each arm on an emulated SLCAN adapter on loopback; returns arm -> ``socket://127.0.0.1:PORT``."""
        urls = {name: emu.start_slcan() for name, emu in self.arms.items()}
        self._start_physics()
        return urls

    def fell_behind(self, since: float, arm: str | None = None) -> float:
        """[s] how far the controller thread of ``arm`` (None: of any arm) fell behind its feedback clock since
        ``since`` (time.monotonic())."""
        arms = [self.arms[arm]] if arm in self.arms else list(self.arms.values())
        return max(emu.clock.behind(since) for emu in arms)

    def endpoints(self) -> dict[str, tuple[str, str]]:
        """Arm name -> (interface, channel) it is served on."""
        return {n: (e.interface, e.channel) for n, e in self.arms.items() if e.interface and e.channel}

    def _start_physics(self) -> None:
        self._running = True
        self._thread = threading.Thread(target=self._physics, name="piper-physics", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._running = False
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        for emu in self.arms.values():
            emu.stop()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    # -- physics -----------------------------------------------------------------------------------
    def _physics(self) -> None:
        plant, dt = self.plant, self.plant.timestep
        t0 = time.monotonic() - plant.time
        while self._running:
            try:
                now = time.monotonic() - t0
                if now - plant.time > 0.05:  # far behind (a loaded machine): skip ahead instead of racing
                    t0 = time.monotonic() - plant.time - dt
                    now = plant.time + dt
                setpoints = {}
                for name, emu in self.arms.items():
                    with emu.lock:  # never under plant.lock: an arm's feedback takes plant.lock under its own
                        setpoints[name] = (list(emu.q), emu.stroke)
                with plant.lock:
                    for name, (q, stroke) in setpoints.items():
                        b = self._bindings[name]
                        plant.data.ctrl[b.actuators] = q
                        plant.data.ctrl[b.gripper_actuator] = stroke / 2
                    steps = 0
                    while plant.time + dt <= now and steps < MAX_STEPS_PER_TURN:
                        plant.step()
                        steps += 1
                    self._snapshot()
                # always yield a little: a physics thread that is behind must not keep the arms' threads (which
                # answer the host) from the interpreter; it falls behind and skips ahead instead
                time.sleep(max(min(plant.time + dt - (time.monotonic() - t0), dt), YIELD))
            except Exception as e:  # noqa: BLE001 - the emulated arms keep running; counted like the Damiao one
                self.errors += 1
                self.last_error = repr(e)
                time.sleep(dt)

    def _measure(self, b: _ArmBinding) -> tuple[list[float], float]:
        """An arm's joint angles [rad] and gripper stroke [m] in the plant now (call under ``plant.lock``)."""
        d = self.plant.data
        return [float(d.qpos[a]) for a in b.qpos], 2 * float(d.qpos[b.finger])

    def _snapshot(self) -> None:
        latest = {name: self._measure(b) for name, b in self._bindings.items()}
        with self._latest_lock:
            self._latest = latest

    def _measured(self, name: str) -> tuple[list[float], float]:
        with self._latest_lock:
            return self._latest[name]

    # -- a scene behind the arms -------------------------------------------------------------------
    def latch_positions(self) -> None:
        """After the scene teleported (an emulated reset): each arm's setpoints and targets jump to where its
        joints now are. Call under ``plant.lock``."""
        self._snapshot()
        for name, emu in self.arms.items():
            q, stroke = self._measured(name)
            with emu.lock:
                emu.q, emu.target = list(q), list(q)
                emu.stroke = emu.stroke_target = stroke

    def joint_positions(self) -> list[float]:
        """Per arm its joint angles [rad], then its gripper command (normalized): the action layout."""
        out: list[float] = []
        with self.plant.lock:
            for b in self._bindings.values():
                q, stroke = self._measure(b)
                out += [*q, b.config.from_stroke(stroke)]
        return out
