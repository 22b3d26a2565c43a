"""Corrections from the expert (DAgger): ``xr1 record --teleop scripted --policy CKPT``.

Each trial resets to its seed; the policy drives for k control steps (k drawn from the trial's seed, uniformly
within ``--takeover-after A:B`` seconds); the scripted expert then takes over from the state the policy left
(:func:`xr1cli.teleop.takeover.expert_from_here`: recovery, then the plan from the keypoints read again) and its
steps are the episode: source ``correction``, the takeover step and the checkpoint in the metadata, every frame
labelled with the expert's phase. The policy's own steps are not written: they are the policy's actions, not
labels. A trial the policy solves before the takeover is not written; one the expert fails is discarded unless
``--keep-failed``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from xr1cli.data.episode import EpisodeWriter
from xr1cli.errors import UsageError
from xr1cli.robots.description import RobotDescription
from xr1cli.robots.scene import Episode
from xr1cli.sim.backend import SimRobot
from xr1cli.teleop.takeover import drive, expert_from_here
from xr1cli.teleop.trial import Outcome

SOURCE = "correction"
DEFAULT_CHUNKING = "guided:10"  # deploy's default (xr1cli.deploy.chunking), so the prefix is the policy as deployed
DEFAULT_ENGINE = "eager"
TAKEOVER_STREAM = 0x7A4E0  # mixed with the trial seed: the takeover draw is independent of the scene's streams

# [s] after reset, per task: windows over the first grasp (press_button: the press), where policies fail, and what
# follows it (docs/recording.md, "Corrections from the expert", has the expert's phase times they are set from and
# the shipped base's first grasp on pick_place: its gripper closed first at 1.9-2.3 s, beside the cube).
DEFAULT_TAKEOVER_S: dict[str, tuple[float, float]] = {
    "press_button": (1.0, 4.0),
    "pick_place": (1.5, 6.0),
    "stack": (1.5, 8.0),
    "open_drawer": (1.5, 6.0),
    "handover": (1.5, 12.0),
}
FALLBACK_TAKEOVER_S = (1.5, 6.0)  # a task added without its own entry


@dataclass(frozen=True)
class Takeover:
    """When the expert takes over: after k control steps, k uniform over [start, end] seconds at the control rate."""

    start: float  # [s]
    end: float  # [s]

    @classmethod
    def parse(cls, text: str) -> Takeover:
        """``A:B`` (seconds, 0 <= A <= B) or ``A`` (always after A seconds). Raises UsageError (one line)."""
        parts = text.split(":")
        try:
            values = [float(p) for p in parts]
        except ValueError:
            values = []
        if len(values) == 1:
            values *= 2
        if len(values) != 2 or not all(np.isfinite(values)) or not 0 <= values[0] <= values[1]:
            raise UsageError(f"expected A:B seconds with 0 <= A <= B (or one value A), got '{text}'")
        return cls(values[0], values[1])

    @classmethod
    def for_task(cls, task: str) -> Takeover:
        return cls(*DEFAULT_TAKEOVER_S.get(task, FALLBACK_TAKEOVER_S))

    def __str__(self) -> str:
        return f"{self.start:g}:{self.end:g}"

    def step(self, seed: int, control_hz: float) -> int:
        """The takeover step of the trial with ``seed``: the same seed gives the same step."""
        rng = np.random.default_rng([TAKEOVER_STREAM, seed])
        return int(rng.integers(round(self.start * control_hz), round(self.end * control_hz) + 1))


class CorrectionSession:
    """The trials of one ``xr1 record --policy`` session: a policy loaded once, the task's expert, the takeover.

    Args:
        sim: The simulation the trials run in (reset by the recorder before each trial).
        description: The embodiment.
        task: The task (one with a scripted expert).
        checkpoint: A stage-2 or stage-3 checkpoint folder trained on this robot.
        takeover: When the expert takes over.
        chunking: How the policy's chunks are executed (``xr1 deploy --chunking``).
        engine: What runs the network (``eager`` | ``onnx``).
        keep_failed: Keep the episodes the expert fails from the takeover state.
    """

    def __init__(
        self,
        sim: SimRobot,
        description: RobotDescription,
        task: str,
        checkpoint: Path,
        takeover: Takeover,
        chunking: str = DEFAULT_CHUNKING,
        engine: str = DEFAULT_ENGINE,
        keep_failed: bool = False,
    ) -> None:
        from xr1cli.deploy.sources import ChunkedPolicy
        from xr1cli.deploy.targets import reserve_core
        from xr1cli.experts import ExpertPolicy, make_expert
        from xr1cli.policy import Policy

        policy = Policy.from_checkpoint(checkpoint, engine=engine)
        if description.name not in policy.embodiment_names:
            raise UsageError(
                f"checkpoint {checkpoint} was not trained on robot '{description.name}'. "
                f"Valid: {', '.join(policy.embodiment_names)}"
            )
        reserve_core()  # rendering needs a core of its own beside the policy's inference (as in xr1 deploy)
        self.sim, self.description, self.checkpoint = sim, description, checkpoint
        self.takeover, self.chunking, self.keep_failed = takeover, chunking, keep_failed
        self.actor = ChunkedPolicy(policy, chunking, robot=description)  # the safety filter deploy applies
        self.expert = ExpertPolicy(description, make_expert(task))

    def takeover_step(self, seed: int) -> int:
        return self.takeover.step(seed, self.description.control_hz)

    def metadata(self, seed: int) -> dict[str, str]:
        """What a correction episode's metadata record carries beyond the common fields (docs/episodes.md)."""
        k = self.takeover_step(seed)
        return {
            "takeover_step": str(k),
            "takeover_s": f"{k / self.description.control_hz:g}",
            "policy": str(self.checkpoint.resolve()),
            "chunking": self.chunking,
        }

    def trial(self, writer: EpisodeWriter, episode: Episode) -> Outcome:
        """The policy's prefix (not written), then the expert from there (written, phase-labelled)."""
        seed = episode.seed or 0
        k = self.takeover_step(seed)
        obs = self.sim.observe()
        self.actor.reset(episode.instruction, seed, obs)
        solved, ran, stopped = drive(self.sim, self.actor.act, k)  # ran == k unless solved
        if solved:
            note = f"solved by the policy at step {ran}, before the takeover at step {k}"
            return Outcome(success=True, keep=False, note=note, solved_before_takeover=True)

        def write(obs, action, phase) -> None:  # noqa: ANN001
            writer.add_step(obs.images, obs.state(self.description), action, obs.ee_poses, phase=phase)

        success, _ = expert_from_here(self.sim, self.expert, seed, self.sim.max_steps, write)
        note = (
            f"the expert took over at step {k} ({k / self.description.control_hz:g} s) from {self.checkpoint.resolve()}"
        )
        if stopped:
            note += f"; the policy had stopped before ({stopped}) and the robot held"
        return Outcome(success=success, keep=success or self.keep_failed, note=note)


__all__ = ["DEFAULT_TAKEOVER_S", "SOURCE", "CorrectionSession", "Takeover"]
