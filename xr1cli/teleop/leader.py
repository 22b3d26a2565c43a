"""Leader-arm teleoperation: the leaders' joint angles, read from their buses, are the follower's actions.

Each control step (real time, paced by the monotonic clock like the keyboard's) every leader's latest J1..J6 [rad]
become the joint targets of the arm it ``follows`` (in that arm's joint order of robot.toml) and its stroke the
arm's normalized gripper command (``LeaderConfig.command``); an arm without a leader holds its reset pose. The
vector then goes through the project's safety filter (:class:`~xr1cli.robots.safety.ActionFilter`): clamped to
the joint limits and moved at most ``min(velocity limit * period, [control] max_step)`` per step, so a leader that
jumps (a reconnect, a corrupted reading, a leader far from the follower at the start) never makes the follower
jump. The filtered vector is the recorded action: the same layout as the scripted and keyboard episodes.

A trial ends at the task's time limit, :data:`SUCCESS_HOLD` after the task first succeeded, or (emulated leaders)
:data:`REPLAY_TAIL` after their replay ended. A leader whose frames stop for longer than its ``timeout`` ends the
trial with one line (``Outcome.fault``): the follower is not commanded again (it holds its last target), the
frames recorded so far are kept as an episode with that line as its note, and the session stops.

The follower is the recorder's robot through the one robot interface: the MuJoCo simulation (``--backend sim``) or
the CAN arms (``--backend can``: real followers, or emulated ones behind an emulated scene). A follower that trips
(a fault, a lost arm: ``act`` raises) ends the trial like a stale leader: one line, the episode kept, the session
stopped, the follower in its safe state (the CAN backend disables it on close).
"""

from __future__ import annotations

import itertools
import logging
import os
import time
from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING, Self

import numpy as np

from xr1cli.data.episode import EpisodeWriter
from xr1cli.errors import SafetyError
from xr1cli.hardware.config import BusConfig, HardwareDescription, LeaderConfig
from xr1cli.hardware.emulation.piper_leader import LeaderTrajectory, PiperLeaderEmulator
from xr1cli.hardware.piper.leader import LeaderArm, close_leaders, open_leaders
from xr1cli.robots.interface import Robot, action_space
from xr1cli.robots.safety import ActionFilter
from xr1cli.robots.scene import Episode, Scene
from xr1cli.teleop.trial import Outcome

if TYPE_CHECKING:
    from xr1cli.robots.description import RobotDescription

SUCCESS_HOLD = 1.0  # [s] a trial goes on this long after the task first succeeded (the motion settles)
REPLAY_TAIL = 0.5  # [s] emulated leaders: a trial goes on this long after their replay ended
FIRST_FRAMES_TIMEOUT = 1.0  # [s] a leader that sends nothing this long at the start is not there
_channels = itertools.count()
log = logging.getLogger(__name__)


def expert_actions(robot: Robot, episode: Episode) -> np.ndarray:
    """The scripted expert's actions (N, action_dim) from the robot's current (reset) state and the episode's
    keypoints, without moving it: the expert's plan is open-loop (its own IK model), so these are the actions a
    scripted trial sends."""
    from xr1cli.experts import ExpertPolicy, make_expert

    policy = ExpertPolicy(robot.description, make_expert(episode.task))
    policy.reset(robot.observe(), episode.keypoints, episode.seed or 0)
    return np.array([policy.act() for _ in range(policy.n_steps)])


def leader_trajectories(
    description: RobotDescription, leaders: tuple[LeaderConfig, ...], actions: np.ndarray
) -> dict[str, LeaderTrajectory]:
    """Per leader name, its arm's rows of ``actions`` (N, action_dim) as a leader's motion: sample i at i / control
    rate [s], the gripper command turned into the leader's stroke [m]."""
    t = np.arange(len(actions)) / description.control_hz
    out = {}
    for leader in leaders:
        rows = arm_rows(description, leader.follows)
        c = actions[:, rows.stop]
        stroke = leader.stroke(c)
        out[leader.name] = LeaderTrajectory(t, actions[:, rows], stroke)
    return out


def arm_rows(description: RobotDescription, arm: str) -> slice:
    """The action rows of ``arm``'s joints; its gripper row is the one after (``.stop``)."""
    start = 0
    for a in description.arms:
        if a.name == arm:
            return slice(start, start + a.dof)
        start += a.dof + 1
    raise KeyError(arm)


class EmulatedLeaders:
    """One :class:`PiperLeaderEmulator` per leader, each on a private in-process virtual bus; every trial replays
    the scripted expert's trajectory for its seed, so that the recording performs the task.

    Args:
        leaders: The hardware.toml's leaders (their buses are replaced by the emulators').
        silent_after: Passed to every emulator (tests: a leader that goes stale).
    """

    def __init__(self, leaders: tuple[LeaderConfig, ...], silent_after: float | None = None) -> None:
        tag = f"xr1-leader-{os.getpid()}-{next(_channels)}"
        self.configs = tuple(replace(c, bus=BusConfig("virtual", f"{tag}-{c.name}")) for c in leaders)
        self.emulators = {c.name: PiperLeaderEmulator(silent_after=silent_after) for c in self.configs}
        for c in self.configs:
            self.emulators[c.name].start_virtual(c.bus.channel)

    def play(self, robot: Robot, episode: Episode) -> float:
        """Start every leader's replay of the expert for the episode the scene was just reset to; returns when the
        last one started [s, monotonic] (every frame heard after it is of the new replay)."""
        actions = expert_actions(robot, episode)
        trajectories = leader_trajectories(robot.description, self.configs, actions)
        return max(self.emulators[name].play(tr) for name, tr in trajectories.items())

    @property
    def done(self) -> bool:
        return all(e.done for e in self.emulators.values())

    def stop(self) -> None:
        for e in self.emulators.values():
            e.stop()


class LeaderSession:
    """Leader-arm trials on the recorder's follower; ``trial`` is the recorder's per-episode callback. A context
    manager: entering opens every leader's bus and waits for its first frames, leaving closes them.

    Args:
        robot: The follower (connected): a SimRobot or a CanRobot.
        scene: The follower's scene (when the task is done).
        hardware: The robot's hardware description (its ``leaders`` and ``[control] max_step``).
        emulated: Emulated leaders (``--emulate``) in place of the hardware.toml's buses; None: the real ones.
        clock: Monotonic clock [s].
    """

    def __init__(
        self,
        robot: Robot,
        scene: Scene,
        hardware: HardwareDescription,
        emulated: EmulatedLeaders | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.robot, self.scene, self.hardware, self.emulated, self.clock = robot, scene, hardware, emulated, clock
        self.configs = emulated.configs if emulated is not None else hardware.leaders
        self.dt = 1.0 / robot.description.control_hz
        self.arms: list[LeaderArm] = []

    def __enter__(self) -> Self:
        try:
            self.arms = open_leaders(self.configs)
            start = self.clock()
            for arm in self.arms:
                arm.wait_fresh(start - FIRST_FRAMES_TIMEOUT, FIRST_FRAMES_TIMEOUT)
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        for arm in self.arms:
            if arm.state.bad_frames:
                log.warning(
                    "leader '%s': %d implausible frame(s) ignored (last: %s)",
                    arm.leader.name,
                    arm.state.bad_frames,
                    arm.state.last_bad,
                )
        close_leaders(self.arms)
        self.arms = []
        if self.emulated is not None:
            self.emulated.stop()

    def trial(self, writer: EpisodeWriter, episode: Episode) -> Outcome:
        """One episode from the reset state; see the module docstring for how it ends."""
        robot, scene, d = self.robot, self.scene, self.robot.description
        if self.emulated is not None:
            started = self.emulated.play(robot, episode)
            try:
                for arm in self.arms:  # not a reading of the previous trial's replay
                    arm.wait_fresh(started, FIRST_FRAMES_TIMEOUT)
            except Exception as e:  # noqa: BLE001 - HardwareError: the fault ends the session, one line
                return Outcome(success=False, keep=False, quit=True, note=str(e), fault=str(e))
        obs = robot.observe()
        safety = ActionFilter(action_space(d), self.dt, max_step=self.hardware.max_step)
        safety.reset(obs.state(d))
        target = obs.state(d)
        rows = {c.name: arm_rows(d, c.follows) for c in self.configs}
        start = self.clock()
        succeeded_at = replay_end = None
        for step in range(episode.max_steps):
            tick = start + step * self.dt
            time.sleep(max(0.0, tick - self.clock()))
            now = self.clock()
            # the follower as it is at the tick: a CAN robot's act() returns at once and moves over the period
            obs = robot.observe()
            for arm in self.arms:
                reading = arm.reading(now)
                if (line := arm.stale_line(reading)) is not None:
                    return Outcome(success=bool(scene.success()), keep=True, quit=True, note=line, fault=line)
                r = rows[arm.leader.name]
                target[r] = reading.q
                target[r.stop] = arm.leader.command(reading.stroke)
            action = safety(target)
            try:
                robot.act(action)
            except SafetyError as e:  # the follower tripped (CAN): it is in its safe state; this step was not taken
                line = f"follower: {e}"
                return Outcome(success=False, keep=True, quit=True, note=line, fault=line)
            writer.add_step(obs.images, obs.state(d), action, obs.ee_poses)
            t = (step + 1) * self.dt
            if succeeded_at is None and scene.success():
                succeeded_at = t
            if replay_end is None and self.emulated is not None and self.emulated.done:
                replay_end = t
            if (succeeded_at is not None and t - succeeded_at >= SUCCESS_HOLD) or (
                replay_end is not None and t - replay_end >= REPLAY_TAIL
            ):
                break
        return Outcome(success=bool(scene.success(final=True)), keep=True)
