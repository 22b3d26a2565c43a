"""Phase labels (``/phase``): written per frame by scripted recording, read back, salvaged, and turned into
per-window (task, phase) labels; episodes without them keep loading with the phase unknown."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from tests.data.test_golden import GOLDEN
from xr1cli.data import schemas
from xr1cli.data.dataset import index_dataset, validate_episode
from xr1cli.data.episode import EpisodeMeta, EpisodeWriter, read_episode
from xr1cli.data.recover import recover_episode
from xr1cli.data.windows import WindowConfig, WindowDataset
from xr1cli.errors import DataError
from xr1cli.experts import ExpertPolicy, make_expert
from xr1cli.robots.description import load_robot
from xr1cli.teleop.recorder import RecordConfig, record

NAMES = ("j1", "j2", "j3", "j4", "j5", "j6", "gripper")
WINDOW = WindowConfig(chunk=4, frame_gap_s=0.1, image_size=(16, 16), max_cameras=2)  # 2 frames at 20 fps


def _meta(task: str = "pick_place", seed: int = 0) -> EpisodeMeta:
    return EpisodeMeta(
        embodiment="ur5e",
        task=task,
        instruction="do it",
        seed=seed,
        fps=20.0,
        source="scripted",
        cameras=("front",),
        state_names=NAMES,
        action_names=NAMES,
    )


def _write(out: Path, name: str, phases: list[str | None], task: str = "pick_place", finish: bool = True) -> Path:
    img = np.full((16, 16, 3), 90, np.uint8)
    w = EpisodeWriter(out, _meta(task), name=name, chunk_seconds=0.1)
    with w:
        for i, p in enumerate(phases):
            w.add_step({"front": img}, np.full(7, 0.1 * i), np.full(7, 0.1 * i + 0.05), phase=p)
        if finish:
            return w.finish(success=True)
    return w.partial_path


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> Path:
    """One real scripted press_button episode."""
    out = tmp_path_factory.mktemp("rec")
    cfg = RecordConfig(robot="ur5e", task="press_button", teleop="scripted", episodes=1, out=out, camera_size=32)
    summary = record(cfg)
    assert len(summary.kept) == 1
    return summary.kept[0]


def test_scripted_recording_labels_every_frame_with_the_expert_segment(recorded: Path) -> None:
    path = recorded
    ep = read_episode(path)
    assert len(ep.phases) == ep.n_frames > 20
    # frame i carries the segment of the expert's i-th scheduled step (re-planned from the same seed)
    steps = [name for _, _, name in _schedule(ep.meta.seed)]
    expected = steps[: ep.n_frames] + [steps[-1]] * max(0, ep.n_frames - len(steps))
    assert ep.phases == expected
    assert {"touch", "press", "release"} <= set(ep.phases)
    # the index sees the labels from the summary alone; windows take the phase of their first frame
    index = index_dataset(path.parent)
    assert index.episodes[0].has_phases and index.summary()["phase_labelled"] == 1
    ds = WindowDataset(path.parent, WindowConfig(image_size=(16, 16)))
    task, phase = ds.labels()
    assert task == ["press_button"] * ep.n_frames and phase == ep.phases
    assert validate_episode(path).n_frames == ep.n_frames


def _schedule(seed: int) -> list:
    """The expert's step schedule for the scene of ``seed``, as the recorder planned it."""
    from xr1cli.sim.backend import SimRobot

    description = load_robot("ur5e")
    with SimRobot(description, task="press_button", camera_size=(32, 32)) as sim:
        obs = sim.reset(seed)
        policy = ExpertPolicy(description, make_expert("press_button"))
        policy.reset(obs, sim.keypoints(), seed)
        return policy.schedule


def test_phase_labels_round_trip_through_the_mcap_file(tmp_path: Path) -> None:
    phases = ["reach", "reach", "grasp", "grasp", "grasp", "lift"]
    path = _write(tmp_path, "labelled", phases)
    assert read_episode(path).phases == phases
    assert read_episode(path, images=False).phases == phases
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    channel = next(c for c in summary.channels.values() if c.topic == schemas.PHASE_TOPIC)
    assert channel.message_encoding == "json"
    assert summary.schemas[channel.schema_id].name == schemas.PHASE_SCHEMA_NAME


def test_episodes_without_phases_still_load_with_the_phase_unknown(tmp_path: Path) -> None:
    path = _write(tmp_path, "old", [None] * 6)
    ep = read_episode(path)
    assert ep.phases == [] and ep.n_frames == 6
    with open(path, "rb") as f:
        assert all(c.topic != schemas.PHASE_TOPIC for c in make_reader(f).get_summary().channels.values())
    assert read_episode(GOLDEN).phases == []  # the committed version-1 file, written before phases existed
    _write(tmp_path, "new", ["a"] * 3 + ["b"] * 3, task="stack")
    ds = WindowDataset(tmp_path, WINDOW)
    task, phase = ds.labels()
    by_episode = {ds.episodes[int(e)].info.path.name: [] for e in ds.samples[:, 0]}
    for (e, _), t, p in zip(ds.samples, task, phase, strict=True):
        by_episode[ds.episodes[int(e)].info.path.name].append((t, p))
    assert by_episode["old.mcap"] == [("pick_place", "")] * 6
    assert by_episode["new.mcap"] == [("stack", "a")] * 3 + [("stack", "b")] * 3
    assert index_dataset(tmp_path).summary()["phase_labelled"] == 1


@pytest.mark.parametrize(
    ("phases", "needle"),
    [(["a", None], "changed shape"), ([None, "a"], "changed shape"), (["a", 3], "must be a string")],
)
def test_phases_are_given_on_every_frame_or_on_none(tmp_path: Path, phases: list, needle: str) -> None:
    with pytest.raises(DataError, match=needle):
        _write(tmp_path, "mixed", phases)


def test_recovery_keeps_the_phase_labels(tmp_path: Path) -> None:
    phases = [f"p{i // 4}" for i in range(12)]
    part = _write(tmp_path, "crashed", phases, finish=False)
    rec = recover_episode(part)
    ep = read_episode(rec.path)
    assert ep.phases == phases[: ep.n_frames] and ep.n_frames == rec.n_frames > 0
