"""An emulated Piper leader arm: replays a joint trajectory as the frames a teaching-input arm sends.

Every ``period`` (5 ms, the arm's ~200 Hz) it sends 0x155, 0x156, 0x157 (J1..J6 [0.001 deg]) and 0x159 (stroke
[0.001 mm]) of the trajectory at the replay time, interpolated linearly between its samples; after the last sample
it holds the last one (a leader at rest keeps reporting). It listens to nothing: a leader ignores commands.
``silent_after`` [s of replay] stops every frame, the way an unplugged leader does (a stale leader, for tests).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import can
import numpy as np

from xr1cli.hardware.bus.ports import PortServing, VirtualPort
from xr1cli.hardware.piper import protocol as pp

LEADER_PERIOD = 0.005  # [s] a leader arm sends its command frames at ~200 Hz


@dataclass(frozen=True)
class LeaderTrajectory:
    """Samples of one leader's motion: ``q`` (N, 6) [rad] and ``stroke`` (N,) [m] at times ``t`` (N,) [s]."""

    t: np.ndarray
    q: np.ndarray
    stroke: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def at(self, t: float) -> tuple[np.ndarray, float]:
        """(q (6,) [rad], stroke [m]) at replay time ``t`` [s], held at both ends."""
        q = np.array([np.interp(t, self.t, self.q[:, j]) for j in range(pp.N_JOINTS)])
        return q, float(np.interp(t, self.t, self.stroke))

    @classmethod
    def still(cls, q: np.ndarray, stroke: float) -> LeaderTrajectory:
        """A leader held still at ``q`` [rad] with ``stroke`` [m]."""
        return cls(np.zeros(1), np.asarray(q, dtype=np.float64)[None], np.array([stroke]))


class PiperLeaderEmulator(PortServing):
    """One emulated leader arm on a port. ``play`` a trajectory; use as a context manager or ``stop``.

    Args:
        trajectory: What it replays from :meth:`start_virtual` on (default: still at zero, gripper open).
        period: Between two sets of frames [s].
        silent_after: Replay time [s] after which it sends nothing (None: never).
    """

    thread_name = "piper-leader-emulator"

    def __init__(
        self,
        trajectory: LeaderTrajectory | None = None,
        period: float = LEADER_PERIOD,
        silent_after: float | None = None,
    ) -> None:
        self.period, self.silent_after = period, silent_after
        self._lock = threading.Lock()
        self._trajectory = trajectory or LeaderTrajectory.still(np.zeros(pp.N_JOINTS), 0.07)
        self._t0 = time.monotonic()
        self._port = None
        self._thread = None
        self._running = False
        self.interface: str | None = None
        self.channel: str | None = None
        self.frames_out = self.errors = 0
        self.last_error = ""

    def start_virtual(self, channel: str) -> str:
        self._start(VirtualPort(channel))
        self.interface, self.channel = "virtual", channel
        return channel

    def play(self, trajectory: LeaderTrajectory) -> float:
        """Replay ``trajectory`` from its start now; returns the start time [s, time.monotonic()]."""
        with self._lock:
            self._trajectory, self._t0 = trajectory, time.monotonic()
            return self._t0

    @property
    def replay_time(self) -> float:
        """[s] since the trajectory started."""
        return time.monotonic() - self._t0

    @property
    def done(self) -> bool:
        """Whether the replay reached the trajectory's last sample."""
        with self._lock:
            return time.monotonic() - self._t0 >= self._trajectory.duration

    def frames(self, t: float) -> list[tuple[int, bytes]]:
        """The four frames of replay time ``t`` [s] (values clipped into the documented limits, as an arm's
        encoders cannot report past its hard stops)."""
        with self._lock:
            q, stroke = self._trajectory.at(t)
        lim = pp.DOCUMENTED_LIMITS
        q = [min(max(x, lo), hi) for x, (lo, hi) in zip(q, lim.joints, strict=True)]
        stroke = min(max(stroke, lim.gripper[0]), lim.gripper[1])
        return [*pp.encode_joint_targets(q), pp.encode_gripper(pp.GripperCommand(stroke=stroke))]

    def _loop(self) -> None:
        port = self._port
        assert port is not None
        next_t = time.monotonic()
        while self._running:
            now = time.monotonic()
            if now < next_t:
                time.sleep(next_t - now)
                continue
            next_t += self.period
            if next_t <= now:  # fell behind (a loaded machine): skip the missed periods, do not burst
                next_t = now + self.period
            t = now - self._t0
            if self.silent_after is not None and t > self.silent_after:
                continue
            try:
                for arb, data in self.frames(t):
                    port.send(can.Message(arbitration_id=arb, data=data, is_extended_id=False))
                    self.frames_out += 1
            except Exception as e:  # noqa: BLE001 - the emulated arm keeps running, as a real one would
                self.errors += 1
                self.last_error = repr(e)
