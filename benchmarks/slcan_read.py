"""How many SLCAN frames per second the host can read: python-can's ``slcan`` bus against xr1's ``BufferedSlcanBus``.

The emulated adapter (``SlcanServer``, loopback TCP, the same ``socket://`` path a USB adapter's tty takes through
pyserial) writes N Piper feedback frames in one burst; the host reads them with ``recv`` until it has all of them.
Reported per reader, in one run and alternating: frames/s received and the host's CPU time per frame.
A Piper arm sends 17 feedback frames per 5 ms (3,400 frames/s); the Cobot Magic has two arms, one adapter each.

Run: ``.venv/bin/python benchmarks/slcan_read.py [--frames 20000] [--rounds 2]`` (``--smoke``: 200 frames, one
round: the test suite's check that the script still runs).
"""

from __future__ import annotations

import argparse
import threading
import time

import can
from can.interfaces.slcan import slcanBus

from xr1cli.hardware.bus.slcan import BufferedSlcanBus, SlcanServer, encode_frame

PIPER_FRAMES_PER_S = 17 * 200


def read_burst(reader: type[slcanBus], n: int) -> tuple[int, float, float]:
    """(frames received, frames/s, CPU microseconds per frame) for one burst of n frames."""
    server = SlcanServer(0)
    bus = reader(channel=server.url, bitrate=1_000_000, sleep_after_open=0.0)
    try:
        deadline = time.monotonic() + 5
        while not server.is_open and time.monotonic() < deadline:
            time.sleep(0.01)
        frames = [can.Message(arbitration_id=0x2A1 + i % 17, data=bytes(8), is_extended_id=False) for i in range(n)]
        blob = b"".join(encode_frame(m) for m in frames)
        wall, cpu = time.perf_counter(), time.process_time()
        threading.Thread(target=server._write, args=(blob,), daemon=True).start()
        got = 0
        while got < n and bus.recv(1.0) is not None:
            got += 1
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    finally:
        bus.shutdown()
        server.close()
    return got, got / wall, cpu / max(got, 1) * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=20_000)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--smoke", action="store_true", help="200 frames, one round: does it still run")
    a = ap.parse_args()
    if a.smoke:
        a.frames, a.rounds = 200, 1
    rates: dict[str, list[float]] = {}
    for _ in range(a.rounds):
        for reader in (slcanBus, BufferedSlcanBus):
            got, rate, us = read_burst(reader, a.frames)
            rates.setdefault(reader.__name__, []).append(rate)
            print(f"{reader.__name__:>17}: {got}/{a.frames} frames, {rate:9,.0f} frames/s, {us:6.1f} us CPU per frame")
    for name, r in rates.items():
        best = max(r)
        print(f"{name:>17}: best {best:,.0f} frames/s = {best / PIPER_FRAMES_PER_S:.2f} Piper arms' feedback")
    ratio = max(rates["BufferedSlcanBus"]) / max(rates["slcanBus"])
    print(f"BufferedSlcanBus / slcanBus: {ratio:.1f}x the frames per second")


if __name__ == "__main__":
    main()
