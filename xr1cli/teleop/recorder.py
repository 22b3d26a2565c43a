"""Recording sessions: one episode per trial, seeds S, S+1, …, written through :class:`EpisodeWriter`.

A trial steps the simulation at the embodiment's control rate; frame i gets timestamp i / control_hz (the
writer's fixed clock), whatever the wall clock did. A scripted trial runs the task's expert to the end of its plan
(or the task's time limit) and labels every frame with the expert's segment (``/phase``); a keyboard trial runs
until the operator saves, discards or quits; a leader-arm trial (:mod:`xr1cli.teleop.leader`) follows the leader
arms read from their CAN buses (or emulated ones replaying the expert) until the time limit or the task is done.
A correction trial (scripted with a ``policy``, :mod:`xr1cli.teleop.corrections`) lets a trained policy drive
first and records the expert taking over from the state it left.

Every trial runs on a deploy target (:mod:`xr1cli.deploy.targets`): a robot and its scene, whose reset starts the
episode and whose success labels it. Scripted and keyboard trials record in simulation; leader-arm trials also on
``--backend can``, where the followers are the CAN arms: real ones (the operator sets each episode up and says y/n
at the end) or emulated ones behind an emulated scene (``--emulate`` in-process, ``--emulator-control`` another
process), so that the data are collected the way the Cobot Magic's are.

Interrupting (Ctrl-C) never loses a completed episode: those are renamed into place as each one finishes. The
episode in progress is kept or discarded as ``on_interrupt`` decides (asks on a TTY; keeps it otherwise).

A write that fails (disk full, permission denied, ...) ends the session with one StorageError line that says
what was kept: the complete episodes, and the partial one with the command that recovers it.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

from xr1cli.data.episode import EpisodeMeta, EpisodeWriter
from xr1cli.errors import HardwareError, NotAvailableError, StorageError, UsageError, unknown_choice
from xr1cli.robots.description import RobotDescription, load_robot
from xr1cli.robots.interface import Robot
from xr1cli.robots.scene import Episode
from xr1cli.teleop.trial import Outcome, Trial

if TYPE_CHECKING:
    from xr1cli.deploy.targets import Target
    from xr1cli.experts.policy import ExpertPolicy
    from xr1cli.hardware.config import HardwareDescription
    from xr1cli.sim.backend import SimRobot
    from xr1cli.teleop.corrections import CorrectionSession

TELEOPS = ("keyboard", "scripted", "leader")
BACKENDS = ("sim", "can")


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
    emulate: bool = False  # leader only: emulated leader arms replay the task's scripted expert (can: and followers)
    hardware: Path | None = None  # leader only: the hardware.toml with the [[leaders]] (default the robot's)
    backend: str = "sim"  # the followers: "sim" (MuJoCo) or "can" (leader only: the hardware.toml's arms)
    interface: str | None = None  # can: override every follower bus's python-can interface
    channel: str | None = None  # can: override the follower bus's channel (a robot with one bus)
    emulator_control: str | None = None  # can: 127.0.0.1:PORT of `xr1 hw emulate --task T` (emulated followers)
    policy: Path | None = None  # scripted: a checkpoint drives first, the expert's takeover is recorded (corrections)
    takeover_after: str | None = None  # policy: "A:B" [s] (default: the task's, corrections.DEFAULT_TAKEOVER_S)
    chunking: str | None = None  # policy: its chunk execution (default guided:10, as xr1 deploy)
    engine: str | None = None  # policy: eager | onnx (default eager)


@dataclass
class RecordSummary:
    trials: int = 0
    kept: list[Path] = field(default_factory=list)
    succeeded: int = 0  # kept episodes whose task succeeded
    discarded: int = 0
    interrupted: bool = False
    fault: str = ""  # the hardware fault (one line) that ended the session, if one did
    solved_by_policy: int = 0  # corrections: trials the policy solved before the takeover (not written)
    expert_failures: int = 0  # corrections: trials the expert failed from the takeover state (kept with keep_failed)


# Progress callback: (trials done, episodes kept, trials asked for).
Progress = Callable[[int, int, int], None]
# Asked when Ctrl-C hits a trial in progress: True = keep (finish) it, False = discard it.
InterruptChoice = Callable[[], bool]


def validate(config: RecordConfig) -> RobotDescription:
    """Check the request before anything is built; one-line UsageErrors naming the valid choices."""
    from xr1cli.deploy.targets import require_can_backend
    from xr1cli.experts import EXPERTS
    from xr1cli.sim.perturb import get_perturbations
    from xr1cli.sim.tasks import get_task, require_supported

    if config.teleop not in TELEOPS:
        raise unknown_choice("teleop", config.teleop, TELEOPS)
    description = load_robot(config.robot)
    require_supported(description, get_task(config.task))
    if (config.teleop == "scripted" or config.emulate) and config.task not in EXPERTS:
        raise unknown_choice("task with a scripted expert", config.task, EXPERTS)
    if config.teleop != "leader" and (config.emulate or config.hardware is not None):
        raise UsageError("--emulate and --hardware are for --teleop leader")
    if config.backend not in BACKENDS:
        raise unknown_choice("backend", config.backend, BACKENDS)
    require_can_backend(
        config.backend, interface=config.interface, channel=config.channel, emulator_control=config.emulator_control
    )
    if config.backend == "can" and config.teleop != "leader":
        raise NotAvailableError(
            f"--teleop {config.teleop} on --backend can: scripted and keyboard demonstrations are recorded in "
            "simulation; CAN followers record with --teleop leader"
        )
    if config.backend == "can" and config.perturb:
        raise NotAvailableError("--perturb on --backend can: perturbations recompile the scene; use --backend sim")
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
    _validate_corrections(config)
    return description


def _validate_corrections(config: RecordConfig) -> None:
    from xr1cli.sim.tasks import get_task

    if config.policy is None:
        options = {"--takeover-after": config.takeover_after, "--chunking": config.chunking, "--engine": config.engine}
        given = [name for name, value in options.items() if value is not None]
        if given:
            raise UsageError(f"{', '.join(given)}: for corrections, with --policy CKPT")
        return
    if config.teleop != "scripted":
        raise NotAvailableError(
            f"--policy with --teleop {config.teleop}: a person taking over from the policy (the intervention "
            "episode) is not available yet; --teleop scripted records the expert's corrections"
        )
    if not (config.policy / "config.json").is_file():
        raise UsageError(f"--policy {config.policy}: not a checkpoint folder (no config.json)")
    from xr1cli.deploy.chunking import ChunkSpec
    from xr1cli.models.policy.engine import check_engine
    from xr1cli.teleop.corrections import Takeover

    try:
        takeover = Takeover.parse(config.takeover_after) if config.takeover_after is not None else None
    except UsageError as e:
        raise UsageError(f"--takeover-after: {e}") from None
    limit = get_task(config.task).time_limit_s
    if takeover is not None and takeover.end >= limit:
        raise UsageError(f"--takeover-after {takeover}: past {config.task}'s time limit of {limit:g} s")
    if config.chunking is not None:
        ChunkSpec.check(config.chunking)
    if config.engine is not None:
        check_engine(config.engine)


def leader_hardware(description: RobotDescription, path: Path | None) -> HardwareDescription:
    """The hardware description with the leaders; HardwareError (one line) when it has none."""
    from xr1cli.hardware.config import load_hardware

    hardware = load_hardware(description, path)
    if not hardware.leaders:
        raise HardwareError(
            f"{hardware.path} describes no leader arms ([[leaders]], docs/piper.md); --teleop leader needs them"
        )
    return hardware


def make_meta(description: RobotDescription, robot: Robot, episode: Episode, source: str) -> EpisodeMeta:
    return EpisodeMeta(
        embodiment=description.name,
        task=episode.task,
        instruction=episode.instruction,
        seed=episode.seed if episode.seed is not None else 0,
        fps=description.control_hz,
        source=source,
        cameras=tuple(robot.observation_space.cameras),
        state_names=description.state_names,
        action_names=description.action_names,
    )


def record(
    config: RecordConfig,
    progress: Progress | None = None,
    on_interrupt: InterruptChoice | None = None,
) -> RecordSummary:
    """Record ``config.episodes`` trials; return what was kept. See the module docstring."""
    description = validate(config)
    summary = RecordSummary()
    with contextlib.ExitStack() as stack:
        target = stack.enter_context(_target(config))
        corrections = _corrections(config, description, target)
        trial = corrections.trial if corrections is not None else _trial(config, description, target, stack)
        scene = target.scene
        for i in range(config.episodes):
            seed = config.seed + i
            writer: EpisodeWriter | None = None
            try:
                episode = scene.reset(seed)
                meta = make_meta(description, target.robot, episode, _source(config))
                if corrections is not None:
                    meta = replace(meta, extra=corrections.metadata(seed))
                writer = EpisodeWriter(config.out, meta)
                with writer:
                    try:
                        outcome = trial(writer, episode)
                    except KeyboardInterrupt:
                        summary.interrupted = True
                        summary.trials += 1  # it ran, and its episode may be kept: counted like the others
                        keep = on_interrupt() if on_interrupt is not None else True
                        _close(writer, summary, Outcome(bool(scene.success()), keep, quit=True, note="interrupted"))
                        break
                    summary.trials += 1
                    _close(writer, summary, outcome)
                    if outcome.solved_before_takeover:
                        summary.solved_by_policy += 1
                    elif corrections is not None and not outcome.success:
                        summary.expert_failures += 1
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


def _target(config: RecordConfig) -> contextlib.AbstractContextManager[Target]:
    """The robot the trials drive and its scene: the simulation, or (``--backend can``) the CAN followers."""
    from xr1cli.deploy.targets import CanOptions, can_target, sim_target

    size = (config.camera_size, config.camera_size)
    if config.backend == "sim":
        return sim_target(config.robot, config.task, camera_size=size, cameras=None, perturb=config.perturb)
    emulate = config.emulate and config.emulator_control is None  # in-process followers beside the emulated leaders
    options = CanOptions(
        config.hardware,
        config.interface,
        config.channel,
        emulate=emulate,
        emulator_control=config.emulator_control,
        judge=None if emulate or config.emulator_control else "manual",
    )
    return can_target(config.robot, config.task, options, camera_size=size)


def _trial(config: RecordConfig, description: RobotDescription, target: Target, stack: contextlib.ExitStack) -> Trial:
    """The per-episode callback of ``config.teleop``; what it holds open is closed with ``stack``."""
    if config.teleop == "leader":
        from xr1cli.teleop.leader import EmulatedLeaders, LeaderSession

        hardware = leader_hardware(description, config.hardware)
        emulated = EmulatedLeaders(hardware.leaders) if config.emulate else None
        return stack.enter_context(LeaderSession(target.robot, target.scene, hardware, emulated)).trial
    sim: SimRobot = target.film  # scripted and keyboard trials are simulation-only (validate)
    if config.teleop == "scripted":
        from xr1cli.experts import ExpertPolicy, make_expert

        policy = ExpertPolicy(description, make_expert(config.task))

        def scripted(writer: EpisodeWriter, episode: Episode) -> Outcome:
            success = scripted_trial(sim, policy, writer, episode.seed or 0)
            return Outcome(success=success, keep=success or config.keep_failed)

        return scripted
    from xr1cli.teleop.keyboard import KeyboardSession

    return KeyboardSession(sim, preview=config.preview or config.out / "preview.png").trial


def _corrections(config: RecordConfig, description: RobotDescription, target: Target) -> CorrectionSession | None:
    """The correction trials' session (a policy loaded once), where ``config.policy`` asks for corrections."""
    if config.policy is None:
        return None
    from xr1cli.teleop.corrections import DEFAULT_CHUNKING, DEFAULT_ENGINE, CorrectionSession, Takeover

    given = config.takeover_after
    return CorrectionSession(
        target.film,
        description,
        config.task,
        config.policy,
        Takeover.parse(given) if given is not None else Takeover.for_task(config.task),
        chunking=config.chunking or DEFAULT_CHUNKING,
        engine=config.engine or DEFAULT_ENGINE,
        keep_failed=config.keep_failed,
    )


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
    if config.policy is not None:
        return "correction"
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
