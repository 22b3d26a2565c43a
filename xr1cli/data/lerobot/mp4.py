"""Camera streams as MP4 through PyAV (its wheels bundle FFmpeg: AV1 via libsvtav1/dav1d, H.264 via libx264).

Frame k of a file written here has presentation time k / fps [s] exactly; LeRobot v3 puts many episodes in one
file, an episode starting at its ``from_timestamp``. Reading matches each wanted time to a decoded frame within
``TOLERANCE_S`` (LeRobot's own tolerance), so a missing or shifted frame is an error, never a silent neighbour.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from fractions import Fraction
from pathlib import Path

import cv2
import numpy as np

from xr1cli.errors import DataError

TOLERANCE_S = 1e-4
# codec -> (PyAV encoder, options). gop 2 as LeRobot encodes: any frame decodes after at most one other.
CODECS: dict[str, tuple[str, dict[str, str]]] = {
    "av1": ("libsvtav1", {"preset": "12", "crf": "30"}),
    "h264": ("libx264", {"preset": "ultrafast", "crf": "23"}),
}
GOP = 2
# SVT-AV1 prints its configuration to stderr for every stream unless told otherwise (1 = errors only).
os.environ.setdefault("SVT_LOG", "1")


class Mp4Writer:
    """One video stream, frames appended in order; frame k shows at k / fps [s]."""

    def __init__(self, path: Path, fps: int, height: int, width: int, codec: str = "av1") -> None:
        import av

        if codec not in CODECS:
            raise DataError(f"unknown video codec '{codec}'. Valid: {', '.join(CODECS)}")
        if height % 2 or width % 2:
            raise DataError(f"{path}: {height}x{width} images: yuv420p video needs an even height and width")
        encoder, options = CODECS[codec]
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.n_frames = 0
        self.codec = codec
        self._container = av.open(str(path), "w", format="mp4")
        self._stream = self._container.add_stream(encoder, rate=fps, options=dict(options))
        self._stream.width, self._stream.height, self._stream.pix_fmt = width, height, "yuv420p"
        self._stream.codec_context.gop_size = GOP
        self._stream.codec_context.time_base = Fraction(1, fps)
        self._shape = (height, width, 3)

    def add(self, frame: np.ndarray) -> None:
        """Append one (H, W, 3) uint8 RGB frame."""
        import av

        if frame.shape != self._shape:
            raise DataError(f"{self.path}: frame {self.n_frames} is {frame.shape}, the stream is {self._shape}")
        # OpenCV's RGB -> I420 (BT.601, limited range: what FFmpeg assumes for untagged yuv420p) is ~2x faster
        # than PyAV's reformat, which is half the cost of encoding a 96x96 frame.
        yuv = cv2.cvtColor(frame, cv2.COLOR_RGB2YUV_I420)  # (H * 3/2, W): Y, then U and V planes
        h, w = self._shape[:2]
        vf = av.VideoFrame(w, h, "yuv420p")
        if vf.planes[0].line_size == w and vf.planes[1].line_size == w // 2:  # unpadded planes: copy straight in
            vf.planes[0].update(yuv[:h])
            vf.planes[1].update(yuv[h : h + h // 4])
            vf.planes[2].update(yuv[h + h // 4 :])
        else:
            vf = av.VideoFrame.from_ndarray(yuv, format="yuv420p")
        vf.pts = self.n_frames
        for packet in self._stream.encode(vf):
            self._container.mux(packet)
        self.n_frames += 1

    def size(self) -> int:
        """Bytes written so far [B]."""
        return self.path.stat().st_size if self.path.exists() else 0

    def close(self) -> None:
        for packet in self._stream.encode():
            self._container.mux(packet)
        self._container.close()


def _frames(path: Path) -> Iterator[tuple[float, np.ndarray]]:
    """(presentation time [s], (H, W, 3) uint8 RGB) of every frame, in order."""
    import av

    try:
        container = av.open(str(path))
    except (av.FFmpegError, OSError) as e:
        raise DataError(f"{path}: not a readable video ({type(e).__name__}: {e})") from None
    with container:
        if not container.streams.video:
            raise DataError(f"{path}: no video stream")
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        try:
            for frame in container.decode(stream):
                yield float(frame.time), frame.to_ndarray(format="rgb24")
        except av.FFmpegError as e:
            raise DataError(f"{path}: video data is damaged ({type(e).__name__}: {e})") from None


class FrameCursor:
    """Frames of one video file at wanted times, decoding forward only (reopening if asked for earlier times)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._it: Iterator[tuple[float, np.ndarray]] | None = None
        self._next: tuple[float, np.ndarray] | None = None

    def take(self, times: np.ndarray) -> list[np.ndarray]:
        """The frame shown at each of ``times`` [s] (ascending), each within ``TOLERANCE_S``."""
        if not self.path.is_file():
            raise DataError(f"{self.path}: missing video file")
        if self._it is None or (self._next is not None and times[0] < self._next[0] - TOLERANCE_S):
            self._it, self._next = _frames(self.path), None
        out = []
        for t in times:
            while self._next is None or self._next[0] < t - TOLERANCE_S:
                self._next = next(self._it, None)
                if self._next is None:
                    raise DataError(f"{self.path}: the video ends before t = {t:.4f} s")
            if self._next[0] > t + TOLERANCE_S:
                raise DataError(f"{self.path}: no frame at t = {t:.4f} s (the next is at {self._next[0]:.4f} s)")
            out.append(self._next[1])
        return out
