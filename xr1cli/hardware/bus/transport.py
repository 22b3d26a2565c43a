"""CAN transport: a python-can bus of any interface, with bounded sends, timed receives and bus health.

- ``send`` never blocks longer than ``send_timeout`` (python-can's virtual bus blocks forever on a full queue
  without a timeout); a failure is counted, not raised, so the caller can go to its safe state.
- A :class:`can.Notifier` thread reads the bus into a bounded queue. Its listener never raises (a raising
  listener kills python-can's receive thread) and handles read errors through ``on_error``.
- Error frames are counted; a bus-off error frame or ``bus.state == ERROR`` marks the bus off.
"""

from __future__ import annotations

import contextlib
import queue
import threading
import time
from collections import deque
from dataclasses import dataclass, field

import can

from xr1cli.errors import HardwareError
from xr1cli.hardware.config import BusConfig

CAN_ERR_BUSOFF = 0x40  # SocketCAN error class bit in an error frame's id
RX_QUEUE_SIZE = 4096
CLOSE_TIMEOUT = 1.0  # [s] write timeout for the frames that close a serial adapter


@dataclass
class BusHealth:
    """Counters since open. ``bus_off`` and ``dead`` latch until :meth:`Transport.reset_health`."""

    error_frames: int = 0
    error_times: deque[float] = field(default_factory=lambda: deque(maxlen=256))  # time.monotonic() of each
    bus_off: bool = False
    send_failures: int = 0
    consecutive_send_failures: int = 0
    read_errors: int = 0
    listener_errors: int = 0
    rx_overflows: int = 0
    last_error: str = ""

    def error_burst(self, window: float = 0.1) -> int:
        """Error frames within the last ``window`` [s]."""
        since = time.monotonic() - window
        return sum(1 for t in self.error_times if t >= since)

    @property
    def dead(self) -> bool:
        """Sends keep failing or reads keep raising: nothing reaches the motors."""
        return self.consecutive_send_failures >= 3 or self.read_errors >= 3


class _Listener(can.Listener):
    """Hands frames to the transport; swallows (and counts) every exception so the reader thread survives."""

    def __init__(self, transport: Transport) -> None:
        self.transport = transport

    def on_message_received(self, msg: can.Message) -> None:
        try:
            self.transport._on_frame(msg)
        except Exception as e:  # noqa: BLE001 - a raising listener would kill the Notifier thread
            self.transport.health.listener_errors += 1
            self.transport.health.last_error = f"listener: {e}"

    def on_error(self, exc: Exception) -> None:
        self.transport.health.read_errors += 1
        self.transport.health.last_error = f"read: {exc}"
        time.sleep(0.001)  # a bus whose recv keeps raising must not spin the reader


def open_bus(config: BusConfig) -> can.BusABC:
    """Open the python-can bus a :class:`BusConfig` names.

    Raises:
        HardwareError: the interface is missing or the device cannot be opened.
    """
    kwargs: dict = {"interface": config.interface, "channel": config.channel}
    if config.interface == "slcan":
        kwargs["bitrate"] = config.bitrate
        if "://" in config.channel:
            kwargs["sleep_after_open"] = 0.0  # a socket:// adapter is ready at once; a USB one needs its 2 s
    elif config.interface == "virtual":
        kwargs["receive_own_messages"] = False
    elif config.interface != "serial":
        kwargs["bitrate"] = config.bitrate
    try:
        if config.interface == "slcan":
            from xr1cli.hardware.bus.slcan import BufferedSlcanBus

            del kwargs["interface"]
            return BufferedSlcanBus(**kwargs)
        return can.Bus(**kwargs)
    except (can.CanError, OSError, ValueError, ImportError) as e:
        raise HardwareError(f"cannot open CAN bus {config.interface}:{config.channel}: {e}") from None


class Transport:
    """One open bus, read by a Notifier thread."""

    def __init__(self, config: BusConfig, bus: can.BusABC | None = None) -> None:
        self.config = config
        self.bus = bus if bus is not None else open_bus(config)
        self.health = BusHealth()
        self._rx: queue.Queue[can.Message] = queue.Queue(RX_QUEUE_SIZE)
        self._lock = threading.Lock()  # one sender at a time (the control loop and the watchdog)
        self._notifier = can.Notifier(self.bus, [_Listener(self)], timeout=0.05)

    # -- receiving -------------------------------------------------------------------------------
    def _on_frame(self, msg: can.Message) -> None:
        if msg.is_error_frame:
            self.health.error_frames += 1
            self.health.error_times.append(time.monotonic())
            if msg.arbitration_id & CAN_ERR_BUSOFF:
                self.health.bus_off = True
                self.health.last_error = "bus off"
            return
        try:
            self._rx.put_nowait(msg)
        except queue.Full:
            self.health.rx_overflows += 1

    def recv(self, timeout: float) -> can.Message | None:
        """The next data frame, or None after ``timeout`` [s]."""
        try:
            return self._rx.get(timeout=max(timeout, 0.0)) if timeout > 0 else self._rx.get_nowait()
        except queue.Empty:
            return None

    def drain(self) -> int:
        """Discard everything received so far (late answers to earlier commands). Returns how many."""
        n = 0
        while True:
            try:
                self._rx.get_nowait()
                n += 1
            except queue.Empty:
                return n

    # -- sending ---------------------------------------------------------------------------------
    def send(self, arbitration_id: int, data: bytes) -> bool:
        """Send one standard frame; False (and counted) when it could not be sent within ``send_timeout``."""
        msg = can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False)
        with self._lock:
            try:
                self.bus.send(msg, timeout=self.config.send_timeout)
            except (can.CanError, OSError, ValueError) as e:
                self.health.send_failures += 1
                self.health.consecutive_send_failures += 1
                self.health.last_error = f"send: {e}"
                return False
        self.health.consecutive_send_failures = 0
        return True

    # -- health ----------------------------------------------------------------------------------
    def check_state(self) -> None:
        """Fold the driver's own bus state (where the interface reports one) into the health."""
        try:
            if self.bus.state == can.BusState.ERROR:
                self.health.bus_off = True
                self.health.last_error = "bus off (driver state)"
        except (NotImplementedError, can.CanError, OSError):
            pass

    def reset_health(self) -> None:
        self.health = BusHealth()

    def close(self) -> None:
        self._notifier.stop(timeout=1.0)
        port = getattr(self.bus, "serialPortOrig", None)  # slcan/serial: the pyserial port under python-can
        if port is not None:
            # the last send left its send_timeout (ms) on the port; closing writes "C": a process descheduled
            # that long would fail the close for nothing
            with contextlib.suppress(Exception):
                port.write_timeout = CLOSE_TIMEOUT
        try:
            self.bus.shutdown()
        except (can.CanError, OSError) as e:
            raise HardwareError(f"closing CAN bus {self.config.interface}:{self.config.channel}: {e}") from None
