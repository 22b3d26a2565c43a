"""Recording sessions: one episode per trial, seeds S, S+1, …, written through :class:`EpisodeWriter`.

A trial steps the simulation at the embodiment's control rate; frame i gets timestamp i / control_hz (the
writer's fixed clock), whatever the wall clock did. A scripted trial runs the task's expert to the end of its plan
(or the task's time limit) and labels every frame with the expert's segment (``/phase``); a keyboard trial runs
until the operator saves, discards or quits; a leader-arm trial (:mod:`xr1cli.teleop.leader`) follows the leader
arms read from their CAN buses (or emulated ones replaying the expert) until the time limit or the task is done.

Interrupting (Ctrl-C) never loses a completed episode: those are renamed into place as each one finishes. The
episode in progress is kept or discarded as ``on_interrupt`` decides (asks on a TTY; keeps it otherwise).

A write that fails (disk full, permission denied, ...) ends the session with one StorageError line that says
what was kept: the complete episodes, and the partial one with the command that recovers it.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from xr1cli.data.episode import EpisodeMeta, EpisodeWriter
from xr1cli.errors import HardwareError, StorageError, UsageError, unknown_choice
from xr1cli.robots.description import RobotDescription, load_robot
from xr1cli.teleop.trial import Outcome

if TYPE_CHECKING:
    from xr1cli.hardware.config import HardwareDescription
    from xr1cli.sim.backend import SimRobot
    from xr1cli.teleop.experts.policy import ExpertPolicy

TELEOPS = ("keyboard", "scripted", "leader")


@dataclass(frozen=True)
class RecordConfig:
    """What ``xr1 record`` asks for."""

    robot: str
    task: str
    teleop: str  # "keyboard" | "scripted" | "leader"
    episodes: int
    out: Path
    seed: int = 0
    keep_failed: bool = False  # scripted only: teleop episodes are kept unless discarded
    camera_size: int = 96  # [px] square images
    perturb: tuple[str, ...] = ()
    preview: Path | None = None  # keyboard only: PNG refreshed a few times a second (default OUT/preview.png)
    emulate: bool = False  # leader only: emulated leader arms replay the task's scripted expert
    hardware: Path | None = None  # leader only: the hardware.toml with the [[leaders]] (default the robot's)


@dataclass
class RecordSummary:
    trials: int = 0
    kept: list[Path] = field(default_factory=list)
    succeeded: int = 0  # kept episodes whose task succeeded
    discarded: int = 0
    interrupted: bool = False
    fault: str = ""  # the hardware fault (one line) that ended the session, if one did


# Progress callback: (trials done, episodes kept, trials asked for).
Progress = Callable[[int, int, int], None]
# Asked when Ctrl-C hits a trial in progress: True = keep (finish) it, False = discard it.
InterruptChoice = Callable[[], bool]


def validate(config: RecordConfig) -> RobotDescription:
    """Check the request before anything is built; one-line UsageErrors naming the valid choices."""
    from xr1cli.sim.perturb import get_perturbations
    from xr1cli.sim.tasks import get_task, require_supported
    from xr1cli.teleop.experts import EXPERTS

    if config.teleop not in TELEOPS:
        raise unknown_choice("teleop", config.teleop, TELEOPS)
    description = load_robot(config.robot)
    require_supported(description, get_task(config.task))
    if (config.teleop == "scripted" or config.emulate) and config.task not in EXPERTS:
        raise unknown_choice("task with a scripted expert", config.task, EXPERTS)
    if config.teleop != "leader" and (config.emulate or config.hardware is not None):
        raise UsageError("--emulate and --hardware are for --teleop leader")
    if config.episodes < 1:
        raise UsageError(f"--episodes must be at least 1, got {config.episodes}")
    if not 16 <= config.camera_size <= 1024:
        raise UsageError(f"--camera-size must be within 16..1024 [px], got {config.camera_size}")
    if config.seed < 0:
        raise UsageError(f"--seed must be non-negative, got {config.seed}")
    get_perturbations(config.perturb)
    if config.out.exists() and not config.out.is_dir():
        raise UsageError(f"--out {config.out} exists and is not a folder")
    if config.teleop == "leader":
        leader_hardware(description, config.hardware)
    return description


def leader_hardware(description: RobotDescription, path: Path | None) -> HardwareDescription:
    """The hardware description with the leaders; HardwareError (one line) when it has none."""
    from xr1cli.hardware.config import load_hardware

    hardware = load_hardware(description, path)
    if not hardware.leaders:
        raise HardwareError(
            f"{hardware.path} describes no leader arms ([[leaders]], docs/piper.md); --teleop leader needs them"
        )
    return hardware


def make_meta(description: RobotDescription, sim: SimRobot, task: str, seed: int, source: str) -> EpisodeMeta:
    return EpisodeMeta(
        embodiment=description.name,
        task=task,
        instruction=sim.instruction,
        seed=seed,
        fps=description.control_hz,
        source=source,
        cameras=tuple(sim.cameras),
        state_names=description.action_names,
        action_names=description.action_names,
    )


def record(
    config: RecordConfig,
    progress: Progress | None = None,
    on_interrupt: InterruptChoice | None = None,
) -> RecordSummary:
    """Record ``config.episodes`` trials; return what was kept. See the module docstring."""
    from xr1cli.sim.backend import SimRobot

    description = validate(config)
    sim = SimRobot(
        description,
        task=config.task,
        camera_size=(config.camera_size, config.camera_size),
        perturb=config.perturb,
    )
    stack = contextlib.ExitStack()
    if config.teleop == "scripted":
        from xr1cli.teleop.experts import ExpertPolicy, make_expert

        policy = ExpertPolicy(description, make_expert(config.task))

        def trial(writer: EpisodeWriter, seed: int) -> Outcome:
            success = scripted_trial(sim, policy, writer, seed)
            return Outcome(success=success, keep=success or config.keep_failed)
    elif config.teleop == "leader":
        from xr1cli.teleop.leader import EmulatedLeaders, LeaderSession

        hardware = leader_hardware(description, config.hardware)
        emulated = EmulatedLeaders(hardware.leaders, config.task) if config.emulate else None
        trial = stack.enter_context(LeaderSession(sim, hardware, emulated)).trial
    else:
        from xr1cli.teleop.keyboard import KeyboardSession

        trial = KeyboardSession(sim, preview=config.preview or config.out / "preview.png").trial

    summary = RecordSummary()
    with stack, sim:
        for i in range(config.episodes):
            seed = config.seed + i
            writer: EpisodeWriter | None = None
            try:
                sim.reset(seed)
                writer = EpisodeWriter(config.out, make_meta(description, sim, config.task, seed, _source(config)))
                with writer:
                    try:
                        outcome = trial(writer, seed)
                    except KeyboardInterrupt:
                        summary.interrupted = True
                        keep = on_interrupt() if on_interrupt is not None else True
                        _close(writer, summary, Outcome(bool(sim.success()), keep, quit=True, note="interrupted"))
                        break
                    summary.trials += 1
                    _close(writer, summary, outcome)
            except KeyboardInterrupt:  # between trials: nothing in progress to keep
                summary.interrupted = True
                break
            except StorageError as e:
                raise StorageError(f"{e}; {_kept(summary, config.out, writer)}") from None
            if progress is not None:
                progress(summary.trials, len(summary.kept), config.episodes)
            if outcome.fault:
                summary.fault = outcome.fault
                break
            if outcome.quit:
                break
    return summary


def _kept(summary: RecordSummary, out: Path, writer: EpisodeWriter | None) -> str:
    """What a failed write left: '3 complete episodes kept in OUT; the partial one is ...; recover it with ...'."""
    n = len(summary.kept)
    text = f"{n} complete episode{'' if n == 1 else 's'} kept in {out}"
    if writer is not None and writer.durable_frames > 0 and writer.partial_path.is_file():
        part = writer.partial_path
        text += (
            f"; the partial one is {part} ({writer.durable_frames} frames on disk);"
            f" recover it with `xr1 data recover {part}`"
        )
    return text


def _source(config: RecordConfig) -> str:  # leader teleop is teleoperation like the keyboard's
    return "scripted" if config.teleop == "scripted" else "teleop"


def _close(writer: EpisodeWriter, summary: RecordSummary, outcome: Outcome) -> None:
    if outcome.keep and writer.n_frames > 0:
        summary.kept.append(writer.finish(success=outcome.success, note=outcome.note))
        summary.succeeded += int(outcome.success)
    else:
        writer.discard()
        summary.discarded += 1


def scripted_trial(sim: SimRobot, policy: ExpertPolicy, writer: EpisodeWriter, seed: int) -> bool:
    """Run the expert from the current (reset) state; write every (observation, action) pair; return success.

    Each frame's ``/phase`` is the expert segment its action belongs to (``grasp``, ``lift``, ...).
    """
    description = sim.description
    obs = sim.observe()
    policy.reset(obs, sim.keypoints(), seed)
    for _ in range(sim.max_steps):
        action = policy.act()
        writer.add_step(obs.images, obs.state(description), action, obs.ee_poses, phase=policy.segment_name)
        sim.act(action)
        obs = sim.observe()
        if policy.done:
            break
    return bool(sim.success())


def run_expert(sim: SimRobot, policy: ExpertPolicy, seed: int) -> tuple[bool, int]:
    """Reset to ``seed`` and run the expert without recording: (success, control steps). For tests, benchmarks."""
    obs = sim.reset(seed)
    policy.reset(obs, sim.keypoints(), seed)
    steps = 0
    while not policy.done and steps < sim.max_steps:
        sim.act(policy.act())
        steps += 1
    return bool(sim.success()), steps


__all__ = ["TELEOPS", "Outcome", "RecordConfig", "RecordSummary", "record", "run_expert", "scripted_trial", "validate"]
