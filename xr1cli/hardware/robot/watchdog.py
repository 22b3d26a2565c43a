"""The host-side watchdog for arms that do not stop by themselves when commands stop (a Piper controller).

Damiao motors disable themselves when no frame came for their CAN timeout. An AgileX Piper controller documents
no such timeout: it keeps its last targets. So when the servo thread stops commanding (stuck in a driver, starved,
dead), this thread trips the robot and sends those drivers' safe-state frames itself (through the same
thread-safe transport), within ``[control] stream_timeout`` (default 70 ms) plus one :data:`POLL` of the last
servo cycle.
A stall of the whole process stops this thread too: that is beyond what a host can guard (docs/hardware.md).

It knows the robot's states: in ``rearming`` the servo cycle is held by ``rearm()`` on purpose (which sends alone,
bounds its every wait and is stopped by the e-stop), so the watchdog stands aside; in ``disabled`` it sends the
safe-state frames only while the servo has not sent them yet (a trip from another thread with the servo stuck).
Whatever it sends is the Piper's safe state, never a command: nothing that enables or moves follows a stop it
sent until a re-arm resumes the arm (the send gate of :meth:`~xr1cli.hardware.piper.driver.PiperDriver._send`).
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from collections.abc import Sequence
from typing import Any

POLL = 0.01  # [s]
SWITCH_INTERVAL = 0.001  # [s] the interpreter's thread switch interval while a watchdog runs (see __init__)


class HostWatchdog:
    """Watches ``robot._last_cycle`` (when the servo thread last started a cycle) from a daemon thread."""

    def __init__(self, robot: Any, drivers: Sequence[Any]) -> None:
        self.robot, self.drivers, self.stall_limit = robot, list(drivers), robot.hardware.stream_timeout
        # the interpreter hands over between threads every 5 ms by default: with a busy main thread (a policy, an
        # expert planning) and several bus threads waiting, the servo thread waited 80+ ms for its turn. 1 ms keeps
        # it within the limit (process-wide; it stays set: other robots in this process only gain)
        sys.setswitchinterval(min(sys.getswitchinterval(), SWITCH_INTERVAL))
        self.fired = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="host-watchdog", daemon=True)
        self._thread.start()

    def _watch(self) -> None:
        from xr1cli.hardware.robot.servo import SafeState

        robot = self.robot
        paused_at = 0.0  # [s] the last time a reposition paused the commands (the stream is stopped on purpose)
        while not self._stop.wait(POLL):
            state = robot.state
            if state is SafeState.REARMING:
                continue  # rearm() holds the servo cycle on purpose, sends alone and bounds its every wait
            if state is SafeState.DISABLED and (self.fired or robot._disables_left <= 0):
                continue  # the safe state was sent (by this thread, or by the servo after the trip)
            now = time.monotonic()
            if robot._paused:
                paused_at = now
                continue
            stalled = now - max(robot._last_cycle, paused_at)
            if stalled > self.stall_limit:
                self.fired = True  # before the trip: whoever sees `disabled` sees who caused it
                robot.trip(f"command stream stopped: no servo cycle for {stalled * 1000:.0f} ms (host watchdog)")
                for d in self.drivers:
                    with contextlib.suppress(Exception):
                        d.emergency_disable()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=1.0)
