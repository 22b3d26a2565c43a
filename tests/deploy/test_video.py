"""Deploy videos for people: filmed apart from the policy, at a watchable size, with overlays."""

import json

import cv2
import numpy as np
import pytest

from xr1cli.deploy.evaluate import DeployConfig, evaluate
from xr1cli.deploy.sources import ExpertSource
from xr1cli.deploy.video import HOLD, compose
from xr1cli.robots.backends import make_robot
from xr1cli.sim.task_scene import SimScene

SEED = 100_000


class Watching(ExpertSource):
    """The scripted expert, keeping every observation image it is given (what a policy would see)."""

    def __init__(self):
        super().__init__()
        self.seen = []

    def predict(self, observation, guide=None):
        self.seen.append({k: v.copy() for k, v in observation.images.items()})
        return super().predict(observation)


def _run(tmp_path, filmed: bool):
    robot = make_robot("sim", "ur5e", task="press_button", camera_size=(48, 48), cameras=("front", "wrist"))
    source = Watching()
    config = DeployConfig(
        task="press_button", episodes=1, seed=SEED, out=tmp_path, chunking="replan:1",
        videos=1 if filmed else 0, video_height=240,
    )  # fmt: skip
    with robot:
        film = robot if filmed else None
        results = evaluate(robot, SimScene(robot), source, config, source_label="expert", backend="sim", film=film)
    return source.seen, results


def test_the_policy_sees_the_same_pixels_with_and_without_a_video(tmp_path):
    filmed, results = _run(tmp_path / "filmed", True)
    plain, _ = _run(tmp_path / "plain", False)
    assert len(filmed) == len(plain) > 10
    for a, b in zip(filmed, plain, strict=True):
        assert a.keys() == b.keys()
        for camera in a:
            assert a[camera].shape == (48, 48, 3)
            assert np.array_equal(a[camera], b[camera]), camera

    episode = results.episodes[0]
    assert episode.success
    video = tmp_path / "filmed" / episode.video
    assert json.loads((tmp_path / "filmed" / "results.json").read_text())["episodes"][0]["video"] == episode.video
    cap = cv2.VideoCapture(str(video))
    height, width = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)), int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
    frames = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    cap.release()
    assert height == 240  # the viewing camera's size, not the policy's 48 px
    assert width == 320 + 106  # 4:3, and a column of the policy's two views, 240 // 2 px each (even)
    # one frame per step, the state after the last action, held for HOLD seconds at the control rate (20 Hz)
    assert frames == episode.steps + round(HOLD * 20)


def test_without_a_scene_the_video_is_the_rollout_camera(tmp_path):
    robot = make_robot("sim", "ur5e", task="press_button", camera_size=(48, 48), cameras=("front",))
    config = DeployConfig(task="press_button", episodes=1, seed=SEED, out=tmp_path, chunking="replan:1", videos=1)
    with robot:
        results = evaluate(robot, SimScene(robot), ExpertSource(), config, source_label="expert", backend="sim")
    cap = cv2.VideoCapture(str(tmp_path / results.episodes[0].video))
    assert int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)) == 48
    cap.release()


def _bands(frame, h):
    band = max(24, h // 14)
    return frame[:band], frame[h - band :]


def test_a_frame_shows_the_overlays_and_the_policy_views_enlarged():
    h, w = 240, 320
    image = np.full((h, w, 3), 200, np.uint8)
    view = np.zeros((4, 4, 3), np.uint8)
    view[:2, :2] = (255, 0, 0)  # one red quadrant: enlarged without smoothing, it stays a red block
    frame = compose(image, {"front": view}, "press the red button", 3, 200, 0.15, ("SUCCESS", (60, 220, 90)))
    assert frame.shape == (h, w + w // 3 // 2 * 2, 3)
    column = frame[:, w:]
    side = column.shape[1]
    assert tuple(column[side // 4 + 10, side // 4]) == (255, 0, 0)  # below the label, inside the red block
    assert tuple(column[3 * side // 4, 3 * side // 4]) == (0, 0, 0)
    top, bottom = _bands(frame[:, :w], h)
    assert (top != 200).any() and (bottom != 200).any()  # the instruction, the step and the outcome are drawn
    green = (bottom[..., 1] > 150) & (bottom[..., 0] < 120)
    assert green[:, w // 2 :].any() and not green[:, : w // 4].any()  # SUCCESS on the right, in green


@pytest.mark.parametrize(("success", "stopped_by", "label"), [(False, None, "FAILED"), (None, None, "not measured")])
def test_the_outcome_says_what_happened(success, stopped_by, label):
    from xr1cli.deploy.video import _outcome

    assert label in _outcome(success, stopped_by)[0]
    assert _outcome(False, "safety: limit")[0] == "STOPPED (safety: limit)"
