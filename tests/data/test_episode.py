"""Episode round trip, through our reader and through a raw MCAP reader; crash behaviour of the writer."""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

from tests.data.synth import human_meta, images, robot_meta, trajectory
from xr1cli.data.episode import EpisodeWriter, decode_jpeg, read_episode
from xr1cli.errors import DataError


def _record(tmp_path, meta, n=25, seed=1):
    rng = np.random.default_rng(seed)
    dim = len(meta.state_names)
    states, actions = trajectory(n, dim, seed), trajectory(n, dim, seed + 1)
    imgs, poses = [], []
    with EpisodeWriter(tmp_path, meta, name="ep") as w:
        for i in range(n):
            img = images(rng, meta.cameras)
            pose = np.array([0.1 * i, 0.2, 0.3, np.cos(i / 10), 0.0, np.sin(i / 10), 0.0])
            w.add_step(img, states[i] if dim else None, actions[i] if dim else None, {"arm": pose} if dim else None)
            imgs.append(img)
            poses.append(pose)
        path = w.finish(success=True, note="ok")
    return path, states, actions, imgs, np.array(poses)


def test_round_trip(tmp_path):
    meta = robot_meta()
    path, states, actions, imgs, poses = _record(tmp_path, meta)
    assert path == tmp_path / "ep.mcap" and not (tmp_path / "ep.mcap.part").exists()
    ep = read_episode(path)
    assert ep.meta.success is True and ep.meta.n_frames == 25 and ep.meta.note == "ok"
    assert ep.meta.format_version == 1 and ep.meta.camera_roles == ("external", "wrist")
    assert (ep.meta.embodiment, ep.meta.task, ep.meta.instruction, ep.meta.seed, ep.meta.fps) == (
        meta.embodiment,
        meta.task,
        meta.instruction,
        meta.seed,
        meta.fps,
    )
    assert ep.meta.cameras == meta.cameras and ep.meta.state_names == meta.state_names
    np.testing.assert_array_equal(ep.timestamps, np.arange(25) / 20.0)
    assert ep.states.dtype == np.float64
    np.testing.assert_array_equal(ep.states, states)  # exact: JSON keeps float64 bit-identical
    np.testing.assert_array_equal(ep.actions, actions)
    np.testing.assert_allclose(ep.ee_poses["arm"], poses, atol=1e-12)
    for cam in meta.cameras:
        frames = ep.frames(cam)
        assert frames.shape == (25, 48, 64, 3) and frames.dtype == np.uint8
        ref = np.stack([im[cam] for im in imgs]).astype(float)
        assert np.abs(frames - ref).mean() < 3.0  # JPEG quality 90


def test_independent_raw_mcap_reader(tmp_path):
    """Decode the file with mcap.reader + protobuf/json only: the format is what docs/episodes.md says."""
    meta = robot_meta()
    path, states, actions, imgs, poses = _record(tmp_path, meta)
    with open(path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        assert header.profile == "xr1"
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        assert metadata["xr1.episode"]["embodiment"] == "ur5e"
        assert json.loads(metadata["xr1.episode"]["cameras"]) == ["front", "wrist"]
        assert float(metadata["xr1.episode"]["fps"]) == 20.0
        assert metadata["xr1.episode.result"] == {"success": "true", "n_frames": "25", "note": "ok"}
        summary = reader.get_summary()
        schemas = {ch.topic: summary.schemas[ch.schema_id] for ch in summary.channels.values()}
        assert schemas["/camera/front"].name == "foxglove.CompressedImage"
        assert schemas["/tf"].name == "foxglove.FrameTransforms"
        assert schemas["/state"].encoding == "jsonschema"
        rows: dict[str, list] = {}
        for _schema, channel, message in reader.iter_messages():
            rows.setdefault(channel.topic, []).append((message.log_time, message.data))
    state_msgs = [json.loads(d) for _, d in rows["/state"]]
    assert [m["frame"] for m in state_msgs] == list(range(25))
    np.testing.assert_array_equal(np.array([m["position"] for m in state_msgs]), states)
    np.testing.assert_array_equal(np.array([json.loads(d)["position"] for _, d in rows["/action"]]), actions)
    assert [t for t, _ in rows["/state"]] == [round(i * 1e9 / 20) for i in range(25)]
    assert state_msgs[3]["timestamp"] == {"sec": 0, "nsec": 150_000_000}
    img = CompressedImage.FromString(rows["/camera/wrist"][4][1])
    assert img.format == "jpeg" and img.frame_id == "wrist" and img.timestamp.ToNanoseconds() == 200_000_000
    assert np.abs(decode_jpeg(img.data).astype(float) - imgs[4]["wrist"]).mean() < 3.0
    tf = FrameTransforms.FromString(rows["/tf"][7][1]).transforms[0]
    assert (tf.parent_frame_id, tf.child_frame_id) == ("world", "arm/ee")
    assert tf.translation.x == pytest.approx(0.7) and tf.rotation.w == pytest.approx(np.cos(0.7))


def test_human_video_has_no_state(tmp_path):
    path, *_ = _record(tmp_path, human_meta())
    ep = read_episode(path)
    assert ep.meta.is_human_video and not ep.has_actions
    assert ep.states.shape == (25, 0) and ep.actions.shape == (25, 0) and ep.ee_poses == {}


def test_exception_keeps_valid_partial(tmp_path, caplog):
    meta = robot_meta()
    rng = np.random.default_rng(0)
    with caplog.at_level(logging.WARNING), pytest.raises(RuntimeError), EpisodeWriter(tmp_path, meta, name="e") as w:
        for i in range(30):
            w.add_step(images(rng, meta.cameras), np.zeros(7) + i, np.zeros(7))
        raise RuntimeError("operator pressed ctrl-c")
    part = tmp_path / "e.mcap.part"
    assert part.exists() and not (tmp_path / "e.mcap").exists()
    assert str(part) in caplog.text and "xr1 data recover" in caplog.text
    with pytest.raises(DataError, match="recover"):
        read_episode(part)


def test_discard_and_bad_steps(tmp_path):
    meta = robot_meta()
    rng = np.random.default_rng(0)
    w = EpisodeWriter(tmp_path, meta, name="d").open()
    with pytest.raises(DataError, match="NaN"):
        w.add_step(images(rng, meta.cameras), np.full(7, np.nan), np.zeros(7))
    with pytest.raises(DataError, match="values"):
        w.add_step(images(rng, meta.cameras), np.zeros(5), np.zeros(7))
    with pytest.raises(DataError, match="cameras"):
        w.add_step(images(rng, ("front",)), np.zeros(7), np.zeros(7))
    w.discard()
    assert list(tmp_path.iterdir()) == []


def test_add_observation(tmp_path):
    from xr1cli.robots.interface import Observation

    meta = robot_meta(cameras=("front",))
    rng = np.random.default_rng(0)
    with EpisodeWriter(tmp_path, meta) as w:
        for i in range(3):
            pose = np.array([0.4, 0.1 * i, 0.3, 1.0, 0.0, 0.0, 0.0])
            obs = Observation(images=images(rng, ("front",)), joint_positions=np.zeros(6) + i, gripper=np.array([0.5]),
                              timestamp=123.0 + i, ee_poses={"arm": pose})  # fmt: skip
            w.add_observation(obs, np.r_[obs.joint_positions, obs.gripper], np.zeros(7))
        path = w.finish(success=False)
    assert path.name.startswith("pick_place-ur5e-s3-")
    ep = read_episode(path)
    np.testing.assert_array_equal(ep.states[:, 0], [0, 1, 2])
    np.testing.assert_array_equal(ep.timestamps, [0, 0.05, 0.1])  # fixed i / fps, not the robot's clock
    assert ep.ee_poses["arm"][2, 1] == pytest.approx(0.2) and ep.meta.success is False


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    values=st.lists(st.floats(min_value=-1e300, max_value=1e300), min_size=3, max_size=3),
    fps=st.floats(min_value=0.5, max_value=1000.0),
)
def test_vectors_and_times_exact_for_any_float(tmp_path_factory, values, fps):
    meta = robot_meta(dim=3, cameras=("c",), fps=fps)
    out = tmp_path_factory.mktemp("h")
    with EpisodeWriter(out, meta, name="h") as w:
        for k in range(3):
            w.add_step({"c": np.zeros((8, 8, 3), np.uint8)}, np.array(values) * k, np.array(values[::-1]))
        path = w.finish(success=True)
    ep = read_episode(path)
    np.testing.assert_array_equal(ep.states[2], np.array(values) * 2)
    np.testing.assert_array_equal(ep.actions[0], values[::-1])
    assert ep.meta.fps == fps


def test_an_unknown_embodiment_fails_at_open_naming_the_robot_path(tmp_path):
    with pytest.raises(DataError, match=r"unknown embodiment 'spot'.*\$XR1_ROBOT_PATH"):
        EpisodeWriter(tmp_path, robot_meta(embodiment="spot"), name="x").open()
    assert not list(tmp_path.iterdir())  # nothing written
    EpisodeWriter(tmp_path, robot_meta(embodiment="spot"), name="y", require_robot=False).open().discard()


def test_ctrl_c_in_the_middle_of_a_frame_waits_for_the_frame(tmp_path, monkeypatch):
    """SIGINT between a frame's messages is held until the frame is whole: the episode finished after the
    KeyboardInterrupt has as many /state, /action and image messages as frames (a Ctrl-C once left one over)."""
    import os
    import signal

    from mcap.writer import Writer

    meta = robot_meta()
    rng = np.random.default_rng(0)
    dim = len(meta.state_names)
    real, calls = Writer.add_message, []

    def interrupting(self, *args, **kwargs):
        calls.append(1)
        real(self, *args, **kwargs)
        if len(calls) == 12:  # inside frame 2 or 3, between two of its messages
            os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(Writer, "add_message", interrupting)
    w = EpisodeWriter(tmp_path, meta, name="ep")
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # what a user's shell gives (the suite may not)
    try:
        with pytest.raises(KeyboardInterrupt):
            for _ in range(10):
                w.add_step(images(rng, meta.cameras), rng.normal(size=dim), rng.normal(size=dim))
    finally:
        signal.signal(signal.SIGINT, previous)
    frames = w.n_frames
    assert 1 < frames < 10
    path = w.finish(success=False, note="interrupted")
    e = read_episode(path)  # checks every stream's count against n_frames
    assert e.n_frames == frames and len(e.states) == len(e.actions) == frames
