"""Closed-loop evaluation: N seeded episodes of a chunk source on a robot in a scene, with results, rollouts, videos.

Everything reaches the robot through the one robot interface and one safety filter per run
(:class:`xr1cli.robots.safety.ActionFilter`, applied once to every command), and everything about the task comes
from the scene (:mod:`xr1cli.robots.scene`), so the same code evaluates in simulation, on emulated CAN motors and
on a real robot. results.json is written here, and only here: after every episode.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from xr1cli.data.meta import EpisodeMeta
from xr1cli.data.writer import EpisodeWriter
from xr1cli.deploy.chunking import DEFAULT_CHUNKING, ChunkSpec
from xr1cli.deploy.loop import EpisodeOutcome, LoopTiming, StepRecord, failed, run_episode
from xr1cli.deploy.results import DeployResults, EpisodeResult, append_log
from xr1cli.deploy.sources import ChunkSource
from xr1cli.deploy.video import VIDEO_HEIGHT, Filmable, RolloutFilm
from xr1cli.errors import RobotTripped
from xr1cli.robots.interface import Observation, Robot
from xr1cli.robots.safety import ActionFilter
from xr1cli.robots.scene import Episode, Scene

# Evaluation seeds start here by default; `xr1 record` starts at 0. The two ranges never meet in normal use, and
# deploy refuses seeds that a checkpoint's training data used (see xr1cli.cli.deploy).
DEFAULT_EVAL_SEED = 100_000
# Two blocks of evaluation seeds (docs/deploy.md, "Evaluation seeds"): defaults, budgets and recipes are chosen on
# the choosing block (the default above, 100000..); results are reported on the reporting block, which nothing
# is chosen on.
CHOOSING_EVAL_SEED = DEFAULT_EVAL_SEED
REPORTING_EVAL_SEED = 200_000


@dataclass(frozen=True)
class DeployConfig:
    task: str
    episodes: int
    seed: int
    out: Path
    chunking: str = DEFAULT_CHUNKING
    perturb: tuple[str, ...] = ()
    realtime: bool = False
    videos: int = 3  # MP4s of the first episodes
    video_camera: str | None = None  # default: the robot's first external camera
    video_height: int = VIDEO_HEIGHT  # [px] of a filmed video (4:3), whatever the policy's camera size
    save_rollouts: bool = True
    max_step: float | None = None  # extra per-step joint-change cap [rad]; default: the velocity limits
    sampling: dict[str, Any] | None = None  # a policy's Sampling.to_json() (recorded in results.json; None: an expert)
    engine: str | None = None  # the policy's inference engine (recorded in results.json; None: an expert)


def evaluate(
    robot: Robot,
    scene: Scene,
    source: ChunkSource,
    config: DeployConfig,
    *,
    source_label: str,
    backend: str,
    on_episode: Callable[[EpisodeResult], None] | None = None,
    film: Filmable | None = None,
) -> DeployResults:
    """Run ``config.episodes`` episodes on seeds ``config.seed, config.seed + 1, …`` and write results.json.

    Args:
        robot: A connected robot.
        scene: The episodes' oracle: each reset gives the instruction, step limit and keypoints of its seed.
        film: The MuJoCo world behind ``robot`` (a ``SimRobot``): videos are then filmed from it at
            ``config.video_height`` (:mod:`xr1cli.deploy.video`). Without it, a video is the rollout's own camera
            frames, at the policy's camera size.
    """
    config.out.mkdir(parents=True, exist_ok=True)
    rollouts = config.out / "rollouts"
    description = robot.description
    results = DeployResults(
        robot=description.name,
        task=config.task,
        backend=backend,
        source=source_label,
        chunking=config.chunking,
        sampling=config.sampling,
        engine=config.engine,
        perturb=list(config.perturb),
        instruction_mode="seeded paraphrase",
    )
    safety = ActionFilter.for_robot(robot, max_step=config.max_step)  # the run's one filter
    spec = ChunkSpec.parse(config.chunking, source.chunk)
    for i in range(config.episodes):
        seed = config.seed + i
        episode = scene.reset(seed)
        observation = robot.observe()
        source.start(robot, scene, episode, observation)
        strategy = spec.build(source.predict)
        safety.reset(observation.state(description))
        # An episode needs a camera: a robot run without rendering records no rollouts.
        recordable = config.save_rollouts and bool(robot.observation_space.cameras)
        writer = _writer(robot, config, episode, rollouts) if recordable else None
        reach = ReachTracker(episode.keypoints)
        filming = _film(film, robot, config, episode) if i < config.videos else None
        steps = [0]

        def record(
            step: StepRecord,
            writer: EpisodeWriter | None = writer,
            reach: ReachTracker = reach,
            filming: RolloutFilm | None = filming,
            steps: list[int] = steps,
        ) -> None:
            steps[0] += 1
            reach.update(step.observation)
            if filming is not None:
                filming.add(step.observation)
            if writer is not None:
                obs = step.observation
                writer.add_step(obs.images, obs.state(description), step.action, obs.ee_poses)

        tripped: RobotTripped | None = None
        try:
            outcome = run_episode(
                robot,
                strategy.next_action,
                episode.max_steps,
                first_observation=observation,
                safety=safety,
                scene=scene,
                on_step=record,
                realtime=config.realtime,
            )
        except RobotTripped as e:  # the robot tripped (hardware): record the episode, then stop the evaluation
            tripped = e
            outcome = EpisodeOutcome(failed(scene), steps[0], LoopTiming(robot.control_period), f"trip: {e.reason}")
        strategy.reset()
        result = EpisodeResult(seed, outcome.success, outcome.steps, outcome.stopped_by, outcome.timing.summary())
        result.reach_mm = reach.closest_mm
        if filming is not None:
            result.video = str(filming.finish(outcome.success, outcome.stopped_by).relative_to(config.out))
        if writer is not None:
            path = writer.finish(success=bool(outcome.success), note=outcome.stopped_by or "")
            result.episode = str(path.relative_to(config.out))
            if i < config.videos and filming is None:
                result.video = _video(path, config, robot)
        if tripped is not None:
            result.trip = tripped.record
            append_log(config.out, tripped.log_line)
        results.episodes.append(result)
        results.write(config.out)  # after every episode: an interrupted evaluation keeps what it measured
        if tripped is not None:
            raise tripped
        if on_episode is not None:
            on_episode(result)
    return results


class ReachTracker:
    """The closest any end-effector comes to the task's first keypoint as placed at reset, in [mm].

    A continuous companion to the binary success: two policies that both fail may still differ by how near they
    get to the object (docs/deploy.md). A scene without keypoints (real hardware) measures nothing."""

    def __init__(self, points: dict[str, np.ndarray]) -> None:
        self.target = np.asarray(next(iter(points.values()))[:3], float) if points else None
        self.closest: float | None = None

    def update(self, observation: Observation) -> None:
        if self.target is None or not observation.ee_poses:
            return
        d = min(float(np.linalg.norm(np.asarray(p[:3]) - self.target)) for p in observation.ee_poses.values())
        self.closest = d if self.closest is None else min(self.closest, d)

    @property
    def closest_mm(self) -> float | None:
        return None if self.closest is None else round(1000.0 * self.closest, 1)


def _writer(robot: Robot, config: DeployConfig, episode: Episode, folder: Path) -> EpisodeWriter:
    d = robot.description
    seed = episode.seed
    meta = EpisodeMeta(
        embodiment=d.name,
        task=config.task,
        instruction=episode.instruction,
        seed=seed,
        fps=d.control_hz,
        source="policy",
        cameras=tuple(robot.observation_space.cameras),
        state_names=d.state_names,
        action_names=d.action_names,
    )
    return EpisodeWriter(folder, meta, name=f"{config.task}-{d.name}-s{seed}").open()


def _film(world: Filmable | None, robot: Robot, config: DeployConfig, episode: Episode) -> RolloutFilm | None:
    """The video of one episode filmed from the world's viewing camera (None without a MuJoCo world)."""
    if world is None:
        return None
    d = robot.description
    camera = config.video_camera or _external_camera(robot, [c.name for c in d.cameras])
    if camera is None:
        return None
    h = config.video_height
    return RolloutFilm(
        world,
        config.out / "videos" / f"{config.task}-{d.name}-s{episode.seed}-{camera}.mp4",
        camera=camera,
        fps=d.control_hz,
        instruction=episode.instruction,
        max_steps=episode.max_steps,
        height=h,
        width=(h * 4 // 3) // 2 * 2,  # 4:3, even for the codec
    )


def _external_camera(robot: Robot, cameras: list[str]) -> str | None:
    """The robot's first external camera among ``cameras``, else the first of them."""
    external = [c.name for c in robot.description.cameras if c.role == "external" and c.name in cameras]
    return external[0] if external else (cameras[0] if cameras else None)


def _video(episode: Path, config: DeployConfig, robot: Robot) -> str | None:
    from xr1cli.data.video import export_video

    cameras = list(robot.observation_space.cameras)
    if not cameras:
        return None
    camera = config.video_camera or _external_camera(robot, cameras)
    out = config.out / "videos" / f"{episode.stem}-{camera}.mp4"
    export_video(episode, camera, out)
    return str(out.relative_to(config.out))


def success_summary(results: DeployResults) -> str:
    agg = results.aggregate()
    lo, hi = agg["ci95"]
    return f"{agg['successes']}/{agg['episodes']} = {100 * agg['success_rate']:.0f} % (95 % CI {100 * lo:.0f}–{100 * hi:.0f} %)"


__all__ = [
    "CHOOSING_EVAL_SEED",
    "DEFAULT_EVAL_SEED",
    "REPORTING_EVAL_SEED",
    "DeployConfig",
    "evaluate",
    "success_summary",
]
