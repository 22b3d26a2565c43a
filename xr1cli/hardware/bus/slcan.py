"""SLCAN (LAWICEL ASCII): an emulated USB-CAN adapter on a loopback TCP port, and the host's bus for any adapter.

python-can's ``slcan`` interface opens ``socket://127.0.0.1:PORT`` through pyserial exactly as it opens
``/dev/ttyACM0``, so a host in another process takes the same code path as with a real adapter.

Implemented commands (each ends in CR; answers CR on success, BEL on error): ``O`` open, ``L`` listen only,
``C`` close, ``S0``-``S8`` bitrate, ``sxxyy`` BTR, ``V`` version, ``v`` firmware, ``N`` serial number, ``F`` status
flags, ``Z0/1`` timestamps, ``M``/``m`` acceptance (accepted, not applied), ``t``/``T`` send standard/extended
(answers ``z``/``Z``), ``r``/``R`` remote frames. Received frames go to the client as ``tIIILDD..`` lines.

:class:`BufferedSlcanBus` is python-can's ``slcan`` bus with one change: it takes every byte the port holds in one
read. python-can reads one byte per call (a syscall each over ``socket://``), which cannot keep up with a Piper
arm's feedback (17 frames of ~22 characters every 5 ms, ~75 kB/s) and starves the control loop of the GIL.
"""

from __future__ import annotations

import contextlib
import queue
import re
import socket
import threading
from collections import deque
from typing import Any

import can
import serial
from can.interfaces.slcan import slcanBus

from xr1cli.hardware.bus.loopback import LOOPBACK, LoopbackLineServer

_LINE = re.compile(rb"[^\r\a]*[\r\a]")  # one SLCAN line: up to CR (OK / end of a frame) or BEL (error)

BITRATES = {
    "0": 10_000,
    "1": 20_000,
    "2": 50_000,
    "3": 100_000,
    "4": 125_000,
    "5": 250_000,
    "6": 500_000,
    "7": 750_000,
    "8": 1_000_000,
}


def encode_frame(msg: can.Message) -> bytes:
    """A CAN frame as the adapter reports it to the host (without timestamps)."""
    if msg.is_extended_id:
        head = f"{'R' if msg.is_remote_frame else 'T'}{msg.arbitration_id:08X}{msg.dlc:d}"
    else:
        head = f"{'r' if msg.is_remote_frame else 't'}{msg.arbitration_id:03X}{msg.dlc:d}"
    body = "" if msg.is_remote_frame else bytes(msg.data).hex().upper()
    return (head + body + "\r").encode()


def decode_frame(line: str) -> can.Message | None:
    """``t``/``T``/``r``/``R`` command -> Message; None when malformed."""
    try:
        extended = line[0] in "TR"
        n = 8 if extended else 3
        arb = int(line[1 : 1 + n], 16)
        dlc = int(line[1 + n])
        remote = line[0] in "rR"
        data = b"" if remote else bytes.fromhex(line[2 + n : 2 + n + 2 * dlc])
        if dlc > 8 or (not remote and len(data) != dlc) or arb >= (1 << (29 if extended else 11)):
            return None
    except (ValueError, IndexError):
        return None
    return can.Message(arbitration_id=arb, is_extended_id=extended, is_remote_frame=remote, dlc=dlc, data=data)


class SlcanServer(LoopbackLineServer):
    """The adapter: accepts one host at a time on ``127.0.0.1:port``; exposes ``recv``/``send`` of CAN frames."""

    TERMINATOR = b"\r"

    def __init__(self, port: int = 0, host: str = "127.0.0.1") -> None:
        if host not in LOOPBACK:
            raise ValueError("the emulated adapter listens on loopback only")
        self.bitrate: int | None = None
        self.is_open = False
        self.timestamps = False
        self._client: socket.socket | None = None
        self._send_lock = threading.Lock()
        self._rx: queue.Queue[can.Message] = queue.Queue(4096)
        super().__init__(host, port, "slcan-server")

    @property
    def url(self) -> str:
        return f"socket://{self.host}:{self.port}"

    # -- the emulator's side -----------------------------------------------------------------------
    def recv(self, timeout: float) -> can.Message | None:
        try:
            return self._rx.get(timeout=timeout) if timeout > 0 else self._rx.get_nowait()
        except queue.Empty:
            return None

    def send(self, msg: can.Message) -> None:
        """Put a frame on the host's wire; dropped while the channel is closed (as a real adapter does)."""
        if msg.is_error_frame or not self.is_open:
            return  # SLCAN has no error-frame line; the host sees errors only as missing traffic
        self._write(encode_frame(msg))

    # -- the host's side ---------------------------------------------------------------------------
    def _write(self, data: bytes) -> None:
        client = self._client
        if client is None:
            return
        with self._send_lock, contextlib.suppress(OSError):
            client.sendall(data)

    def _connected(self, client: socket.socket) -> None:
        self._client, self.is_open = client, False

    def _disconnected(self, client: socket.socket) -> None:
        self._client, self.is_open = None, False

    def _line(self, client: socket.socket, line: bytes) -> None:
        self._write(self._command(line.decode(errors="replace")))

    def _command(self, line: str) -> bytes:
        ok, err = b"\r", b"\a"
        if not line:
            return ok
        c = line[0]
        if c in "tTrR":
            msg = decode_frame(line)
            if msg is None or not self.is_open:
                return err
            try:
                self._rx.put_nowait(msg)
            except queue.Full:
                return err
            return b"z\r" if c in "tr" else b"Z\r"
        if c in "OL":
            self.is_open = True
            return ok
        if c == "C":
            self.is_open = False
            return ok
        if c == "S":
            if self.is_open or line[1:] not in BITRATES:
                return err
            self.bitrate = BITRATES[line[1:]]
            return ok
        if c == "s":
            return err if self.is_open else ok
        if c == "V":
            return b"V1013\r"
        if c == "v":
            return b"vXR1\r"
        if c == "N":
            return b"NXR01\r"
        if c == "F":
            return b"F00\r"
        if c == "Z":
            self.timestamps = line[1:] == "1"
            return ok
        if c in "Mm":
            return ok
        return err


class BufferedSlcanBus(slcanBus):
    """python-can's slcan bus, reading what the port holds at once and splitting it into lines here."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self._lines: deque[str] = deque()  # complete lines read ahead (python-can's __init__ only writes)
        self.malformed = 0  # frame lines dropped: python-can's parser raises on them or makes a wrong-length Message
        super().__init__(*args, **kwargs)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        """python-can's parse of the next line, minus the frames it gets wrong ("t1232AB" is a 2-byte frame holding
        1 byte to it; "t12X1FF" raises)."""
        try:
            msg, filtered = super()._recv_internal(timeout)
        except (ValueError, IndexError):  # e.g. "t12X1FF"
            self.malformed += 1
            return None, False
        if msg is not None and not _well_formed(msg):
            self.malformed += 1
            return None, False
        return msg, filtered

    def _read(self, timeout: float | None) -> str | None:
        deadline = serial.Timeout(timeout)
        port = self.serialPortOrig
        try:
            while not self._lines:
                first = port.read(1)  # waits up to the port's timeout (1 ms)
                if first:
                    self._buffer.extend(first + self._drain(port))
                    self._split_lines()
                elif deadline.expired():
                    return None
        except (OSError, serial.SerialException) as e:
            raise can.CanOperationError(f"Could not read from serial device: {e}") from e
        return self._lines.popleft()

    def flush(self) -> None:
        self._lines.clear()
        super().flush()

    @staticmethod
    def _drain(port: serial.SerialBase) -> bytes:
        """Everything the port holds now, without waiting. (``in_waiting`` cannot size the read: over
        ``socket://`` it is 0 or 1.)"""
        timeout, port.timeout = port.timeout, 0
        try:
            return port.read(1 << 16)
        finally:
            port.timeout = timeout

    def _split_lines(self) -> None:
        """Move every complete line of the buffer to the read-ahead lines, each with its terminator (python-can's
        parser expects it); the buffer keeps the incomplete rest, trimmed once per read."""
        end = 0
        for m in _LINE.finditer(self._buffer):
            self._lines.append(m.group().decode(errors="replace"))
            end = m.end()
        del self._buffer[:end]


def _well_formed(msg: can.Message) -> bool:
    """What :func:`decode_frame` requires of a classic frame: DLC 0..8, as many data bytes, an id that fits."""
    limit = 1 << (29 if msg.is_extended_id else 11)
    length_ok = msg.is_remote_frame or len(msg.data) == msg.dlc
    return msg.dlc <= 8 and length_ok and msg.arbitration_id < limit
