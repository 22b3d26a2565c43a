"""A third node on a bus: records every frame the host sends and checks the safety order on the wire.

:class:`Sniffer` listens on in-process ``virtual`` channels (python-can delivers every frame to every other node on
a channel, in the order each sender sent it), keeps the host's frames with their receive time, and answers
whether the order the protocols need held:

- Piper (:func:`piper_violations`): between a 0x150 emergency stop (D0 0x01) and the next 0x150 resume (D0 0x02)
  no enable (0x471 D1 0x02), control mode (0x151), joint target (0x155-0x157) or gripper enable (0x159 D6 0x01 or
  0x03). The SDK documents the resume as what leaves the stop: a controller told to enable or move before it is
  told to resume may do either, and neither is what the host meant.
- Damiao (:func:`damiao_violations`): no MIT command to a motor between its disable (or fault clear, after which
  it is disabled) and its next enable.

The checks decode the bytes themselves (not with :mod:`xr1cli.hardware.piper.protocol`): a check that shared the code
under test would pass whatever that code does.
"""

from __future__ import annotations

import contextlib
import threading
import time
from dataclasses import dataclass, field

import can

PIPER_HOST_IDS = frozenset({0x150, 0x151, 0x155, 0x156, 0x157, 0x159, 0x471, 0x477, 0x47A})
_FF7 = b"\xff" * 7


@dataclass(frozen=True)
class Sniffed:
    """One frame the host sent: when it was sent [s] (time.monotonic()), id, data."""

    t: float
    arb: int
    data: bytes


@dataclass
class Sniffer:
    """Record the host's frames on ``channels`` (virtual bus names); ``host_ids(arb)`` says which ids are the
    host's (default: the Piper commands and anything a Damiao host sends: a motor's CAN id 0x01-0x7F or 0x7FF).
    Use as a context manager."""

    channels: list[str]
    host_ids: frozenset[int] | None = None
    frames: dict[str, list[Sniffed]] = field(default_factory=dict)
    _buses: list[can.BusABC] = field(default_factory=list)
    _threads: list[threading.Thread] = field(default_factory=list)
    _running: bool = False
    lock: threading.Lock = field(default_factory=threading.Lock)

    def __enter__(self) -> Sniffer:
        self._running = True
        for ch in self.channels:
            self.frames[ch] = []
            bus = can.Bus(interface="virtual", channel=ch, receive_own_messages=False, rx_queue_size=100_000)
            self._buses.append(bus)
            t = threading.Thread(target=self._listen, args=(ch, bus), name=f"sniffer-{ch}", daemon=True)
            self._threads.append(t)
            t.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def stop(self) -> None:
        self._running = False
        for t in self._threads:
            t.join(timeout=1.0)
        for bus in self._buses:
            with contextlib.suppress(Exception):
                bus.shutdown()
        self._threads, self._buses = [], []

    def _is_host(self, arb: int) -> bool:
        if self.host_ids is not None:
            return arb in self.host_ids
        return arb in PIPER_HOST_IDS or arb == 0x7FF or 0x01 <= arb <= 0x0F

    def _listen(self, channel: str, bus: can.BusABC) -> None:
        out = self.frames[channel]
        # the virtual bus stamps each frame with the sender's time.time() at send: on the monotonic clock here, so
        # that a sniffer thread the machine runs late does not move frames later than they were sent
        offset = time.time() - time.monotonic()
        while self._running:
            msg = bus.recv(0.05)
            if msg is None or msg.is_error_frame or not self._is_host(msg.arbitration_id):
                continue
            with self.lock:
                out.append(Sniffed(msg.timestamp - offset, msg.arbitration_id, bytes(msg.data)))

    def snapshot(self) -> dict[str, list[Sniffed]]:
        with self.lock:
            return {ch: list(f) for ch, f in self.frames.items()}

    def first_after(self, t: float, what) -> Sniffed | None:  # noqa: ANN001 - (Sniffed) -> bool
        """The first host frame (any channel) received after ``t`` that ``what`` accepts."""
        found = [f for fs in self.snapshot().values() for f in fs if f.t > t and what(f)]
        return min(found, key=lambda f: f.t) if found else None


def piper_moves(arb: int, data: bytes) -> str | None:
    """What a Piper host frame asks that must not follow a stop before its resume; None for the rest."""
    if arb == 0x471 and len(data) > 1 and data[1] == 0x02:
        return "enable"
    if arb == 0x151:
        return "control mode"
    if arb in (0x155, 0x156, 0x157):
        return "joint target"
    if arb == 0x159 and len(data) > 6 and data[6] in (0x01, 0x03):
        return "gripper enable"
    return None


def piper_is_stop(f: Sniffed) -> bool:
    return f.arb == 0x150 and f.data[:1] == b"\x01"


def piper_violations(frames: list[Sniffed]) -> list[str]:
    """Each enable or target sent between an emergency stop and the next resume, as one line."""
    out, stopped_at = [], None
    for f in frames:
        if f.arb == 0x150 and f.data[:1] == b"\x01":
            stopped_at = f.t if stopped_at is None else stopped_at
        elif f.arb == 0x150 and f.data[:1] == b"\x02":
            stopped_at = None
        elif stopped_at is not None and (what := piper_moves(f.arb, f.data)) is not None:
            out.append(f"{what} (0x{f.arb:03X}) {(f.t - stopped_at) * 1000:.1f} ms after a stop, no resume between")
    return out


def damiao_violations(frames: list[Sniffed]) -> list[str]:
    """Each MIT command sent to a Damiao motor between its disable (or fault clear) and its next enable."""
    out, disabled = [], {}
    for f in frames:
        if f.arb == 0x7FF or len(f.data) != 8:
            continue
        if f.data[:7] == _FF7:
            if f.data[7] == 0xFC:
                disabled.pop(f.arb, None)
            elif f.data[7] in (0xFD, 0xFB):
                disabled.setdefault(f.arb, f.t)
            continue
        if f.arb in disabled:
            ms = (f.t - disabled[f.arb]) * 1000
            out.append(f"MIT command to motor 0x{f.arb:02X} {ms:.1f} ms after its disable, no enable between")
    return out


def damiao_is_disable(f: Sniffed) -> bool:
    return len(f.data) == 8 and f.data[:7] == _FF7 and f.data[7] == 0xFD
