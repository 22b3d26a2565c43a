"""The transport on real python-can virtual buses: bounded sends, a listener that cannot die, error frames;
and the OpenCV camera source on a video file."""

from __future__ import annotations

import time
from pathlib import Path

import can
import cv2
import numpy as np
import pytest

from xr1cli.errors import HardwareError
from xr1cli.hardware.bus.transport import CAN_ERR_BUSOFF, Transport
from xr1cli.hardware.config import BusConfig
from xr1cli.hardware.robot.cameras import OpenCVCamera


@pytest.fixture
def pair(request):
    channel = f"transport-{request.node.name}"
    peer = can.Bus(interface="virtual", channel=channel, receive_own_messages=False, rx_queue_size=4)
    transport = Transport(BusConfig("virtual", channel, send_timeout=0.01))
    yield transport, peer
    transport.close()
    peer.shutdown()


def test_full_queue_fails_the_send_instead_of_blocking(pair) -> None:
    transport, _ = pair  # the peer never reads: its queue of 4 fills
    start = time.monotonic()
    results = [transport.send(0x01, bytes(8)) for _ in range(8)]
    assert results[:4] == [True] * 4 and results[4:] == [False] * 4
    assert time.monotonic() - start < 1.0  # 4 timeouts of 10 ms, not forever
    assert transport.health.send_failures == 4 and transport.health.dead


def test_listener_errors_do_not_kill_the_receive_thread(pair, monkeypatch) -> None:
    transport, peer = pair
    real = transport._on_frame
    calls = {"n": 0}

    def flaky(msg: can.Message) -> None:
        calls["n"] += 1
        if calls["n"] == 1:
            raise RuntimeError("a bug in a handler")
        real(msg)

    monkeypatch.setattr(transport, "_on_frame", flaky)
    peer.send(can.Message(arbitration_id=0x11, data=b"\x01", is_extended_id=False))
    peer.send(can.Message(arbitration_id=0x12, data=b"\x02", is_extended_id=False))
    msg = transport.recv(1.0)
    assert msg is not None and msg.arbitration_id == 0x12
    assert transport.health.listener_errors == 1


def test_error_frames_and_bus_off(pair) -> None:
    transport, peer = pair
    peer.send(can.Message(arbitration_id=0x04, is_error_frame=True, data=bytes(8)))
    peer.send(can.Message(arbitration_id=CAN_ERR_BUSOFF, is_error_frame=True, data=bytes(8)))
    peer.send(can.Message(arbitration_id=0x11, data=b"\x01", is_extended_id=False))
    assert transport.recv(1.0).arbitration_id == 0x11  # error frames are not data
    assert transport.health.error_frames == 2 and transport.health.bus_off
    assert transport.health.error_burst(1.0) == 2


def test_unknown_interface_is_a_hardware_error() -> None:
    with pytest.raises(HardwareError, match="cannot open CAN bus slcan:/dev/does-not-exist"):
        Transport(BusConfig("slcan", "/dev/does-not-exist"))


def test_opencv_camera_reads_a_video_source(tmp_path: Path) -> None:
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (64, 48))
    for _ in range(3):
        frame = np.zeros((48, 64, 3), np.uint8)
        frame[..., 2] = 200  # red in BGR
        writer.write(frame)
    writer.release()
    cam = OpenCVCamera("front", str(path), (24, 32))
    image = cam.read()
    assert image.shape == (24, 32, 3) and image[..., 0].mean() > 150 and image[..., 2].mean() < 50  # RGB
    cam.close()
    with pytest.raises(HardwareError, match="camera 'front': cannot open"):
        OpenCVCamera("front", str(tmp_path / "missing.avi"), (24, 32))
