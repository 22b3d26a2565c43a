"""An emulator's end of a bus: the in-process python-can ``virtual`` channel or an emulated SLCAN adapter, and the
daemon thread that serves it. Shared by the Damiao motor emulator and the Piper arm emulator."""

from __future__ import annotations

import contextlib
import threading
from typing import Any, Protocol, Self

import can

from xr1cli.hardware.bus.slcan import SlcanServer


class Port(Protocol):
    def recv(self, timeout: float) -> can.Message | None: ...
    def send(self, msg: can.Message) -> None: ...
    def close(self) -> None: ...


class VirtualPort:
    """The emulator's end of an in-process python-can virtual channel (its receive queue is bounded)."""

    def __init__(self, channel: str, rx_queue_size: int = 1024) -> None:
        self.channel = channel
        self.bus = can.Bus(
            interface="virtual", channel=channel, receive_own_messages=False, rx_queue_size=rx_queue_size
        )

    def recv(self, timeout: float) -> can.Message | None:
        return self.bus.recv(timeout)

    def send(self, msg: can.Message) -> None:
        with contextlib.suppress(can.CanError):  # the host stopped reading: the frame is lost, as on a wire
            self.bus.send(msg, timeout=0.01)

    def close(self) -> None:
        self.bus.shutdown()


class PortServing:
    """Serving one emulated port from a daemon thread: ``start_slcan`` / ``_start``, ``stop``, a context manager.

    Subclasses set ``thread_name``, implement ``_loop`` and may override ``_on_start`` (called before the thread)."""

    thread_name = "emulator"
    _port: Port | None
    _running: bool
    _thread: threading.Thread | None
    interface: str | None
    channel: str | None

    def start_slcan(self, port: int = 0) -> str:
        """Serve an emulated SLCAN adapter on 127.0.0.1; returns its URL ``socket://127.0.0.1:PORT``."""
        server = SlcanServer(port)
        self._start(server)
        self.interface, self.channel = "slcan", server.url
        return server.url

    def _on_start(self) -> None:
        pass

    def _loop(self) -> None:
        raise NotImplementedError

    def _start(self, port: Port) -> None:
        if self._running:
            raise RuntimeError("the emulator is already running")
        self._port, self._running = port, True
        self._on_start()
        self._thread = threading.Thread(target=self._loop, name=self.thread_name, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._running = False
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        if self._port is not None:
            self._port.close()
            self._port = None
        self.interface = self.channel = None

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()
