"""`xr1 data validate` is as strict as docs/episodes.md: each rule broken once, one line naming file and reason."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tests.cli.helpers import run_cli
from tests.data.raw_episode import rgb_jpeg, write_raw_episode
from xr1cli.data.dataset import validate_episode
from xr1cli.data.reader import inspect_episode, read_episode
from xr1cli.data.rules import jpeg_layout
from xr1cli.errors import DataError


def _png(i: int) -> bytes:
    return cv2.imencode(".png", np.full((8, 12, 3), 9 * i, np.uint8))[1].tobytes()


def _gray(i: int) -> bytes:
    return cv2.imencode(".jpg", np.full((8, 12), 9 * i, np.uint8))[1].tobytes()


def _sized(i: int) -> bytes:
    return rgb_jpeg(i, (8, 12) if i < 3 else (10, 12))


# name -> (how the file breaks a rule, what the one-line reason must say)
INVALID = {
    "png_as_jpeg": ({"image": _png}, "/camera/front frame 0 is labelled jpeg but holds PNG bytes"),
    "grayscale": ({"image": _gray}, "/camera/front frame 0: a grayscale JPEG; images are RGB (3 components)"),
    "mixed_sizes": ({"image": _sized}, "images have mismatched sizes (8, 12) (frame 0) and (10, 12) (frame 3)"),
    "frame_id": ({"frame_id": lambda c: "camera_link"}, "frame_id 'camera_link', expected the camera name 'front'"),
    "stamp": ({"stamp_offset_ns": 5_000_000}, "/state frame 0 message timestamp 5000000 ns != its log time 0 ns"),
    "publish": ({"publish_offset_ns": 7}, "frame 0 has publish time 7 ns != log time 0 ns"),
    "log_time": ({"log_offset_ns": lambda i: 2000 * (i == 2)}, "frame 2 has log time 200002000 ns, frame / fps is"),
    "tf_child": ({"tf_child": "gripper_link"}, "/tf frame 0 has a transform 'world' -> 'gripper_link'"),
    "no_schema": ({"state_schema": False}, "/state has no schema (expected jsonschema schema 'xr1.JointVector')"),
    "profile": ({"profile": ""}, "MCAP header profile is '', an episode's is 'xr1'"),
    "meta_after": ({"metadata_first": False}, "'xr1.episode' metadata is written after the messages"),
    "unchunked": ({"chunked": False}, "messages are not in chunks (indexed readers such as Foxglove's read 0"),
    "n_frames": ({"n": 20, "n_frames": 19}, "camera 'front' has 20 images, n_frames is 19"),
    "stray_camera": ({"extra_topic": "/camera/side"}, "topic '/camera/side' is not a camera of the metadata: front"),
}


def test_the_raw_writer_default_is_valid(tmp_path):
    path = write_raw_episode(tmp_path / "ok.mcap")
    meta = validate_episode(path, embodiment_check=False)
    assert meta.n_frames == 6 and read_episode(path).ee_poses["arm"].shape == (6, 7)
    r = run_cli("data", "validate", str(path), "--no-robot-check")
    assert r.code == 0 and "1 valid, 0 invalid" in r.out


@pytest.mark.parametrize("name", sorted(INVALID))
def test_each_invalid_case_fails_validate_with_one_line(tmp_path, name):
    kwargs, reason = INVALID[name]
    path = write_raw_episode(tmp_path / f"{name}.mcap", **kwargs)
    r = run_cli("data", "validate", str(tmp_path), "--no-robot-check")
    assert r.code == 1 and "Traceback" not in r.err
    lines = [line for line in r.err.splitlines() if line.startswith("invalid: ")]
    assert len(lines) == 1 and lines[0].startswith(f"invalid: {path}: "), r.err
    assert reason in lines[0], lines[0]


def test_other_topics_are_allowed_and_ignored(tmp_path):
    path = write_raw_episode(tmp_path / "diag.mcap", extra_topic="/diagnostics")
    assert validate_episode(path, embodiment_check=False).n_frames == 6


def test_frame_count_error_names_the_real_cause_everywhere(tmp_path):
    """n_frames 19 with 20 frames written: info, read and validate all name the count, not the log times."""
    path = write_raw_episode(tmp_path / "count.mcap", n=20, n_frames=19)
    for fn in (inspect_episode, read_episode, validate_episode):
        with pytest.raises(DataError, match="camera 'front' has 20 images, n_frames is 19"):
            fn(path)


def test_unchunked_file_names_the_fix_and_the_fix_works(tmp_path):
    path = write_raw_episode(tmp_path / "flat.mcap", chunked=False)
    with pytest.raises(DataError, match=r"rewrite it with `xr1 data recover .*flat.mcap`"):
        read_episode(path)
    r = run_cli("data", "recover", str(path))
    assert r.code == 0, r.err
    fixed = tmp_path / "flat.recovered.mcap"
    assert validate_episode(fixed, embodiment_check=False).n_frames == 6


def test_jpeg_layout_reads_the_frame_header():
    assert jpeg_layout(rgb_jpeg(0, (8, 12))) == (8, 12, 3)
    assert jpeg_layout(_gray(0))[2] == 1
    with pytest.raises(ValueError, match="PNG"):
        jpeg_layout(_png(0))
    with pytest.raises(ValueError, match="not JPEG"):
        jpeg_layout(b"hello")
