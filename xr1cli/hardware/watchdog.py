"""The host-side watchdog for arms that do not stop by themselves when commands stop (a Piper controller).

Damiao motors disable themselves when no frame came for their CAN timeout. An AgileX Piper controller documents
no such timeout: it keeps its last targets. So when the servo thread stops commanding (stuck in a driver, starved,
dead), this thread trips the robot and sends those drivers' safe-state frames itself (through the same
thread-safe transport), within ``[control] stream_timeout`` (default 70 ms) plus one :data:`POLL` of the last
servo cycle.
A stall of the whole process stops this thread too: that is beyond what a host can guard (docs/hardware.md).
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Sequence
from typing import Any

POLL = 0.01  # [s]


class HostWatchdog:
    """Watches ``robot._last_cycle`` (when the servo thread last started a cycle) from a daemon thread."""

    def __init__(self, robot: Any, drivers: Sequence[Any]) -> None:
        self.robot, self.drivers, self.stall_limit = robot, list(drivers), robot.hardware.stream_timeout
        self.fired = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="host-watchdog", daemon=True)
        self._thread.start()

    def _watch(self) -> None:
        from xr1cli.hardware.servo import SafeState

        robot = self.robot
        while not self._stop.wait(POLL):
            if robot.state is SafeState.DISABLED and self.fired:
                continue
            stalled = time.monotonic() - robot._last_cycle
            if stalled > self.stall_limit and not robot._paused:
                robot.trip(f"command stream stopped: no servo cycle for {stalled * 1000:.0f} ms (host watchdog)")
                self.fired = True
                for d in self.drivers:
                    with contextlib.suppress(Exception):
                        d.emergency_disable()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=1.0)
