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

The follower is the MuJoCo simulation (the recorder's robot); nothing here sends a frame to any motor.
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
from xr1cli.hardware.config import BusConfig, HardwareDescription, LeaderConfig
from xr1cli.hardware.leader import LeaderArm, close_leaders, open_leaders
from xr1cli.hardware.leader_emulator import LeaderTrajectory, PiperLeaderEmulator
from xr1cli.robots.interface import action_space
from xr1cli.robots.safety import ActionFilter
from xr1cli.teleop.trial import Outcome

if TYPE_CHECKING:
    from xr1cli.sim.backend import SimRobot

SUCCESS_HOLD = 1.0  # [s] a trial goes on this long after the task first succeeded (the motion settles)
REPLAY_TAIL = 0.5  # [s] emulated leaders: a trial goes on this long after their replay ended
FIRST_FRAMES_TIMEOUT = 1.0  # [s] a leader that sends nothing this long at the start is not there
_channels = itertools.count()
log = logging.getLogger(__name__)


def expert_actions(sim: SimRobot, task: str, seed: int) -> np.ndarray:
    """The scripted expert's actions (N, action_dim) from the simulation's current (reset) state, without stepping
    it: the expert's plan is open-loop (its own IK model), so these are the actions a scripted trial sends."""
    from xr1cli.teleop.experts import ExpertPolicy, make_expert

    policy = ExpertPolicy(sim.description, make_expert(task))
    policy.reset(sim.observe(), sim.keypoints(), seed)
    return np.array([policy.act() for _ in range(policy.n_steps)])


def leader_trajectories(
    sim: SimRobot, leaders: tuple[LeaderConfig, ...], actions: np.ndarray
) -> dict[str, LeaderTrajectory]:
    """Per leader name, its arm's rows of ``actions`` (N, action_dim) as a leader's motion: sample i at i / control
    rate [s], the gripper command turned into the leader's stroke [m]."""
    d = sim.description
    t = np.arange(len(actions)) / d.control_hz
    out = {}
    for leader in leaders:
        rows = arm_rows(sim, leader.follows)
        c = actions[:, rows.stop]
        stroke = leader.stroke(c)
        out[leader.name] = LeaderTrajectory(t, actions[:, rows], stroke)
    return out


def arm_rows(sim: SimRobot, arm: str) -> slice:
    """The action rows of ``arm``'s joints; its gripper row is the one after (``.stop``)."""
    start = 0
    for a in sim.description.arms:
        if a.name == arm:
            return slice(start, start + a.dof)
        start += a.dof + 1
    raise KeyError(arm)


class EmulatedLeaders:
    """One :class:`PiperLeaderEmulator` per leader, each on a private in-process virtual bus; every trial replays
    the scripted expert's trajectory for its seed, so that the recording performs the task.

    Args:
        leaders: The hardware.toml's leaders (their buses are replaced by the emulators').
        task: Whose scripted expert is replayed.
        silent_after: Passed to every emulator (tests: a leader that goes stale).
    """

    def __init__(self, leaders: tuple[LeaderConfig, ...], task: str, silent_after: float | None = None) -> None:
        tag = f"xr1-leader-{os.getpid()}-{next(_channels)}"
        self.task = task
        self.configs = tuple(replace(c, bus=BusConfig("virtual", f"{tag}-{c.name}")) for c in leaders)
        self.emulators = {c.name: PiperLeaderEmulator(silent_after=silent_after) for c in self.configs}
        for c in self.configs:
            self.emulators[c.name].start_virtual(c.bus.channel)

    def play(self, sim: SimRobot, seed: int) -> float:
        """Start every leader's replay of the expert for the reset scene ``seed``; returns when the last one
        started [s, monotonic] (every frame heard after it is of the new replay)."""
        trajectories = leader_trajectories(sim, self.configs, expert_actions(sim, self.task, seed))
        return max(self.emulators[name].play(tr) for name, tr in trajectories.items())

    @property
    def done(self) -> bool:
        return all(e.done for e in self.emulators.values())

    def stop(self) -> None:
        for e in self.emulators.values():
            e.stop()


class LeaderSession:
    """Leader-arm trials on a simulated follower; ``trial`` is the recorder's per-episode callback. A context
    manager: entering opens every leader's bus and waits for its first frames, leaving closes them.

    Args:
        sim: The recorder's :class:`~xr1cli.sim.backend.SimRobot`.
        hardware: The robot's hardware description (its ``leaders`` and ``[control] max_step``).
        emulated: Emulated leaders (``--emulate``) in place of the hardware.toml's buses; None: the real ones.
        clock: Monotonic clock [s].
    """

    def __init__(
        self,
        sim: SimRobot,
        hardware: HardwareDescription,
        emulated: EmulatedLeaders | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.sim, self.hardware, self.emulated, self.clock = sim, hardware, emulated, clock
        self.configs = emulated.configs if emulated is not None else hardware.leaders
        self.dt = 1.0 / sim.description.control_hz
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

    def trial(self, writer: EpisodeWriter, seed: int) -> Outcome:
        """One episode from the reset state; see the module docstring for how it ends."""
        sim, d = self.sim, self.sim.description
        if self.emulated is not None:
            started = self.emulated.play(sim, seed)
            try:
                for arm in self.arms:  # not a reading of the previous trial's replay
                    arm.wait_fresh(started, FIRST_FRAMES_TIMEOUT)
            except Exception as e:  # noqa: BLE001 - HardwareError: the fault ends the session, one line
                return Outcome(success=False, keep=False, quit=True, note=str(e), fault=str(e))
        obs = sim.observe()
        safety = ActionFilter(action_space(d), self.dt, max_step=self.hardware.max_step)
        safety.reset(obs.state(d))
        target = obs.state(d)
        rows = {c.name: arm_rows(sim, c.follows) for c in self.configs}
        start = self.clock()
        succeeded_at = replay_end = None
        for step in range(sim.max_steps):
            tick = start + step * self.dt
            time.sleep(max(0.0, tick - self.clock()))
            now = self.clock()
            for arm in self.arms:
                reading = arm.reading(now)
                if (line := arm.stale_line(reading)) is not None:
                    return Outcome(success=bool(sim.success()), keep=True, quit=True, note=line, fault=line)
                r = rows[arm.leader.name]
                target[r] = reading.q
                target[r.stop] = arm.leader.command(reading.stroke)
            action = safety(target)
            writer.add_step(obs.images, obs.state(d), action, obs.ee_poses)
            sim.act(action)
            obs = sim.observe()
            t = (step + 1) * self.dt
            if succeeded_at is None and sim.success():
                succeeded_at = t
            if replay_end is None and self.emulated is not None and self.emulated.done:
                replay_end = t
            if (succeeded_at is not None and t - succeeded_at >= SUCCESS_HOLD) or (
                replay_end is not None and t - replay_end >= REPLAY_TAIL
            ):
                break
        return Outcome(success=bool(sim.success()), keep=True)
