"""A line-oriented TCP server on loopback: one client at a time, served on its own thread.

The emulated SLCAN adapter (CR-terminated commands) and the emulator's scene side channel (JSON lines) both are
one; a subclass answers each line in ``_line``.
"""

from __future__ import annotations

import contextlib
import socket
import threading

LOOPBACK = ("127.0.0.1", "localhost", "::1")
POLL_S = 0.2  # [s] accept/recv timeout: how soon `close` is noticed


class LoopbackLineServer:
    """Accepts one client at a time on ``host:port`` (0: a free port) and hands it each received line.

    Attributes:
        TERMINATOR: What ends a line (not part of the line handed on).
        RECV_SIZE: Largest read from the socket [bytes].
    """

    TERMINATOR = b"\n"
    RECV_SIZE = 4096

    def __init__(self, host: str, port: int, thread_name: str) -> None:
        self._listener = socket.create_server((host, port))
        self._listener.settimeout(POLL_S)
        self.host, self.port = self._listener.getsockname()[:2]
        self._running = True
        self._thread = threading.Thread(target=self._serve, name=thread_name, daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._running = False
        self._thread.join(timeout=2.0)
        self._listener.close()

    def _line(self, client: socket.socket, line: bytes) -> None:
        """Answer one line from ``client``."""
        raise NotImplementedError

    def _connected(self, client: socket.socket) -> None:
        """A client has connected (before its first line)."""

    def _disconnected(self, client: socket.socket) -> None:
        """The client has gone or failed (before its socket closes)."""

    def _stopped(self) -> None:
        """The server was closed (on its thread, after the last client)."""

    def _serve(self) -> None:
        while self._running:
            try:
                client, _ = self._listener.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            client.settimeout(POLL_S)
            self._connected(client)
            try:
                with contextlib.suppress(OSError):
                    self._session(client)
            finally:
                self._disconnected(client)
                client.close()
        self._stopped()

    def _session(self, client: socket.socket) -> None:
        buffer = b""
        while self._running:
            try:
                chunk = client.recv(self.RECV_SIZE)
            except TimeoutError:
                continue
            if not chunk:
                return
            buffer += chunk
            *lines, buffer = buffer.split(self.TERMINATOR)
            for line in lines:
                self._line(client, line)
