"""The arm-driver seam: what :class:`~xr1cli.hardware.robot.backend.CanRobot` needs from the hardware behind its arms.

A robot's arms are served by one or more drivers, each on a bus of its own (``hardware.toml`` names each arm's
driver: :mod:`xr1cli.hardware.config`). The robot owns what is the same for every driver: the setpoint ramp, the
safe states (``running`` / ``hold`` / ``disabled``), the e-stop, the command timeout, the trip line, cameras and
kinematics. A driver owns its protocol: bring-up, one command frame set per servo cycle, decoding feedback, and
the faults that only it can see. Every method is called from one thread at a time (the servo thread, or the
caller of connect/close/rearm with the servo cycle lock held), except :meth:`ArmDriver.emergency_disable`.

| driver | module | emulator |
| --- | --- | --- |
| ``damiao`` | :mod:`xr1cli.hardware.damiao.driver` (one Damiao motor per joint, MIT mode) | :mod:`~xr1cli.hardware.emulation.damiao_emulator` |
| ``piper`` | :mod:`xr1cli.hardware.piper.driver` (an AgileX Piper arm controller) | :mod:`~xr1cli.hardware.emulation.piper_station` |

A new motor family is a package with a driver implementing :class:`ArmDriver`, registered by one line in
:data:`xr1cli.hardware.families.FAMILIES` (``docs/hardware.md``, "Adding a motor family").
"""

from __future__ import annotations

import abc
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from xr1cli.errors import SafetyError
from xr1cli.hardware.bus.transport import Transport

if TYPE_CHECKING:
    from xr1cli.hardware.config import BusConfig
    from xr1cli.robots.description import RobotDescription

ERROR_BURST, ERROR_WINDOW = 10, 0.1  # this many error frames within this many [s] disable the robot


class RearmAborted(SafetyError):
    """A stop (the e-stop, a trip from another thread) came during a re-arm: the bring-up ended where it was."""


@dataclass(frozen=True)
class Fault:
    """Why a driver wants the robot disabled: one line, and the joint (or motor) it concerns, if any."""

    reason: str
    joint: str | None = None
    arm: str | None = None  # the arm it concerns, where no one joint is to blame (a Piper arm's state)
    # [s] time.monotonic() of the last fresh feedback, when the fault is silence (what an emulator's lag explains)
    silent_since: float | None = None


class ArmDriver(abc.ABC):
    """The arms on one bus. ``rows`` are their indices in the robot's action vector (joints, then gripper).

    Attributes:
        name: The driver's name in ``hardware.toml`` (``damiao``, ``piper``).
        label: What it drives, for messages (``arm 'left' on socketcan:can0``).
        bus_config: Its bus.
        rows: (n,) indices into the action vector.
        own_watchdog: Whether the hardware stops by itself when commands stop (Damiao motors' CAN timeout). A
            driver without one gets the robot's host-side watchdog (:mod:`xr1cli.hardware.robot.watchdog`).
        interrupt: Set by the robot during a re-arm: returns why to stop (the e-stop, a trip), else None. Every
            wait of a bring-up asks it (:meth:`stop_requested`).
    """

    name: str
    label: str
    bus_config: BusConfig
    rows: np.ndarray
    own_watchdog: bool = True
    transport: Transport | None = None
    interrupt: Callable[[], str | None] | None = None

    def stop_requested(self) -> None:
        """Raise :class:`RearmAborted` when the re-arm in progress is to stop."""
        if self.interrupt is not None and (why := self.interrupt()) is not None:
            raise RearmAborted(why)

    def open(self) -> None:
        """Open the bus."""
        self.transport = Transport(self.bus_config)

    @abc.abstractmethod
    def bring_up(self) -> None:
        """Check the hardware, set it up and enable it: afterwards it must be commanded every servo cycle.

        Raises:
            HardwareError: it does not answer, reports a fault, or does not enable (one line naming what).
        """

    @abc.abstractmethod
    def confirm_running(self, since: float) -> None:
        """After a re-arm's bring-up: wait (bounded) until feedback newer than ``since`` (time.monotonic()) shows
        every motor enabled and without a fault.

        Raises:
            HardwareError: it does not (one line naming the motor and what its feedback says).
        """

    @abc.abstractmethod
    def measured(self) -> np.ndarray:
        """Joint-side positions (len(rows),) [rad] (grippers: normalized), from the last accepted feedback.

        Raises:
            HardwareError: no feedback yet.
        """

    @abc.abstractmethod
    def command(self, q: np.ndarray, dq: np.ndarray) -> None:
        """One servo cycle: send targets ``q`` [rad] (grippers normalized) moving at ``dq`` [rad/s], read feedback.

        Raises:
            SafetyError: nothing was sent because a value is unsafe (the robot trips with its message).
        """

    @abc.abstractmethod
    def refresh(self) -> None:
        """One servo cycle without a command (an emulated scene is being reset): feedback only."""

    @abc.abstractmethod
    def check(self, now: float, silent_cycles: int) -> Fault | None:
        """The hardware's faults after a cycle, and its silence: no fresh feedback for ``feedback_timeout`` and
        ``silent_cycles`` servo cycles (a stall of this process is not the hardware's silence)."""

    @abc.abstractmethod
    def oldest_feedback(self) -> float:
        """[s] time.monotonic() of the oldest of its latest accepted feedback (what observe() calls stale)."""

    @abc.abstractmethod
    def answered_after(self, t: float) -> bool:
        """Whether every joint's feedback is fresher than ``t`` (time.monotonic()) — after a scene reset."""

    @abc.abstractmethod
    def accept_jump(self) -> None:
        """The scene teleported: accept the next feedback however far it moved."""

    @abc.abstractmethod
    def disable(self, timeout: float) -> bool:
        """Put the hardware in its safe state (motors disabled); True when it confirmed within ``timeout`` [s]."""

    def emergency_disable(self) -> None:
        """The safe-state frames, sent from another thread (the host watchdog) at once, unconfirmed."""
        self.disable(0.0)

    @abc.abstractmethod
    def clear_faults(self) -> None:
        """Before a re-arm: clear what the hardware latched (its bring-up follows)."""

    @property
    @abc.abstractmethod
    def cycles(self) -> int:
        """Exchanges on its bus so far (what a trip's ``cycle`` counts)."""

    def bus_fault(self) -> str | None:
        """A fault of its CAN bus (bus-off, dead, a burst of error frames), or None."""
        transport = self.transport
        if transport is None:
            return None
        transport.check_state()
        health = transport.health
        if health.bus_off:
            return "CAN bus off"
        if health.dead:
            return f"CAN bus dead ({health.last_error})"
        if (burst := health.error_burst(ERROR_WINDOW)) >= ERROR_BURST:
            return f"CAN error frames ({burst} in {ERROR_WINDOW * 1000:.0f} ms)"
        return None

    def close(self) -> None:
        """Release the bus (after :meth:`disable`)."""
        if self.transport is not None:
            transport, self.transport = self.transport, None
            transport.close()


def action_rows(description: RobotDescription) -> dict[str, int]:
    """Action-vector row of every joint and ``<arm>_gripper`` (a driver's ``rows`` are some of these)."""
    return {name: i for i, name in enumerate(description.action_names)}
