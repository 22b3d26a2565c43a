"""The host's SLCAN bus (``BufferedSlcanBus``) against the emulated adapter over a loopback socket."""

from __future__ import annotations

import time

import can
import pytest

from xr1cli.hardware.bus.slcan import BufferedSlcanBus, SlcanServer, encode_frame
from xr1cli.hardware.bus.transport import open_bus
from xr1cli.hardware.config import BusConfig


def _frames(n: int) -> list[can.Message]:
    return [
        can.Message(arbitration_id=0x2A1 + i % 17, data=(i % 2**32).to_bytes(4, "big") + bytes(4), is_extended_id=False)
        for i in range(n)
    ]


@pytest.fixture
def adapter():
    server = SlcanServer(0)
    yield server
    server.close()


def _open(server: SlcanServer) -> BufferedSlcanBus:
    bus = open_bus(BusConfig("slcan", server.url, 1_000_000))
    assert isinstance(bus, BufferedSlcanBus)
    deadline = time.monotonic() + 5
    while not server.is_open:  # the bus sent S8 / O without waiting for the answers
        assert time.monotonic() < deadline, "the adapter was never opened"
        time.sleep(0.01)
    # the adapter answers O after setting is_open: let that CR arrive before a test writes raw lines (a busy machine
    # once put it between the halves of a split frame)
    time.sleep(0.1)
    assert bus.recv(0.05) is None
    return bus


def _receive(bus: can.BusABC, n: int, seconds: float = 20.0) -> list[can.Message]:
    got, deadline = [], time.monotonic() + seconds
    while len(got) < n and time.monotonic() < deadline:
        msg = bus.recv(0.05)
        if msg is not None:
            got.append(msg)
    return got


def test_a_burst_arrives_whole_and_in_order_with_few_reads(adapter: SlcanServer) -> None:
    bus = _open(adapter)
    reads = 0
    read = bus.serialPortOrig.read

    def counting(size: int = 1) -> bytes:
        nonlocal reads
        reads += 1
        return read(size)

    bus.serialPortOrig.read = counting
    try:
        sent = _frames(3000)  # ~0.9 s of one Piper arm's feedback, in one write
        adapter._write(b"".join(encode_frame(m) for m in sent))
        got = _receive(bus, len(sent))
        assert [(m.arbitration_id, bytes(m.data)) for m in got] == [(m.arbitration_id, bytes(m.data)) for m in sent]
        # python-can's own reader calls read(1) once per byte (22 per frame): this one takes what the port holds
        assert reads < len(sent) // 4
    finally:
        bus.shutdown()


def test_a_line_split_across_writes_and_answers_between_frames(adapter: SlcanServer) -> None:
    bus = _open(adapter)
    try:
        adapter._write(b"t1232AB")  # half a frame ...
        assert bus.recv(0.05) is None
        adapter._write(b"CD\rz\r\at4561EE\r")  # ... its rest, a transmit ack, an error answer, a frame
        got = _receive(bus, 2, seconds=5)
        assert [(m.arbitration_id, bytes(m.data)) for m in got] == [(0x123, b"\xab\xcd"), (0x456, b"\xee")]
    finally:
        bus.shutdown()


def test_a_malformed_frame_line_is_dropped_not_made_a_short_message(adapter: SlcanServer) -> None:
    """python-can's parser makes "t1232AB" a 2-byte frame holding 1 byte; the host bus drops and counts it."""
    bus = _open(adapter)
    try:
        adapter._write(b"t1232AB\rt12X1FF\rt4561EE\r")
        got = _receive(bus, 1, seconds=5)
        assert [(m.arbitration_id, bytes(m.data)) for m in got] == [(0x456, b"\xee")]
        assert bus.malformed == 2
    finally:
        bus.shutdown()


def test_sends_reach_the_adapter(adapter: SlcanServer) -> None:
    bus = _open(adapter)
    try:
        for m in _frames(200):
            bus.send(m)
        got = [adapter.recv(2.0) for _ in range(200)]
        assert [g.arbitration_id for g in got if g is not None] == [m.arbitration_id for m in _frames(200)]
    finally:
        bus.shutdown()
